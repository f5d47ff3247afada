//! Where a volume lies in world space: `world = origin + D * (spacing * voxel)`, with
//! `D` an orthonormal direction matrix (VTK's `vtkImageData` direction, ITK's
//! `Direction`): column `a` of `D` is the world direction of index axis `a`. `D` may
//! be a rotation or a rotation with a reflection (a left-handed index frame, as
//! NIfTI's and DICOM's often are); the identity is an axis-aligned grid.
//!
//! Every consumer maps through this one type: points with [`WorldTransform::to_world`]
//! and [`WorldTransform::to_voxel`], ray directions with
//! [`WorldTransform::vector_to_voxel`], gradients (normals) with
//! [`WorldTransform::gradient_to_world`]. With the identity matrix every map is
//! bit-identical to the plain per-axis `origin + spacing * voxel`.

use crate::error::{invalid, Result};

/// Smallest spacing a [`WorldTransform`] accepts (smaller ones make NaN of world
/// coordinates).
pub const MIN_SPACING: f64 = 1e-30;
/// Largest spacing and origin magnitude a [`WorldTransform`] accepts.
pub const MAX_COORD: f64 = 1e30;

/// The identity direction matrix.
pub const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// How far from orthonormal ([`WorldTransform::validate`]: largest entry of
/// `D^T D - I`) a stored direction matrix may be: rounding of a matrix computed in
/// f64, not of one read from a float header (readers pass those through
/// [`orthonormalize`] first).
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-9;

/// How far from orthonormal a direction matrix from a file or a caller may be before
/// [`orthonormalize`] refuses it: float headers round to about 1e-7, a sheared grid is
/// off by far more.
pub const NEAR_ORTHONORMAL_TOLERANCE: f64 = 1e-4;

/// Affine map from voxel coordinates to world coordinates:
/// `world = origin + direction * (spacing * voxel)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform {
    /// World position of voxel coordinate (0, 0, 0).
    pub origin: [f64; 3],
    /// World size of one voxel along each index axis (positive).
    pub spacing: [f64; 3],
    /// Orthonormal direction matrix, `direction[row][column]`: column `a` is the world
    /// direction of index axis `a` (row-major like VTK's `SetDirectionMatrix`).
    pub direction: [[f64; 3]; 3],
}

impl Default for WorldTransform {
    fn default() -> Self {
        Self {
            origin: [0.0; 3],
            spacing: [1.0; 3],
            direction: IDENTITY,
        }
    }
}

