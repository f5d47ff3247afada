//! The C ABI's exact kernel reconstruction of a sampled volume: the continuous field a
//! BT Volume approximates, to evaluate and to sample (`btv_mesh_sample_surface`).

use super::handles::boundary_of;
use super::{
    arg, boundary, btv_filter, btv_status, btv_volume, give, out, take, value_gradient_at,
};
use crate::btvolume::WorldTransform;
use crate::error::invalid;
use crate::reconstruction::Reconstruction;

/// The exact reconstruction `f(x) = sum_n v[n] h(x - n)` of a sampled volume with a
/// separable kernel (for the prefiltered B-spline, of the prefiltered coefficients):
/// the field a BT Volume convolved from that volume with that kernel approximates.
///
/// Thread-safety: immutable once created; any number of threads may use one at once.
/// Free it (once) only when no other thread uses it.
pub struct btv_reconstruction {
    pub(crate) inner: Reconstruction,
    pub(crate) transform: WorldTransform,
}

/// Makes the exact reconstruction of `volume` with the kernel of `filter` (its fit and
/// refinement do not matter) under `boundary` (a `btv_boundary` value).
///
/// Errors: NULL_POINTER (volume, filter, out); INVALID_ARGUMENT (a bad boundary; the
/// box or a custom kernel, which have no separable reconstruction); TOO_LARGE (the
/// padded copy of the samples exceeds the memory limit).
#[no_mangle]
pub extern "C" fn btv_reconstruction_new(
    volume: *const btv_volume,
    filter: *const btv_filter,
    boundary_rule: u32,
    out_reconstruction: *mut *mut btv_reconstruction,
) -> btv_status {
    boundary(|| {
        out(out_reconstruction, "out_reconstruction")?;
        let v = &arg(volume, "volume")?.inner;
        let f = &arg(filter, "filter")?.inner;
        let inner = Reconstruction::of_kernel(v, f.kernel(), boundary_of(boundary_rule)?)?
            .ok_or_else(|| {
                invalid(format!(
                    "the {} kernel has no separable reconstruction to evaluate",
                    f.kernel().name()
                ))
            })?;
        give(
            out_reconstruction,
            btv_reconstruction {
                inner,
                transform: v.transform(),
            },
        )
    })
}

/// Value and, unless `gradient` is NULL, world-space gradient (3 doubles) of the
/// reconstruction at the world point `point` (3 doubles; clamped into the volume).
///
/// Errors: NULL_POINTER (reconstruction, point, value); INVALID_ARGUMENT (NaN/Inf point).
#[no_mangle]
pub extern "C" fn btv_reconstruction_value_gradient(
    reconstruction: *const btv_reconstruction,
    point: *const f64,
    value: *mut f64,
    gradient: *mut f64,
) -> btv_status {
    boundary(|| {
        let r = arg(reconstruction, "reconstruction")?;
        value_gradient_at(point, value, gradient, |p| {
            let (f, g) = r.inner.value_gradient_voxel(r.transform.to_voxel(p));
            (r.transform.gradient_to_world(g), f)
        })
    })
}

/// Frees a reconstruction; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_reconstruction_free(reconstruction: *mut btv_reconstruction) {
    take(reconstruction)
}
