//! Where a file puts its voxels. Readers give the world step of one sample along each
//! index axis (its direction times its spacing) and the world position of sample
//! `(0, 0, 0)`; [`place`] turns that into btvol's grid. A grid whose index axes run
//! along the world axes (possibly flipped or permuted) is stored axis-aligned: flipped
//! axes are reversed and permuted axes transposed in the samples, so every voxel keeps
//! its world position and the direction matrix is the identity. A rotated grid keeps
//! the file's sample order and gets a direction matrix (`WorldTransform::direction`);
//! sheared or singular grids are refused, never placed elsewhere.

use super::{bad, escape};
use crate::btvolume::{MAX_COORD, MIN_SPACING};
use crate::error::{try_with_capacity, Result};
use crate::transform::{orthonormalize, IDENTITY};

/// How far (in voxels) a voxel may land from where the file puts it: the off-axis
/// parts of nearly axis-aligned steps (rounding in float headers) are dropped.
const PLACEMENT_TOLERANCE_VOXELS: f64 = 0.1;

/// The most an axis may tilt off its world axis (off-axis part per unit step), however
/// short the axis, to be taken as axis-aligned: a float header's rounding, not a
/// rotation.
const MAX_TILT: f64 = 1e-3;

/// A grid as btvol stores it: samples x fastest along index axes 0, 1, 2, index `m` at
/// `origin + direction * (spacing * m)`.
#[derive(Debug)]
pub(crate) struct Placed {
    pub values: Vec<f32>,
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub origin: [f64; 3],
    /// The identity for axis-aligned grids (reordered), else the rotation.
    pub direction: [[f64; 3]; 3],
}