fn column(d: &[[f64; 3]; 3], a: usize) -> [f64; 3] {
    [d[0][a], d[1][a], d[2][a]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Largest entry of `D^T D - I`, or infinity when an entry is not finite.
fn orthonormality_error(d: &[[f64; 3]; 3]) -> f64 {
    if d.iter().flatten().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let mut worst = 0.0f64;
    for a in 0..3 {
        for b in 0..3 {
            let want = if a == b { 1.0 } else { 0.0 };
            worst = worst.max((dot(column(d, a), column(d, b)) - want).abs());
        }
    }
    worst
}

/// `d` made orthonormal (Gram-Schmidt on its columns in index order, unless it already
/// is to [`ORTHONORMAL_TOLERANCE`]), after checking that it is within
/// [`NEAR_ORTHONORMAL_TOLERANCE`] of orthonormal. `what`
/// names the field in the error (e.g. "space directions"). The identity (or any
/// signed permutation) comes back unchanged.
pub fn orthonormalize(d: [[f64; 3]; 3], what: &str) -> Result<[[f64; 3]; 3]> {
    let err = orthonormality_error(&d);
    // Already orthonormal (to f64 rounding): unchanged, so that a matrix read back
    // from btvol passes through bit for bit.
    if err <= ORTHONORMAL_TOLERANCE {
        return Ok(d);
    }
    if err > NEAR_ORTHONORMAL_TOLERANCE {
        return Err(invalid(format!(
            "{what}: the direction matrix {d:?} is not orthonormal (off by {err:.3e}; \
             btvol places grids whose axes are perpendicular: sheared or singular \
             directions are not supported)"
        )));
    }
    let mut c = [column(&d, 0), column(&d, 1), column(&d, 2)];
    for a in 0..3 {
        for b in 0..a {
            let p = dot(c[a], c[b]);
            if p != 0.0 {
                let cb = c[b];
                for (v, w) in c[a].iter_mut().zip(cb) {
                    *v -= p * w;
                }
            }
        }
        let n = dot(c[a], c[a]).sqrt();
        if n != 1.0 {
            c[a] = c[a].map(|v| v / n);
        }
    }
    Ok(std::array::from_fn(|r| std::array::from_fn(|a| c[a][r])))
}

/// The rotation by `angle` radians about `axis` (any non-zero length), as a direction
/// matrix.
#[must_use]
pub fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let n = dot(axis, axis).sqrt();
    let [x, y, z] = axis.map(|v| v / n);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

impl WorldTransform {
    /// An axis-aligned transform (identity direction).
    #[must_use]
    pub fn axis_aligned(origin: [f64; 3], spacing: [f64; 3]) -> Self {
        Self {
            origin,
            spacing,
            direction: IDENTITY,
        }
    }

    /// Checks that the spacing is within [`MIN_SPACING`]..=[`MAX_COORD`], the
    /// origin finite and at most [`MAX_COORD`] in magnitude, and the direction matrix
    /// orthonormal (to rounding; see [`orthonormalize`] for matrices from files). The
    /// one check of transforms, for every constructor and every file.
    pub fn validate(&self) -> Result<()> {
        if self
            .origin
            .iter()
            .any(|v| !(-MAX_COORD..=MAX_COORD).contains(v))
        {
            return Err(invalid(format!(
                "origin {:?} must be finite, at most {MAX_COORD:e} in magnitude",
                self.origin
            )));
        }
        if self
            .spacing
            .iter()
            .any(|v| !(MIN_SPACING..=MAX_COORD).contains(v))
        {
            return Err(invalid(format!(
                "spacing {:?} must be finite and positive, within {MIN_SPACING:e}..={MAX_COORD:e}",
                self.spacing
            )));
        }
        let err = orthonormality_error(&self.direction);
        if err > ORTHONORMAL_TOLERANCE {
            return Err(invalid(format!(
                "direction matrix {:?} must be orthonormal (a rotation, possibly with a \
                 reflection); it is off by {err:.3e}",
                self.direction
            )));
        }
        Ok(())
    }

    /// Whether the direction matrix is the identity (an axis-aligned grid).
    #[must_use]
    pub fn is_axis_aligned(&self) -> bool {
        self.direction == IDENTITY
    }

    /// Whether the direction matrix reflects (determinant -1): index space is
    /// left-handed in world space, so triangles made in index space turn the other way.
    #[must_use]
    pub fn is_mirrored(&self) -> bool {
        let d = &self.direction;
        let det = d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1])
            - d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0])
            + d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
        det < 0.0
    }

    /// The same grid with the identity direction: the frame in which the grid is
    /// axis-aligned (`origin + spacing * voxel`). [`Self::to_grid_frame`] maps world
    /// points into it.
    #[must_use]
    pub fn grid_frame(&self) -> Self {
        Self::axis_aligned(self.origin, self.spacing)
    }

    /// `D * v`.
    #[inline]
    #[must_use]
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let d = &self.direction;
        std::array::from_fn(|r| d[r][0] * v[0] + d[r][1] * v[1] + d[r][2] * v[2])
    }

    /// `D^T * v` (the inverse rotation).
    #[inline]
    #[must_use]
    pub fn unrotate(&self, v: [f64; 3]) -> [f64; 3] {
        let d = &self.direction;
        std::array::from_fn(|a| d[0][a] * v[0] + d[1][a] * v[1] + d[2][a] * v[2])
    }

    /// World point of voxel coordinates `v`.
    #[inline]
    #[must_use]
    pub fn to_world(&self, v: [f64; 3]) -> [f64; 3] {
        let s = [
            self.spacing[0] * v[0],
            self.spacing[1] * v[1],
            self.spacing[2] * v[2],
        ];
        if self.is_axis_aligned() {
            return [
                self.origin[0] + s[0],
                self.origin[1] + s[1],
                self.origin[2] + s[2],
            ];
        }
        let r = self.rotate(s);
        [
            self.origin[0] + r[0],
            self.origin[1] + r[1],
            self.origin[2] + r[2],
        ]
    }

    /// Voxel coordinates of world point `w`.
    #[inline]
    #[must_use]
    pub fn to_voxel(&self, w: [f64; 3]) -> [f64; 3] {
        self.vector_to_voxel([
            w[0] - self.origin[0],
            w[1] - self.origin[1],
            w[2] - self.origin[2],
        ])
    }

    /// A world point in the grid frame ([`Self::grid_frame`]): `origin + D^T (w -
    /// origin)`.
    #[must_use]
    pub fn to_grid_frame(&self, w: [f64; 3]) -> [f64; 3] {
        if self.is_axis_aligned() {
            return w;
        }
        let g = self.grid_frame();
        g.to_world(self.to_voxel(w))
    }

    /// A world vector (a ray direction) in voxel units: `D^T d / spacing`.
    #[inline]
    #[must_use]
    pub fn vector_to_voxel(&self, d: [f64; 3]) -> [f64; 3] {
        let d = if self.is_axis_aligned() {
            d
        } else {
            self.unrotate(d)
        };
        [
            d[0] / self.spacing[0],
            d[1] / self.spacing[1],
            d[2] / self.spacing[2],
        ]
    }

    /// A gradient with respect to voxel coordinates as a world gradient:
    /// `D * (g / spacing)`.
    #[inline]
    #[must_use]
    pub fn gradient_to_world(&self, g: [f64; 3]) -> [f64; 3] {
        let g = [
            g[0] / self.spacing[0],
            g[1] / self.spacing[1],
            g[2] / self.spacing[2],
        ];
        if self.is_axis_aligned() {
            g
        } else {
            self.rotate(g)
        }
    }

    /// World bounding box (min corner, max corner) of the voxel box `lo..hi`: its 8
    /// corners mapped to world space.
    #[must_use]
    pub fn world_box(&self, lo: [f64; 3], hi: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let mut a = [f64::INFINITY; 3];
        let mut b = [f64::NEG_INFINITY; 3];
        for k in 0..8 {
            let v = [
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ];
            let w = self.to_world(v);
            for i in 0..3 {
                a[i] = a[i].min(w[i]);
                b[i] = b[i].max(w[i]);
            }
        }
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_are_inverse_and_identity_is_the_plain_affine_map() {
        let mut d = rotation([1.0, 2.0, -0.5], 0.7);
        for r in &mut d {
            r[1] = -r[1]; // a reflection too
        }
        let t = WorldTransform {
            origin: [10.0, -20.0, 5.0],
            spacing: [0.5, 2.0, 1.25],
            direction: d,
        };
        t.validate().unwrap();
        assert!(t.is_mirrored());
        let v = [3.0, -1.5, 7.25];
        let back = t.to_voxel(t.to_world(v));
        for k in 0..3 {
            assert!((back[k] - v[k]).abs() < 1e-12, "{back:?}");
        }
        // A gradient maps so that g_world . dw = g_voxel . dv.
        let g = [0.3, -2.0, 1.0];
        let dv = [1e-3, 2e-3, -1e-3];
        let dw = {
            let a = t.to_world(v);
            let b = t.to_world([v[0] + dv[0], v[1] + dv[1], v[2] + dv[2]]);
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
        };
        assert!((dot(t.gradient_to_world(g), dw) - dot(g, dv)).abs() < 1e-12);
        let id = WorldTransform::axis_aligned([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]);
        assert!(!id.is_mirrored());
        assert_eq!(
            id.to_world(v),
            [1.0 + 0.1 * v[0], 2.0 + 0.2 * v[1], 3.0 + 0.3 * v[2]]
        );
    }

    #[test]
    fn direction_matrices_are_checked_and_orthonormalized() {
        let mut t = WorldTransform::default();
        t.direction[0][0] = 2.0;
        assert!(t
            .validate()
            .unwrap_err()
            .to_string()
            .contains("orthonormal"));
        t.direction[0][0] = f64::NAN;
        assert!(t.validate().is_err());
        assert!(orthonormalize([[0.0; 3]; 3], "f").is_err());
        let shear = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let e = orthonormalize(shear, "space directions").unwrap_err();
        assert!(e.to_string().contains("space directions"), "{e}");
        // f32 rounding of a rotation is accepted and made exact.
        let r = rotation([0.0, 0.0, 1.0], 0.3).map(|row| row.map(|v| v as f32 as f64));
        let o = orthonormalize(r, "f").unwrap();
        assert!(orthonormality_error(&o) < 1e-15);
        assert_eq!(orthonormalize(IDENTITY, "f").unwrap(), IDENTITY);
        // A matrix that is orthonormal to rounding passes through bit for bit.
        let exact = rotation([1.0, -2.0, 0.5], 0.7);
        assert_eq!(orthonormalize(exact, "f").unwrap(), exact);
        assert_eq!(orthonormalize(o, "f").unwrap(), o);
        let flip = [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]];
        assert_eq!(orthonormalize(flip, "f").unwrap(), flip);
    }
}
