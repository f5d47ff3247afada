//! The tetrahedral grid: the paper's canonical mapping kappa (6 Kuhn tetrahedra per
//! cube) and the scalar lattice of spacing 1/3 that holds every Bezier ordinate.
//!
//! Coordinates here are *cube units*: cube `c` spans `[c, c+1]^3`. A cube is cut into
//! the 6 tetrahedra around its main diagonal; tetrahedron `h` is the permutation
//! `s = KUHN_PERMS[h]` and holds the points whose fractional coordinates satisfy
//! `f[s0] >= f[s1] >= f[s2]`. Its vertices are `0, e_s0, e_s0 + e_s1, (1,1,1)`.
//!
//! The coefficient `b_ijkl` of a cubic Bezier tetrahedron sits at the domain point
//! `(i v0 + j v1 + k v2 + l v3) / 3`, which is always a point of the lattice `Z^3 / 3`.
//! Every lattice point is the domain point of one value shared by all tetrahedra that
//! touch it, so a C0 cubic BT Volume *is* a scalar array on that lattice.

use crate::error::{checked_product, invalid, Error, Result, MAX_LATTICE_VALUES};

/// The 6 permutations of the axes; the index is the tetrahedron id `h` of kappa.
pub const KUHN_PERMS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

/// The 20 multi-indices `(i, j, k, l)`, `i + j + k + l = 3`, in the order used for
/// the coefficients of one Bezier tetrahedron everywhere in btvol.
pub const MULTI_INDICES: [[u8; 4]; 20] = build_multi_indices();

const fn build_multi_indices() -> [[u8; 4]; 20] {
    let mut out = [[0u8; 4]; 20];
    let mut n = 0;
    let mut i = 3i32;
    while i >= 0 {
        let mut j = 3 - i;
        while j >= 0 {
            let mut k = 3 - i - j;
            while k >= 0 {
                let l = 3 - i - j - k;
                out[n] = [i as u8, j as u8, k as u8, l as u8];
                n += 1;
                k -= 1;
            }
            j -= 1;
        }
        i -= 1;
    }
    out
}

/// The vertices of Kuhn tetrahedron `h` inside the unit cube.
#[must_use]
pub fn tet_vertices(h: usize) -> [[u8; 3]; 4] {
    let s = KUHN_PERMS[h];
    let mut v1 = [0u8; 3];
    v1[s[0]] = 1;
    let mut v2 = v1;
    v2[s[1]] = 1;
    [[0, 0, 0], v1, v2, [1, 1, 1]]
}

/// Lattice offsets (in lattice units, 0..=3 per axis, from the cube's corner `3c`)
/// of the 20 coefficients of tetrahedron `h`, in [`MULTI_INDICES`] order.
pub const TET_OFFSETS: [[[u8; 3]; 20]; 6] = build_tet_offsets();

const fn build_tet_offsets() -> [[[u8; 3]; 20]; 6] {
    let mut out = [[[0u8; 3]; 20]; 6];
    let mut h = 0;
    while h < 6 {
        let s = KUHN_PERMS[h];
        let mut a = 0;
        while a < 20 {
            let [_, j, k, l] = MULTI_INDICES[a];
            let mut o = [l; 3];
            o[s[0]] += j + k;
            o[s[1]] += k;
            out[h][a] = o;
            a += 1;
        }
        h += 1;
    }
    out
}

/// Tetrahedron id of a point with fractional coordinates `f` in `[0,1]^3`: the sort
/// permutation of `f` in descending order. Ties go to the lower axis first, so a
/// point on a shared face always maps to the same tetrahedron.
#[inline]
#[must_use]
pub fn kuhn_tet(f: [f64; 3]) -> usize {
    // "a before b" when f[a] > f[b], or equal and a < b.
    let xy = f[0] >= f[1];
    let xz = f[0] >= f[2];
    let yz = f[1] >= f[2];
    match (xy, xz, yz) {
        (true, true, true) => 0,    // x y z
        (true, true, false) => 1,   // x z y
        (false, true, true) => 2,   // y x z
        (false, false, true) => 3,  // y z x
        (true, false, false) => 4,  // z x y
        (false, false, false) => 5, // z y x
        // Inconsistent triples cannot occur for real numbers (x>=y, y>=z => x>=z);
        // they arise only with NaN, which callers reject earlier.
        _ => 0,
    }
}

