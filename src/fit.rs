//! Building BT Volumes from functions (paper section 4.2.1): the global least-squares
//! fit over all tetrahedra at once, and interpolation at the lattice points followed
//! by the local value-to-Bernstein stencil.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use rayon::prelude::*;

use crate::bezier::basis;
use crate::btvolume::{BtVolume, Precision, WorldTransform};
use crate::error::{check_memory, invalid, try_with_capacity, try_zeroed, Error, Result};
use crate::lattice::{
    classify_phase, from_barycentric, LatticeDims, PointKind, MULTI_INDICES, TET_OFFSETS,
};
use crate::progress::{Progress, Stage};

/// The box a function is fitted on: `voxels` voxels per axis, mapped to the world by
/// `transform`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Voxel-to-world transform.
    pub transform: WorldTransform,
    /// Voxels per axis (each >= 1).
    pub voxels: [usize; 3],
}

/// How a function becomes a BT Volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FitMode {
    /// Global L2 least squares over all tetrahedra (the paper's method).
    #[default]
    LeastSquares,
    /// Interpolate the function at every lattice point, then convert values to
    /// Bernstein ordinates with the local stencil. Exact for cubic polynomials.
    Interpolate,
}

/// Options of [`fit`].
#[derive(Clone, Copy, Debug)]
pub struct FitOptions {
    /// How to fit.
    pub mode: FitMode,
    /// Cubes per voxel edge (1..=16): the fit error of a smooth function falls as
    /// `O(h^4)` with the cube size `h = 1 / refinement`.
    pub refinement: usize,
    /// Force the ordinates on the box's boundary to zero (the paper does this for filters).
    pub zero_boundary: bool,
    /// Gauss points per direction of the collapsed tetrahedron quadrature (2..=12).
    pub quadrature_points: usize,
    /// Relative residual at which conjugate gradients stop.
    pub tolerance: f64,
    /// Conjugate-gradient iteration limit.
    pub max_iterations: usize,
    /// Storage precision of the result.
    pub precision: Precision,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            mode: FitMode::LeastSquares,
            refinement: 1,
            zero_boundary: false,
            quadrature_points: 5,
            tolerance: 1e-11,
            max_iterations: 4000,
            precision: Precision::F32,
        }
    }
}

/// Peak bytes per lattice point of a least-squares fit: about a dozen f64 vectors
/// (values, right-hand side, diagonal, CG state) and the f32 result.
const LEAST_SQUARES_BYTES_PER_POINT: usize = 112;

/// Peak bytes per lattice point of an interpolating fit: values, ordinates, result.
const INTERPOLATE_BYTES_PER_POINT: usize = 24;

/// Fits `g` (a function of world coordinates) on `grid` into a BT Volume. Fails with
/// [`Error::TooLarge`] before allocating when the lattice exceeds
/// [`MAX_LATTICE_VALUES`](crate::error::MAX_LATTICE_VALUES) or the estimated memory exceeds
/// [`memory_limit`](crate::error::memory_limit), and with [`Error::InvalidArgument`]
/// when `g` returns NaN or infinity.
pub fn fit(
    g: &(dyn Fn([f64; 3]) -> f64 + Sync),
    grid: &Grid,
    opts: &FitOptions,
) -> Result<BtVolume> {
    fit_with_progress(g, grid, opts, &Progress::none())
}

/// [`fit`] reporting to `progress`; [`Error::Cancelled`] when it is cancelled.
pub fn fit_with_progress(
    g: &(dyn Fn([f64; 3]) -> f64 + Sync),
    grid: &Grid,
    opts: &FitOptions,
    progress: &Progress,
) -> Result<BtVolume> {
    fit_in(g, grid, opts, progress.stage())
}

