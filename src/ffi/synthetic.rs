//! The C ABI's synthetic fields: the continuous functions the built-in synthetic
//! volumes sample, the truth their isosurfaces are measured against.

use super::{arg, boundary, btv_status, btv_synthetic, give, out, take, value_gradient_at};
use crate::error::invalid;
use crate::synthetic::{marschner_lobb_value_gradient, BuckyField};

/// The continuous field of `btv_volume_new_synthetic(kind, n)`, in that volume's world.
///
/// Thread-safety: immutable once created; any number of threads may use one at once.
/// Free it (once) only when no other thread uses it.
pub struct btv_synthetic_field {
    inner: Field,
}

enum Field {
    Bucky(BuckyField),
    /// Marschner-Lobb: the volume's voxel spacing in [-1, 1]^3.
    MarschnerLobb {
        step: f64,
    },
}

/// Makes the continuous field that `btv_volume_new_synthetic(kind, n)` samples (`kind`:
/// a `btv_synthetic` value; n in 2..=512): the bucky density before sampling (capped
/// at 255 as the samples are), or the Marschner-Lobb function.
///
/// Errors: NULL_POINTER (out); INVALID_ARGUMENT (n out of range, bad kind).
#[no_mangle]
pub extern "C" fn btv_synthetic_field_new(
    kind: u32,
    n: usize,
    out_field: *mut *mut btv_synthetic_field,
) -> btv_status {
    boundary(|| {
        out(out_field, "out_field")?;
        if !(2..=512).contains(&n) {
            return Err(invalid(format!("synthetic volume size {n} must be in 2..=512")).into());
        }
        let inner = match btv_synthetic::from_c(kind, "synthetic kind")? {
            btv_synthetic::Bucky => Field::Bucky(BuckyField::new(n)),
            btv_synthetic::MarschnerLobb => Field::MarschnerLobb {
                step: 2.0 / (n - 1) as f64,
            },
        };
        give(out_field, btv_synthetic_field { inner })
    })
}

/// Value and, unless `gradient` is NULL, gradient (3 doubles, per world unit) of the
/// field at the world point `point` (3 doubles) of its volume.
///
/// Errors: NULL_POINTER (field, point, value); INVALID_ARGUMENT (NaN/Inf point).
#[no_mangle]
pub extern "C" fn btv_synthetic_field_value_gradient(
    field: *const btv_synthetic_field,
    point: *const f64,
    value: *mut f64,
    gradient: *mut f64,
) -> btv_status {
    boundary(|| {
        let f = &arg(field, "field")?.inner;
        value_gradient_at(point, value, gradient, |p| {
            let (v, g) = match f {
                Field::Bucky(b) => b.value_gradient(p),
                Field::MarschnerLobb { step } => {
                    let (v, g) =
                        marschner_lobb_value_gradient(p.map(|x| x * step - 1.0), 6.0, 0.25);
                    (v, g.map(|c| c * step))
                }
            };
            (g, v)
        })
    })
}

/// Frees a synthetic field; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_synthetic_field_free(field: *mut btv_synthetic_field) {
    take(field)
}