/// Barycentric coordinates of fractional point `f` in Kuhn tetrahedron `h`.
#[inline]
#[must_use]
pub fn barycentric(f: [f64; 3], h: usize) -> [f64; 4] {
    let s = KUHN_PERMS[h];
    [1.0 - f[s[0]], f[s[0]] - f[s[1]], f[s[1]] - f[s[2]], f[s[2]]]
}

/// Point of the unit cube with barycentric coordinates `l` in tetrahedron `h`.
#[inline]
#[must_use]
pub fn from_barycentric(l: [f64; 4], h: usize) -> [f64; 3] {
    let s = KUHN_PERMS[h];
    let mut p = [l[3]; 3];
    p[s[0]] += l[1] + l[2];
    p[s[1]] += l[2];
    p
}

/// Size of a BT Volume's tetrahedral grid and of its ordinate lattice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LatticeDims {
    /// Number of cubes per axis (x, y, z).
    pub cubes: [usize; 3],
}

impl LatticeDims {
    /// The grid of `cubes` after checking it: every count >= 1 and the ordinate
    /// lattice within [`MAX_LATTICE_VALUES`] points, without overflow (so that
    /// [`points`](Self::points) and [`len`](Self::len) cannot wrap). Returns the dims
    /// and the number of lattice points.
    pub fn checked(cubes: [usize; 3], what: &str) -> Result<(Self, usize)> {
        Self::checked_within(cubes, MAX_LATTICE_VALUES, what)
    }

    /// [`Self::checked`] with another limit on the number of lattice points (an
    /// on-demand volume never holds its whole lattice).
    pub fn checked_within(cubes: [usize; 3], limit: usize, what: &str) -> Result<(Self, usize)> {
        if cubes.contains(&0) {
            return Err(invalid(format!(
                "{what}: cube counts {cubes:?} must all be >= 1"
            )));
        }
        let mut points = [0usize; 3];
        for (p, &c) in points.iter_mut().zip(&cubes) {
            *p = c
                .checked_mul(3)
                .and_then(|v| v.checked_add(1))
                .ok_or_else(|| Error::TooLarge(format!("{what}: {cubes:?} cubes overflow")))?;
        }
        let n = checked_product(&points, limit, what)?;
        Ok((Self { cubes }, n))
    }

    /// Lattice points per axis: `3 * cubes + 1`.
    #[inline]
    #[must_use]
    pub fn points(&self) -> [usize; 3] {
        [
            3 * self.cubes[0] + 1,
            3 * self.cubes[1] + 1,
            3 * self.cubes[2] + 1,
        ]
    }

    /// Total number of lattice points.
    #[must_use]
    pub fn len(&self) -> usize {
        let p = self.points();
        p[0] * p[1] * p[2]
    }