/// [`fit`] reporting into `stage`.
pub(crate) fn fit_in(
    g: &(dyn Fn([f64; 3]) -> f64 + Sync),
    grid: &Grid,
    opts: &FitOptions,
    stage: Stage,
) -> Result<BtVolume> {
    stage.report(0.0)?;
    grid.transform.validate()?;
    if grid.voxels.contains(&0) {
        return Err(invalid(format!(
            "fit box {:?} must have >= 1 voxel per axis",
            grid.voxels
        )));
    }
    if !(1..=16).contains(&opts.refinement) {
        return Err(invalid(format!(
            "refinement {} must be in 1..=16",
            opts.refinement
        )));
    }
    if !(2..=12).contains(&opts.quadrature_points) {
        return Err(invalid("quadrature_points must be in 2..=12"));
    }
    let r = opts.refinement;
    let cubes = grid.voxels.map(|v| v.saturating_mul(r));
    let (dims, points) = LatticeDims::checked(cubes, "fit lattice")?;
    // f64 values, ordinates and the conjugate-gradient vectors per lattice point.
    let per_point = match opts.mode {
        FitMode::LeastSquares => LEAST_SQUARES_BYTES_PER_POINT,
        FitMode::Interpolate => INTERPOLATE_BYTES_PER_POINT,
    };
    check_memory(points.saturating_mul(per_point), "the fit")?;
    let values = sample_lattice(g, &dims, r, &grid.transform, stage.sub(0.0, 0.1))?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "the function is not finite at lattice point {i}"
        )));
    }
    let mut ord = values_to_ordinates(&values, &dims)?;
    if opts.zero_boundary {
        zero_boundary(&mut ord, &dims);
    }
    if opts.mode == FitMode::LeastSquares {
        ord = least_squares(g, &dims, r, &grid.transform, opts, ord, stage.sub(0.1, 1.0))?;
    }
    if let Some(i) = ord.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "the function is not finite near lattice point {i}"
        )));
    }
    let mut ord32 = try_with_capacity(ord.len(), "the fitted ordinates")?;
    ord32.extend(ord.iter().map(|&v| v as f32));
    drop(ord);
    stage.report(1.0)?;
    BtVolume::from_lattice(cubes, r, ord32, grid.transform, opts.precision)
}

/// Values of `g` at every lattice point (x fastest).
fn sample_lattice(
    g: &(dyn Fn([f64; 3]) -> f64 + Sync),
    dims: &LatticeDims,
    r: usize,
    t: &WorldTransform,
    stage: Stage,
) -> Result<Vec<f64>> {
    let p = dims.points();
    let step = 1.0 / (3 * r) as f64;
    let mut out = try_zeroed(dims.len(), "the fit's lattice values")?;
    let done = stage.counter(p[2]);
    out.par_chunks_mut(p[0] * p[1])
        .enumerate()
        .try_for_each(|(z, plane)| {
            done.check()?;
            for y in 0..p[1] {
                for x in 0..p[0] {
                    plane[x + p[0] * y] =
                        g(t.to_world([x as f64 * step, y as f64 * step, z as f64 * step]));
                }
            }
            done.add(1)
        })?;
    Ok(out)
}

fn zero_boundary(ord: &mut [f64], dims: &LatticeDims) {
    let p = dims.points();
    for z in 0..p[2] {
        for y in 0..p[1] {
            for x in 0..p[0] {
                if is_boundary([x, y, z], p) {
                    ord[dims.index([x, y, z])] = 0.0;
                }
            }
        }
    }
}

#[inline]
fn is_boundary(m: [usize; 3], p: [usize; 3]) -> bool {
    (0..3).any(|d| m[d] == 0 || m[d] == p[d] - 1)
}

/// One term of a value-to-ordinate stencil: lattice offset and weight.
pub type StencilTerm = ([i32; 3], f64);

/// For each of the 27 lattice phases `p = m mod 3` (index `px + 3 py + 9 pz`), the
/// stencil that turns the field's values at lattice points into the Bernstein ordinate
/// at `m`. Vertices keep their value; a third-of-edge point uses the 4 values on its
/// edge; a face centroid the 10 values on its face triangle. Faces and edges are
/// shared between tetrahedra, so the result is C0 by construction.
pub fn phase_stencils() -> &'static [Vec<StencilTerm>; 27] {
    static S: OnceLock<[Vec<StencilTerm>; 27]> = OnceLock::new();
    S.get_or_init(|| std::array::from_fn(|i| build_stencil([i % 3, (i / 3) % 3, i / 9])))
}