/// Places `values` (x fastest in the file's index order, `dims` per index axis),
/// where index `i` lies at `origin + sum_a i[a] * steps[a]` in world space.
///
/// Errors (naming `what`, e.g. "space directions"): a step that is zero, NaN,
/// infinite or outside `MIN_SPACING..=MAX_COORD`; two index axes along one world
/// axis; steps that are not perpendicular (a sheared grid).
pub(crate) fn place(
    name: &str,
    what: &str,
    values: Vec<f32>,
    dims: [usize; 3],
    steps: [[f64; 3]; 3],
    origin: [f64; 3],
) -> Result<Placed> {
    if let Some(o) = origin
        .iter()
        .find(|o| !(-MAX_COORD..=MAX_COORD).contains(*o))
    {
        return Err(bad(
            name,
            format!("{what}: origin component {o} is not usable"),
        ));
    }
    let mut world_axis = [0usize; 3];
    let mut flipped = [false; 3];
    let mut spacing = [0.0f64; 3];
    let mut aligned = true;
    for a in 0..3 {
        let s = steps[a];
        let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        if !(MIN_SPACING..=MAX_COORD).contains(&len) {
            return Err(bad(
                name,
                format!("{what}: the step along index axis {a} {s:?} is not a usable spacing"),
            ));
        }
        let w = (0..3)
            .max_by(|&i, &j| s[i].abs().total_cmp(&s[j].abs()))
            .unwrap_or(a);
        // Off the world axis: per step, and over the whole extent of this index axis
        // in voxels.
        let tilt = (0..3).filter(|&j| j != w).map(|j| s[j].abs()).sum::<f64>() / len;
        let off = tilt * (dims[a].saturating_sub(1)) as f64;
        if tilt > MAX_TILT || off > PLACEMENT_TOLERANCE_VOXELS {
            aligned = false;
        }
        world_axis[a] = w;
        flipped[a] = s[w] < 0.0;
        spacing[a] = len;
    }
    if !aligned {
        // Column a of the direction matrix: the unit step along index axis a.
        let d: [[f64; 3]; 3] =
            std::array::from_fn(|r| std::array::from_fn(|a| steps[a][r] / spacing[a]));
        let direction = orthonormalize(d, what).map_err(|e| bad(name, e))?;
        return Ok(Placed {
            values,
            dims,
            spacing,
            origin,
            direction,
        });
    }
    if (0..3).any(|a| (0..a).any(|b| world_axis[a] == world_axis[b])) {
        return Err(bad(
            name,
            format!("{what}: two index axes run along the same world axis ({world_axis:?})"),
        ));
    }
    // Btvol's axis w is the file's index axis `from[w]`.
    let mut from = [0usize; 3];
    for a in 0..3 {
        from[world_axis[a]] = a;
    }
    let mut out_origin = origin;
    for a in 0..3 {
        if flipped[a] {
            out_origin[world_axis[a]] -= spacing[a] * (dims[a] - 1) as f64;
        }
    }
    let out_dims = from.map(|a| dims[a]);
    let out_spacing = from.map(|a| spacing[a]);
    if from == [0, 1, 2] && !flipped.contains(&true) {
        return Ok(Placed {
            values,
            dims: out_dims,
            spacing: out_spacing,
            origin: out_origin,
            direction: IDENTITY,
        });
    }
    // File strides per index axis; a flipped axis is walked from its end.
    let stride = [1, dims[0], dims[0] * dims[1]];
    let mut out = try_with_capacity(values.len(), &escape(&format!("{name}: reorienting")))?;
    for z in 0..out_dims[2] {
        for y in 0..out_dims[1] {
            for x in 0..out_dims[0] {
                let m = [x, y, z];
                let mut i = 0;
                for w in 0..3 {
                    let a = from[w];
                    let k = if flipped[a] { dims[a] - 1 - m[w] } else { m[w] };
                    i += k * stride[a];
                }
                out.push(values[i]);
            }
        }
    }
    Ok(Placed {
        values: out,
        dims: out_dims,
        spacing: out_spacing,
        origin: out_origin,
        direction: IDENTITY,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// World position of file index `i` and of btvol index `m`.
    fn file_world(steps: [[f64; 3]; 3], origin: [f64; 3], i: [usize; 3]) -> [f64; 3] {
        std::array::from_fn(|k| origin[k] + (0..3).map(|a| i[a] as f64 * steps[a][k]).sum::<f64>())
    }

    #[test]
    fn flipped_and_permuted_grids_keep_every_voxel_in_place() {
        let dims = [4, 3, 5];
        let values: Vec<f32> = (0..60).map(|v| v as f32).collect();
        let origin = [10.0, 20.0, 30.0];
        let cases: [[[f64; 3]; 3]; 4] = [
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]],
            [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.0]],
            [[0.0, 0.5, 0.0], [0.0, 0.0, -3.0], [2.0, 0.0, 0.0]],
            // Float noise off the axes (as in NIfTI quaternions) is tolerated.
            [[-2.0, 1e-9, 0.0], [0.0, 0.0, 1.5], [0.0, 1.0, -1e-8]],
        ];
        for steps in cases {
            let p = place("t", "dirs", values.clone(), dims, steps, origin).unwrap();
            assert!(p.spacing.iter().all(|&s| s > 0.0));
            for (f, &v) in values.iter().enumerate() {
                let i = [f % 4, (f / 4) % 3, f / 12];
                let want = file_world(steps, origin, i);
                // Where btvol keeps the sample with this value.
                let at = p.values.iter().position(|&u| u == v).unwrap();
                let d = p.dims;
                let m = [at % d[0], (at / d[0]) % d[1], at / (d[0] * d[1])];
                for k in 0..3 {
                    let got = p.origin[k] + m[k] as f64 * p.spacing[k];
                    assert!((got - want[k]).abs() < 1e-6, "{steps:?}: {got} vs {want:?}");
                }
            }
        }
    }

    #[test]
    fn rotated_grids_keep_their_order_and_get_a_direction_matrix() {
        let dims = [4, 3, 5];
        let values: Vec<f32> = (0..60).map(|v| v as f32).collect();
        let origin = [10.0, 20.0, 30.0];
        let (s, c) = 0.4f64.sin_cos();
        // Rotated about z, axis 1 flipped, with anisotropic steps.
        let steps = [[2.0 * c, 2.0 * s, 0.0], [s, -c, 0.0], [0.0, 0.0, 0.5]];
        let p = place("t", "dirs", values.clone(), dims, steps, origin).unwrap();
        assert_eq!(p.values, values);
        assert_eq!(p.dims, dims);
        assert_eq!(p.origin, origin);
        let t = crate::WorldTransform {
            origin: p.origin,
            spacing: p.spacing,
            direction: p.direction,
        };
        t.validate().unwrap();
        assert!(t.is_mirrored());
        for i in [[0, 0, 0], [3, 2, 4], [1, 2, 3]] {
            let want = file_world(steps, origin, i);
            let got = t.to_world(i.map(|v| v as f64));
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-12, "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn sheared_degenerate_and_bad_steps_are_errors() {
        let v = || vec![0.0f32; 27];
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let sheared = [[c, c, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let e = place("f", "space directions", v(), [3; 3], sheared, [0.0; 3]).unwrap_err();
        assert!(e.to_string().contains("not orthonormal"), "{e}");
        assert!(e.to_string().contains("space directions"), "{e}");
        let twice = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let e = place("f", "space directions", v(), [3; 3], twice, [0.0; 3]).unwrap_err();
        assert!(e.to_string().contains("same world axis"), "{e}");
        for bad_step in [0.0, f64::NAN, f64::INFINITY, 5e-324, 1e31] {
            let mut s = id;
            s[1][1] = bad_step;
            let e = place("f", "space directions", v(), [3; 3], s, [0.0; 3]).unwrap_err();
            assert!(e.to_string().contains("index axis 1"), "{bad_step}: {e}");
        }
        let e = place("f", "space origin", v(), [3; 3], id, [0.0, f64::NAN, 0.0]).unwrap_err();
        assert!(e.to_string().contains("origin"), "{e}");
    }
}