    /// True when there are no cubes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.cubes.contains(&0)
    }

    /// Total number of cubes.
    #[must_use]
    pub fn cube_count(&self) -> usize {
        self.cubes[0] * self.cubes[1] * self.cubes[2]
    }

    /// Linear index of lattice point `m` (x fastest).
    #[inline(always)]
    #[must_use]
    pub fn index(&self, m: [usize; 3]) -> usize {
        let p = self.points();
        m[0] + p[0] * (m[1] + p[1] * m[2])
    }

    /// Linear offsets of the 20 coefficients of tetrahedron `h` from the cube corner.
    #[inline]
    #[must_use]
    pub fn tet_linear_offsets(&self, h: usize) -> [usize; 20] {
        let p = self.points();
        let (sy, sz) = (p[0], p[0] * p[1]);
        let t = &TET_OFFSETS[h];
        std::array::from_fn(|a| t[a][0] as usize + sy * t[a][1] as usize + sz * t[a][2] as usize)
    }

    /// Linear index of the corner lattice point `3c` of cube `c`.
    #[inline]
    #[must_use]
    pub fn cube_base(&self, c: [usize; 3]) -> usize {
        self.index([3 * c[0], 3 * c[1], 3 * c[2]])
    }

    /// The 20 lattice indices of the coefficients of tetrahedron `h` in cube `c`.
    #[must_use]
    pub fn tet_indices(&self, c: [usize; 3], h: usize) -> [usize; 20] {
        let base = self.cube_base(c);
        let mut out = self.tet_linear_offsets(h);
        for o in &mut out {
            *o += base;
        }
        out
    }

    /// Locates a point given in cube units: the cube (clamped into the grid), the
    /// tetrahedron and the fractional coordinates inside the cube.
    #[inline]
    #[must_use]
    pub fn locate(&self, p: [f64; 3]) -> ([usize; 3], usize, [f64; 3]) {
        let mut c = [0usize; 3];
        let mut f = [0f64; 3];
        for d in 0..3 {
            let max = self.cubes[d].saturating_sub(1);
            let fl = p[d].floor();
            let ci = if fl <= 0.0 {
                0
            } else if fl as usize > max {
                max
            } else {
                fl as usize
            };
            c[d] = ci;
            f[d] = (p[d] - ci as f64).clamp(0.0, 1.0);
        }
        (c, kuhn_tet(f), f)
    }
}

/// How a lattice point sits in the tetrahedral grid: on a vertex, a third of the way
/// along an edge, or at the centroid of a face triangle. No lattice point is interior
/// to a tetrahedron.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointKind {
    /// A cube corner.
    Vertex,
    /// On an edge: `near` and `far` are the edge's end points (lattice offsets from
    /// this point); this point is one third of the way from `near` to `far`.
    Edge {
        /// Offset of the nearer end vertex.
        near: [i32; 3],
        /// Offset of the farther end vertex.
        far: [i32; 3],
    },
    /// The centroid of the triangle with these corner offsets.
    Face {
        /// Offsets of the triangle's three vertices.
        corners: [[i32; 3]; 3],
    },
}

/// Classifies the lattice point with phase `p = m mod 3` (each component 0, 1 or 2).
#[must_use]
pub fn classify_phase(p: [usize; 3]) -> PointKind {
    if p == [0, 0, 0] {
        return PointKind::Vertex;
    }
    let f = [p[0] as f64, p[1] as f64, p[2] as f64];
    let h = kuhn_tet(f);
    let s = KUHN_PERMS[h];
    // Barycentric weights in thirds: they sum to 3.
    let w = [
        3 - p[s[0]] as i32,
        p[s[0]] as i32 - p[s[1]] as i32,
        p[s[1]] as i32 - p[s[2]] as i32,
        p[s[2]] as i32,
    ];
    let verts = tet_vertices(h);
    let offset = |a: usize| -> [i32; 3] {
        let v = verts[a];
        [
            3 * v[0] as i32 - p[0] as i32,
            3 * v[1] as i32 - p[1] as i32,
            3 * v[2] as i32 - p[2] as i32,
        ]
    };
    let used: Vec<usize> = (0..4).filter(|&a| w[a] > 0).collect();
    match used.len() {
        2 => {
            let (a, b) = (used[0], used[1]);
            if w[a] == 2 {
                PointKind::Edge {
                    near: offset(a),
                    far: offset(b),
                }
            } else {
                PointKind::Edge {
                    near: offset(b),
                    far: offset(a),
                }
            }
        }
        3 => PointKind::Face {
            corners: [offset(used[0]), offset(used[1]), offset(used[2])],
        },
        _ => unreachable!("a lattice phase is a vertex, edge or face point"),
    }
}