fn add(a: [i32; 3], b: [i32; 3]) -> [i32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Edge rule: the ordinate one third of the way from `near` to `far` (both offsets
/// relative to that point), `(-5 f0 + 18 f1 - 9 f2 + 2 f3) / 6`.
fn edge_terms(
    at: [i32; 3],
    near: [i32; 3],
    far: [i32; 3],
    w: f64,
    out: &mut BTreeMap<[i32; 3], f64>,
) {
    let d = [-near[0], -near[1], -near[2]];
    let pts = [add(at, near), at, add(at, d), add(at, far)];
    for (pt, c) in pts.iter().zip([-5.0, 18.0, -9.0, 2.0]) {
        *out.entry(*pt).or_insert(0.0) += w * c / 6.0;
    }
}

fn build_stencil(p: [usize; 3]) -> Vec<StencilTerm> {
    let mut m = BTreeMap::new();
    match classify_phase(p) {
        PointKind::Vertex => {
            m.insert([0, 0, 0], 1.0);
        }
        PointKind::Edge { near, far } => edge_terms([0, 0, 0], near, far, 1.0, &mut m),
        PointKind::Face { corners } => {
            // b = (27 f(c) - sum f(vertices) - 3 sum b(edge points)) / 6
            *m.entry([0, 0, 0]).or_insert(0.0) += 27.0 / 6.0;
            for c in corners {
                *m.entry(c).or_insert(0.0) -= 1.0 / 6.0;
            }
            for a in 0..3 {
                for b in 0..3 {
                    if a == b {
                        continue;
                    }
                    let (x, y) = (corners[a], corners[b]);
                    // Edge point one third from x to y.
                    let e = [
                        x[0] + (y[0] - x[0]) / 3,
                        x[1] + (y[1] - x[1]) / 3,
                        x[2] + (y[2] - x[2]) / 3,
                    ];
                    let near = [x[0] - e[0], x[1] - e[1], x[2] - e[2]];
                    let far = [y[0] - e[0], y[1] - e[1], y[2] - e[2]];
                    edge_terms(e, near, far, -3.0 / 6.0, &mut m);
                }
            }
        }
    }
    m.into_iter().filter(|(_, w)| *w != 0.0).collect()
}

/// Field values at every lattice point -> Bernstein ordinates (x fastest, same dims).
pub fn values_to_ordinates<T>(values: &[T], dims: &LatticeDims) -> Result<Vec<T>>
where
    T: Copy + Send + Sync + Into<f64> + FromF64,
{
    let p = dims.points();
    let (sy, sz) = (p[0] as isize, (p[0] * p[1]) as isize);
    // Stencils as linear offsets for this lattice.
    let lin: Vec<Vec<(isize, f64)>> = phase_stencils()
        .iter()
        .map(|st| {
            st.iter()
                .map(|&(o, w)| (o[0] as isize + o[1] as isize * sy + o[2] as isize * sz, w))
                .collect()
        })
        .collect();
    let mut out: Vec<T> = crate::error::try_with_capacity(values.len(), "the ordinates")?;
    out.extend_from_slice(values);
    out.par_chunks_mut(p[0] * p[1])
        .enumerate()
        .for_each(|(z, plane)| {
            for (y, row) in plane.chunks_mut(p[0]).enumerate() {
                let base = (p[0] * (y + p[1] * z)) as isize;
                let ph_yz = 3 * (y % 3) + 9 * (z % 3);
                // Each x phase of the row on its own, with its stencil's length known
                // to the compiler (edge points 4 terms, face points 10).
                for px in 0..3 {
                    let terms = &lin[ph_yz + px];
                    match terms.len() {
                        _ if ph_yz + px == 0 => {}
                        4 => apply_stencil(4, terms, values, base, row, px),
                        10 => apply_stencil(10, terms, values, base, row, px),
                        n => apply_stencil(n, terms, values, base, row, px),
                    }
                }
            }
        });
    Ok(out)
}

/// `row[x] = sum of w * values[base + x + off]` over the `n` `terms` (in order), for the
/// row's points `x = px, px + 3, ...`.
#[inline(always)]
fn apply_stencil<T>(
    n: usize,
    terms: &[(isize, f64)],
    values: &[T],
    base: isize,
    row: &mut [T],
    px: usize,
) where
    T: Copy + Into<f64> + FromF64,
{
    let terms = &terms[..n];
    for (x, o) in row.iter_mut().enumerate().skip(px).step_by(3) {
        let at = base + x as isize;
        let mut acc = 0.0f64;
        for &(off, w) in terms {
            acc += w * values[(at + off) as usize].into();
        }
        *o = T::from_f64(acc);
    }
}

/// Conversion from f64 used by generic lattice code.
pub trait FromF64 {
    /// Converts (rounding) from f64.
    fn from_f64(v: f64) -> Self;
}
impl FromF64 for f32 {
    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}
impl FromF64 for f64 {
    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
}

/// Gauss-Legendre nodes and weights on `[0, 1]`.
#[must_use]
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            if n == 1 {
                p0 = 1.0;
                p1 = z;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[i] = 0.5 * (1.0 - z);
        w[i] = 1.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Quadrature on the reference tetrahedron in barycentric coordinates, weights summing
/// to 1 (collapsed Gauss-Legendre rule; exact for degree `2n - 3`).
#[must_use]
pub fn tet_quadrature(n: usize) -> Vec<([f64; 4], f64)> {
    let (x, w) = gauss_legendre(n);
    let mut out = Vec::with_capacity(n * n * n);
    for (i, &u) in x.iter().enumerate() {
        for (j, &v) in x.iter().enumerate() {
            for (k, &t) in x.iter().enumerate() {
                let l1 = u;
                let l2 = (1.0 - u) * v;
                let l3 = (1.0 - u) * (1.0 - v) * t;
                let l0 = 1.0 - l1 - l2 - l3;
                let wt = 6.0 * w[i] * w[j] * w[k] * (1.0 - u) * (1.0 - u) * (1.0 - v);
                out.push(([l0, l1, l2, l3], wt));
            }
        }
    }
    out
}

/// The 20x20 Bernstein mass matrix of a tetrahedron of unit volume.
#[must_use]
pub fn tet_mass_matrix() -> [[f64; 20]; 20] {
    let fact = |n: u32| (1..=n).map(|k| k as f64).product::<f64>();
    let mut m = [[0.0; 20]; 20];
    for (a, ma) in MULTI_INDICES.iter().enumerate() {
        for (b, mb) in MULTI_INDICES.iter().enumerate() {
            let mut num = 1.0;
            let mut den = 1.0;
            for d in 0..4 {
                num *= fact((ma[d] + mb[d]) as u32);
                den *= fact(ma[d] as u32) * fact(mb[d] as u32);
            }
            m[a][b] = 36.0 * 6.0 * num / (fact(9) * den);
        }
    }
    m
}

/// Index of tetrahedron `h`'s coefficient `a` in the 4x4x4 block of its cube.
fn local64(h: usize, a: usize) -> usize {
    let o = TET_OFFSETS[h][a];
    o[0] as usize + 4 * o[1] as usize + 16 * o[2] as usize
}

/// The 64x64 mass matrix of one cube (sum of its 6 tetrahedra) on the cube's 4x4x4
/// lattice block.
fn cube_mass_matrix() -> Vec<f64> {
    let m = tet_mass_matrix();
    let mut out = vec![0.0; 64 * 64];
    for h in 0..6 {
        for a in 0..20 {
            for b in 0..20 {
                out[local64(h, a) * 64 + local64(h, b)] += m[a][b];
            }
        }
    }
    out
}

/// Cube z-slabs per parallel job. Fixed, so results do not depend on the thread count.
const SLABS_PER_JOB: usize = 2;

/// Runs `per_cube` on every cube (it fills the cube's 64 local contributions) and
/// sums the contributions into a lattice vector, deterministically.
fn assemble_cubes<F>(dims: &LatticeDims, per_cube: F) -> Vec<f64>
where
    F: Fn([usize; 3], &mut [f64; 64]) + Sync,
{
    let c = dims.cubes;
    let p = dims.points();
    let plane = p[0] * p[1];
    let jobs: Vec<usize> = (0..c[2]).step_by(SLABS_PER_JOB).collect();
    let parts: Vec<(usize, Vec<f64>)> = jobs
        .par_iter()
        .map(|&z0| {
            let z1 = (z0 + SLABS_PER_JOB).min(c[2]);
            let planes = 3 * (z1 - z0) + 1;
            let mut buf = vec![0.0; planes * plane];
            let mut local = [0.0; 64];
            for z in z0..z1 {
                for y in 0..c[1] {
                    for x in 0..c[0] {
                        local.fill(0.0);
                        per_cube([x, y, z], &mut local);
                        let base = 3 * x + p[0] * (3 * y + p[1] * (3 * (z - z0)));
                        for dz in 0..4 {
                            for dy in 0..4 {
                                let row = base + p[0] * dy + plane * dz;
                                for dx in 0..4 {
                                    buf[row + dx] += local[dx + 4 * dy + 16 * dz];
                                }
                            }
                        }
                    }
                }
            }
            (3 * z0 * plane, buf)
        })
        .collect();
    let mut out = vec![0.0; dims.len()];
    for (start, buf) in parts {
        for (o, v) in out[start..start + buf.len()].iter_mut().zip(buf) {
            *o += v;
        }
    }
    out
}

/// Gathers the 4x4x4 lattice block of cube `c`.
#[inline]
fn gather64(x: &[f64], dims: &LatticeDims, c: [usize; 3]) -> [f64; 64] {
    let p = dims.points();
    let base = dims.cube_base(c);
    let mut out = [0.0; 64];
    for dz in 0..4 {
        for dy in 0..4 {
            let row = base + p[0] * dy + p[0] * p[1] * dz;
            out[16 * dz + 4 * dy..16 * dz + 4 * dy + 4].copy_from_slice(&x[row..row + 4]);
        }
    }
    out
}

/// Dot product with a fixed reduction order.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    const CHUNK: usize = 1 << 14;
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(u, v)| u * v).sum::<f64>())
        .collect();
    parts.iter().sum()
}

fn least_squares(
    g: &(dyn Fn([f64; 3]) -> f64 + Sync),
    dims: &LatticeDims,
    r: usize,
    t: &WorldTransform,
    opts: &FitOptions,
    x0: Vec<f64>,
    stage: Stage,
) -> Result<Vec<f64>> {
    let quad = tet_quadrature(opts.quadrature_points);
    let qbasis: Vec<[f64; 20]> = quad.iter().map(|(l, _)| basis(*l)).collect();
    let inv_r = 1.0 / r as f64;
    // PASS 1: right-hand side, the integral of g times each basis function.
    let rhs = assemble_cubes(dims, |c, local| {
        for h in 0..6 {
            for ((l, w), bq) in quad.iter().zip(&qbasis) {
                let f = from_barycentric(*l, h);
                let v = [
                    (c[0] as f64 + f[0]) * inv_r,
                    (c[1] as f64 + f[1]) * inv_r,
                    (c[2] as f64 + f[2]) * inv_r,
                ];
                let gv = w * g(t.to_world(v));
                for a in 0..20 {
                    local[local64(h, a)] += gv * bq[a];
                }
            }
        }
    });
    if let Some(i) = rhs.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "the function is not finite near lattice point {i}"
        )));
    }
    stage.report(0.1)?;
    let cm = cube_mass_matrix();
    let p = dims.points();
    let free: Vec<bool> = (0..dims.len())
        .map(|i| {
            let m = [i % p[0], (i / p[0]) % p[1], i / (p[0] * p[1])];
            !(opts.zero_boundary && is_boundary(m, p))
        })
        .collect();
    let apply = |x: &[f64]| -> Vec<f64> {
        let mut y = assemble_cubes(dims, |c, local| {
            let xl = gather64(x, dims, c);
            for (i, row) in cm.chunks_exact(64).enumerate() {
                local[i] = row.iter().zip(xl.iter()).map(|(a, b)| a * b).sum();
            }
        });
        for (v, &f) in y.iter_mut().zip(&free) {
            if !f {
                *v = 0.0;
            }
        }
        y
    };
    // Jacobi preconditioner: the diagonal of the assembled matrix.
    let diag = assemble_cubes(dims, |_, local| {
        for (i, l) in local.iter_mut().enumerate() {
            *l = cm[i * 64 + i];
        }
    });
    let inv_diag: Vec<f64> = diag
        .iter()
        .zip(&free)
        .map(|(d, &f)| if f { 1.0 / d } else { 0.0 })
        .collect();
    // PASS 2: preconditioned conjugate gradients from the interpolating guess.
    let mut x = x0;
    let ax = apply(&x);
    let mut res: Vec<f64> = rhs
        .iter()
        .zip(&ax)
        .zip(&free)
        .map(|((b, a), &f)| if f { b - a } else { 0.0 })
        .collect();
    let bnorm = dot(&rhs, &rhs).sqrt().max(f64::MIN_POSITIVE);
    let mut z: Vec<f64> = res.iter().zip(&inv_diag).map(|(r, d)| r * d).collect();
    let mut dir = z.clone();
    let mut rz = dot(&res, &z);
    let mut rel = dot(&res, &res).sqrt() / bnorm;
    // Progress: the residual's way down to the tolerance, on a log scale.
    let rel0 = rel.max(opts.tolerance * 10.0);
    let cg = stage.sub(0.1, 1.0);
    let mut it = 0;
    while rel > opts.tolerance && it < opts.max_iterations {
        cg.report((rel0 / rel).ln() / (rel0 / opts.tolerance).ln())?;
        let q = apply(&dir);
        let dq = dot(&dir, &q);
        if dq <= 0.0 || !dq.is_finite() {
            break;
        }
        let alpha = rz / dq;
        x.par_iter_mut()
            .zip(&dir)
            .for_each(|(xi, d)| *xi += alpha * d);
        res.par_iter_mut()
            .zip(&q)
            .for_each(|(ri, qi)| *ri -= alpha * qi);
        z.par_iter_mut()
            .zip(&res)
            .zip(&inv_diag)
            .for_each(|((zi, ri), d)| *zi = ri * d);
        let rz_new = dot(&res, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        dir.par_iter_mut()
            .zip(&z)
            .for_each(|(di, zi)| *di = zi + beta * *di);
        rel = dot(&res, &res).sqrt() / bnorm;
        it += 1;
    }
    if rel > opts.tolerance.max(1e-7) {
        return Err(Error::NoConvergence(format!(
            "least-squares fit stopped at relative residual {rel:.3e} after {it} iterations"
        )));
    }
    Ok(x)
}
