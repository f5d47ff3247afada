//! Convolution of a sampled volume with a BT filter into a new BT Volume (paper
//! equation 13), three ways:
//!
//! * [`ConvolveMethod::Lattice`]: integer shifts map the ordinate lattice to itself, so
//!   the output ordinates are `F[m] = sum_n v[n] H[m - 3 r n]`. Splitting
//!   `m = 3 r q + p` gives `(3r)^3` ordinary 3D convolutions of `v`, one per phase `p`,
//!   with the sub-kernels `H_p[t] = H[3 r t + p]`. Exact, no per-tetrahedron work.
//! * [`ConvolveMethod::Separable`]: for separable kernels, the exact reconstruction
//!   `v * h` at every lattice point by 1D passes per axis, then the local
//!   value-to-Bernstein stencil. Equals the lattice path with an interpolated filter.
//! * [`ConvolveMethod::Reference`]: equation 13 evaluated per output tetrahedron by
//!   summing the shifted filter tetrahedra; slow and obviously correct, for tests.

use rayon::prelude::*;

use crate::btvolume::{BtVolume, Ordinates, Precision};
use crate::error::{check_memory, invalid, try_zeroed, Error, Result};
use crate::fit::values_to_ordinates;
use crate::kernel::{BtFilter, Kernel};
use crate::lattice::LatticeDims;
use crate::progress::{Progress, Stage};
use crate::reconstruction::Reconstruction;
use crate::volume::{Boundary, SampledVolume};

/// Which algorithm computes the convolution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ConvolveMethod {
    /// Phase-split lattice convolution (default; any kernel).
    #[default]
    Lattice,
    /// Separable passes + interpolation stencil (separable kernels only).
    Separable,
    /// Per-tetrahedron equation 13 (slow reference).
    Reference,
}

/// Which filter's gradient gives a convolved BT Volume's shading normals (the
/// [`Reconstruction`] it keeps; the surface is the BT surface either way).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadingFilter {
    /// The reconstruction kernel itself: normals are the gradient of the field the BT
    /// Volume approximates.
    Kernel,
    /// [`SMOOTH_SHADING_KERNEL`] on the raw samples: smoother normals on noisy data,
    /// as marching cubes' central differences are; the surface stays where the kernel
    /// puts it.
    Smooth,
}

/// The kernel of [`ShadingFilter::Smooth`]: a Gaussian of sigma 0.7 voxels (radius 3).
/// Chosen by `cargo bench --bench smoothness`: the least smoothing tried whose normals
/// turn no more than vtkFlyingEdges3D's on the MRI and CT heads (the cubic B-spline's
/// turn 7% more on the MRI).
pub const SMOOTH_SHADING_KERNEL: Kernel = Kernel::Gaussian {
    sigma: 0.7,
    radius: 3,
};

/// How a convolved BT Volume holds its ordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Storage {
    /// The whole ordinate lattice, made at once (27 values per voxel).
    #[default]
    Lattice,
    /// The samples; ordinates made brick by brick where a requested level can be, and
    /// cached (lattice method; bit-identical to it).
    OnDemand {
        /// Brick edge in BT cubes (default [`crate::defaults::BRICK_CUBES`]).
        brick_cubes: usize,
        /// Cache budget in bytes (default [`crate::defaults::cache_budget`]).
        cache_bytes: usize,
    },
}

impl Storage {
    /// On demand, with the default brick size and cache budget.
    #[must_use]
    pub fn on_demand() -> Self {
        Storage::OnDemand {
            brick_cubes: crate::defaults::BRICK_CUBES,
            cache_bytes: crate::defaults::cache_budget(),
        }
    }
}

/// Options of [`convolve`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvolveOptions {
    /// Rule for samples outside the volume.
    pub boundary: Boundary,
    /// Algorithm.
    pub method: ConvolveMethod,
    /// Storage precision of the result.
    pub precision: Precision,
    /// The filter of the shading normals (default [`crate::defaults::SHADING`]).
    pub shading: ShadingFilter,
    /// Whole lattice or on demand (which ignores `method`: it is the lattice method).
    pub storage: Storage,
}

impl Default for ConvolveOptions {
    fn default() -> Self {
        Self {
            boundary: Boundary::default(),
            method: ConvolveMethod::default(),
            precision: Precision::default(),
            shading: crate::defaults::SHADING,
            storage: Storage::Lattice,
        }
    }
}

/// Convolves `volume` with `filter` into a BT Volume over the volume's box
/// `[0, n - 1]` per axis, with the volume's world transform.
pub fn convolve(
    volume: &SampledVolume,
    filter: &BtFilter,
    opts: &ConvolveOptions,
) -> Result<BtVolume> {
    convolve_with_progress(volume, filter, opts, &Progress::none())
}

/// [`convolve`] reporting to `progress`; [`Error::Cancelled`](crate::Error) when it is
/// cancelled, with nothing kept.
pub fn convolve_with_progress(
    volume: &SampledVolume,
    filter: &BtFilter,
    opts: &ConvolveOptions,
    progress: &Progress,
) -> Result<BtVolume> {
    let stage = progress.stage();
    let n = volume.dims();
    if n.iter().any(|&d| d < 2) {
        return Err(invalid(format!(
            "convolution needs at least 2 samples per axis, got {n:?}"
        )));
    }
    stage.report(0.0)?;
    let r = filter.refinement();
    let cubes = n.map(|d| (d - 1).saturating_mul(r));
    if let Storage::OnDemand {
        brick_cubes,
        cache_bytes,
    } = opts.storage
    {
        let bt = convolve_on_demand(volume, filter, opts, brick_cubes, cache_bytes, cubes, stage)?;
        stage.report(1.0)?;
        return Ok(bt);
    }
    let (dims, points) = LatticeDims::checked(cubes, "output lattice")?;
    // f32 output (and, separable, the values before the stencil), f16 copy, padded
    // and prefiltered (f64) copies of the samples.
    // The reconstruction kept for shading normals holds another padded f32 copy.
    let bytes = points
        .saturating_mul(12)
        .saturating_add(volume.data().len().saturating_mul(20));
    check_memory(bytes, "the convolution")?;
    let raw = volume;
    let coeffs;
    let volume = if filter.kernel().needs_prefilter() {
        coeffs = prefilter_in(volume, opts.boundary, stage.sub(0.0, 0.1))?;
        &coeffs
    } else {
        volume
    };
    let ord = match opts.method {
        ConvolveMethod::Lattice => {
            lattice_convolve(volume, filter, opts.boundary, &dims, stage.sub(0.1, 1.0))?
        }
        ConvolveMethod::Separable => {
            if !filter.kernel().is_separable() {
                return Err(invalid(format!(
                    "the separable method needs a separable kernel, not {}",
                    filter.kernel().name()
                )));
            }
            separable_convolve(
                volume,
                filter.kernel(),
                r,
                opts.boundary,
                &dims,
                stage.sub(0.1, 1.0),
            )?
        }
        ConvolveMethod::Reference => {
            reference_convolve(volume, filter, opts.boundary, &dims, stage.sub(0.1, 1.0))?
        }
    };
    stage.report(1.0)?;
    let mut bt = BtVolume::from_lattice(cubes, r, ord, volume.transform(), opts.precision)?;
    bt.set_reconstruction(shading_reconstruction(raw, volume, filter, opts)?);
    Ok(bt)
}

/// The reconstruction a convolved volume's shading normals come from: the kernel's
/// (on the prefiltered samples `coeffs`) or the smooth filter's (on the `raw` samples).
fn shading_reconstruction(
    raw: &SampledVolume,
    coeffs: &SampledVolume,
    filter: &BtFilter,
    opts: &ConvolveOptions,
) -> Result<Option<std::sync::Arc<Reconstruction>>> {
    Ok(match opts.shading {
        ShadingFilter::Kernel => Reconstruction::new(coeffs, filter.kernel(), opts.boundary)?,
        ShadingFilter::Smooth => Reconstruction::new(raw, &SMOOTH_SHADING_KERNEL, opts.boundary)?,
    }
    .map(std::sync::Arc::new))
}

/// [`convolve`] into an on-demand BT Volume: the padded samples and the brick bounds
/// now, the ordinates later, per brick.
fn convolve_on_demand(
    volume: &SampledVolume,
    filter: &BtFilter,
    opts: &ConvolveOptions,
    brick_cubes: usize,
    cache_bytes: usize,
    cubes: [usize; 3],
    stage: Stage,
) -> Result<BtVolume> {
    let (dims, _) = LatticeDims::checked_within(
        cubes,
        crate::ondemand::MAX_POINTS,
        "output lattice (on demand)",
    )?;
    // At most three f32 copies of the samples at once besides the input (kernel
    // shading: the prefiltered ones, their padded copy, the reconstruction's; else
    // the padded (prefiltered) copy and the reconstruction's).
    check_memory(
        volume.data().len().saturating_mul(12),
        "the on-demand convolution",
    )?;
    let (plan, shading) = if !filter.kernel().needs_prefilter() {
        (LatticePlan::new(volume, filter, opts.boundary)?, None)
    } else if opts.shading == ShadingFilter::Kernel {
        // The kernel's reconstruction reads the coefficients too.
        let coeffs = prefilter_in(volume, opts.boundary, stage.sub(0.0, 0.4))?;
        let plan = LatticePlan::new(&coeffs, filter, opts.boundary)?;
        let kernel_shading = shading_reconstruction(volume, &coeffs, filter, opts)?;
        (plan, Some(kernel_shading))
    } else {
        // The smooth filter reads the raw samples: the coefficients exist only padded.
        let plan = LatticePlan::prefiltered(volume, filter, opts.boundary, stage.sub(0.0, 0.4))?;
        (plan, None)
    };
    stage.report(0.6)?;
    let shading = match shading {
        Some(s) => s,
        None => shading_reconstruction(volume, volume, filter, opts)?,
    };
    let od = crate::ondemand::OnDemand::new(plan, dims, brick_cubes, opts.precision, cache_bytes)?;
    let mut bt = BtVolume::from_on_demand(dims, filter.refinement(), volume.transform(), od)?;
    bt.set_reconstruction(shading);
    Ok(bt)
}

/// One non-zero row of a phase sub-kernel: `(tz, ty, first tap, taps)`.
type TapRow = (usize, usize, usize, Vec<f32>);

/// The lattice convolution of one volume with one filter, ready to make any box of
/// output ordinates: the padded (prefiltered) samples and the non-zero sub-kernel rows
/// of every phase. Each ordinate is the same sum in the same order whichever box it is
/// made in, so the whole lattice ([`lattice_convolve`]) and the bricks an on-demand
/// BT Volume makes ([`crate::ondemand`]) agree bit for bit.
pub(crate) struct LatticePlan {
    /// The samples padded by the filter radius, x fastest.
    pad: Vec<f32>,
    /// Padded lengths (x, y, z).
    pad_len: [usize; 3],
    /// Per phase `px + ph (py + ph pz)`, its sub-kernel rows (taps reversed so that
    /// `acc[q] += sum_k w[k] * row[q + k]`).
    tap_rows: Vec<Vec<TapRow>>,
    /// Phases per axis: `3 * refinement`.
    ph: usize,
    /// Filter radius in samples.
    radius: usize,
}

impl LatticePlan {
    /// Pads `volume` (already prefiltered where the kernel needs it) and splits the
    /// filter into its phase sub-kernels.
    pub(crate) fn new(
        volume: &SampledVolume,
        filter: &BtFilter,
        boundary: Boundary,
    ) -> Result<Self> {
        Ok(Self::from_padded(
            volume.padded(filter.radius(), boundary)?,
            filter,
        ))
    }

    /// [`Self::new`] of `volume` prefiltered ([`prefilter_bspline`]) in its padded copy:
    /// the same plan, without the unpadded prefiltered copy.
    pub(crate) fn prefiltered(
        volume: &SampledVolume,
        filter: &BtFilter,
        boundary: Boundary,
        stage: Stage,
    ) -> Result<Self> {
        Ok(Self::from_padded(
            prefilter_padded(volume, boundary, filter.radius(), stage)?,
            filter,
        ))
    }

    /// The plan of samples already padded by the filter radius.
    fn from_padded(pad: ndarray::Array3<f32>, filter: &BtFilter) -> Self {
        let big_r = filter.radius();
        let ph = 3 * filter.refinement();
        let h = filter
            .bt()
            .ordinates()
            .map(Ordinates::to_f32)
            .unwrap_or_default();
        let hd = filter.bt().dims().points()[0];
        let (pz, py, px) = pad.dim();
        let taps = 2 * big_r + 1;
        let tap_rows = (0..ph * ph * ph)
            .map(|phase| {
                let (px, py, pz) = (phase % ph, (phase / ph) % ph, phase / (ph * ph));
                let mut rows = Vec::new();
                for tz in (0..taps).take_while(|&t| ph * t + pz < hd) {
                    for ty in (0..taps).take_while(|&t| ph * t + py < hd) {
                        let (hz, hy) = (ph * tz + pz, ph * ty + py);
                        let w: Vec<f32> = (0..taps)
                            .map(|k| {
                                let hx = ph * (taps - 1 - k) + px;
                                if hx < hd {
                                    h[(hz * hd + hy) * hd + hx]
                                } else {
                                    0.0
                                }
                            })
                            .collect();
                        // Only the span of non-zero taps (zero-boundary filters end in zeros).
                        if let Some(k0) = w.iter().position(|&v| v != 0.0) {
                            let k1 = w.iter().rposition(|&v| v != 0.0).unwrap_or(k0);
                            rows.push((tz, ty, k0, w[k0..=k1].to_vec()));
                        }
                    }
                }
                rows
            })
            .collect();
        Self {
            pad: pad.into_raw_vec_and_offset().0,
            pad_len: [px, py, pz],
            tap_rows,
            ph,
            radius: big_r,
        }
    }

    /// The padded samples (x fastest) and their lengths (x, y, z).
    pub(crate) fn padded(&self) -> (&[f32], [usize; 3]) {
        (&self.pad, self.pad_len)
    }

    /// Filter radius in samples: output point `m` reads the padded samples
    /// `m / ph ..= m / ph + 2 radius` per axis.
    pub(crate) fn radius(&self) -> usize {
        self.radius
    }

    /// Phases per axis (`3 * refinement`).
    pub(crate) fn phases(&self) -> usize {
        self.ph
    }

    /// For each phase, the sums of its positive and of its negative weights, and its
    /// number of taps: what an ordinate of that phase can reach from bounded samples.
    pub(crate) fn weight_sums(&self) -> Vec<(f64, f64, usize)> {
        self.tap_rows
            .iter()
            .map(|rows| {
                let (mut pos, mut neg, mut n) = (0.0, 0.0, 0);
                for (_, _, _, w) in rows {
                    for &v in w {
                        if v > 0.0 {
                            pos += v as f64;
                        } else {
                            neg += v as f64;
                        }
                    }
                    n += w.len();
                }
                (pos, neg, n)
            })
            .collect()
    }

    /// The ordinates of the lattice points `lo <= m < hi` into `out`, whose point
    /// `lo + (i, j, k)` is at `i + strides[0] j + strides[1] k`.
    pub(crate) fn fill_box(
        &self,
        lo: [usize; 3],
        hi: [usize; 3],
        out: &mut [f32],
        strides: [usize; 2],
    ) {
        self.fill_box_step(lo, hi, 1, out, strides);
    }

    /// [`Self::fill_box`] for every `x_step`-th point along x only (`lo[0]`,
    /// `lo[0] + x_step`, ...; point `i` of a row at `i / x_step`).
    pub(crate) fn fill_box_step(
        &self,
        lo: [usize; 3],
        hi: [usize; 3],
        x_step: usize,
        out: &mut [f32],
        strides: [usize; 2],
    ) {
        let (ph, big_r) = (self.ph, self.radius);
        let [px_len, py_len, _] = self.pad_len;
        for mz in lo[2]..hi[2] {
            let (qz, pz) = (mz / ph, mz % ph);
            for my in lo[1]..hi[1] {
                let (qy, py) = (my / ph, my % ph);
                let row0 = (my - lo[1]) * strides[0] + (mz - lo[2]) * strides[1];
                for px in (0..ph).filter(|&p| p % x_step == lo[0] % x_step) {
                    // The q with lo[0] <= q ph + px < hi[0].
                    let q0 = lo[0].saturating_sub(px).div_ceil(ph);
                    let q1 = hi[0].saturating_sub(px).div_ceil(ph);
                    if q1 <= q0 {
                        continue;
                    }
                    let rows = &self.tap_rows[px + ph * (py + ph * pz)];
                    let src = |tz: usize, ty: usize, k0: usize| {
                        let (zrow, yrow) = (qz + 2 * big_r - tz, qy + 2 * big_r - ty);
                        &self.pad[(zrow * py_len + yrow) * px_len + k0..]
                    };
                    // Output q0 at `first`, the next ones `ph / x_step` apart (exact: ph
                    // is a multiple of 3 and the phases kept are those of lo[0]).
                    let first = row0 + (q0 * ph + px - lo[0]) / x_step;
                    correlate_rows(q0, q1, rows, &src, &mut out[first..], ph / x_step);
                }
            }
        }
    }

    /// The whole lattice of `dims`, one z-plane at a time in parallel.
    pub(crate) fn fill_lattice(&self, dims: &LatticeDims, stage: Stage) -> Result<Vec<f32>> {
        let l = dims.points();
        let plane = l[0] * l[1];
        let done = stage.counter(l[2]);
        let mut out = try_zeroed(dims.len(), "the lattice ordinates")?;
        out.par_chunks_mut(plane)
            .enumerate()
            .try_for_each(|(mz, oplane)| {
                done.check()?;
                self.fill_box([0, 0, mz], [l[0], l[1], mz + 1], oplane, [l[0], plane]);
                done.add(1)
            })?;
        Ok(out)
    }
}

/// PASS (lattice): the [`LatticePlan`] of the volume, made for the whole lattice.
fn lattice_convolve(
    volume: &SampledVolume,
    filter: &BtFilter,
    boundary: Boundary,
    dims: &LatticeDims,
    stage: Stage,
) -> Result<Vec<f32>> {
    LatticePlan::new(volume, filter, boundary)?.fill_lattice(dims, stage)
}

/// For every `q` in `q0..q1`, `sum over rows (tz, ty, k0, w) of sum_k w[k] *
/// src(tz, ty, k0)[q + k]`, into `out[(q - q0) * stride]`. Blocks of 16 outputs stay in
/// registers across all rows and taps (a short last block too, reading past its end
/// where the source row allows, and storing only its outputs); compiled for AVX-512 and
/// AVX2 with a runtime choice. No fused multiply-add, and every output adds the rows
/// and taps one at a time in the same order wherever it falls, so every target gives
/// bit-identical results and a piece of a volume (with ghost samples) convolves
/// bit-identically to the whole, wherever the piece starts.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
fn correlate_rows<'s>(
    q0: usize,
    q1: usize,
    rows: &[TapRow],
    src: &dyn Fn(usize, usize, usize) -> &'s [f32],
    out: &mut [f32],
    stride: usize,
) {
    const B: usize = 16;
    let mut q = q0;
    while q < q1 {
        let n = (q1 - q).min(B);
        let mut loc = [0f32; B];
        for (tz, ty, k0, w) in rows {
            let row = &src(*tz, *ty, *k0)[q..];
            if row.len() >= B + w.len() - 1 {
                let row = &row[..B + w.len() - 1];
                for (k, &wk) in w.iter().enumerate() {
                    let s = &row[k..k + B];
                    for j in 0..B {
                        loc[j] += wk * s[j];
                    }
                }
            } else {
                for (k, &wk) in w.iter().enumerate() {
                    for j in 0..n {
                        loc[j] += wk * row[j + k];
                    }
                }
            }
        }
        for (o, &v) in out[(q - q0) * stride..]
            .iter_mut()
            .step_by(stride)
            .zip(&loc[..n])
        {
            *o = v;
        }
        q += n;
    }
}

/// `out[i] = sum over (src, w) in rows of w * src[i]`, the rows added one at a time in
/// order (as `out[i] += w * src[i]` row after row from zero would), in blocks of 16
/// outputs kept in registers; vectorised like [`correlate_rows`].
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
fn combine_rows(out: &mut [f32], rows: &[(&[f32], f32)]) {
    const B: usize = 16;
    let mut blocks = out.chunks_exact_mut(B);
    let mut at = 0;
    for block in &mut blocks {
        let mut loc = [0f32; B];
        for &(src, w) in rows {
            let s = &src[at..at + B];
            for j in 0..B {
                loc[j] += w * s[j];
            }
        }
        block.copy_from_slice(&loc);
        at += B;
    }
    let rest = blocks.into_remainder();
    for (j, o) in rest.iter_mut().enumerate() {
        let mut v = 0f32;
        for &(src, w) in rows {
            v += w * src[at + j];
        }
        *o = v;
    }
}

/// 1D weights per phase: `w[p][j + R] = h1(p / P - j)` for `j in -R..=R`.
fn phase_weights(kernel: &Kernel, ph: usize) -> Vec<Vec<f32>> {
    let r = kernel.radius() as i64;
    (0..ph)
        .map(|p| {
            (-r..=r)
                .map(|j| {
                    kernel
                        .profile(p as f64 / ph as f64 - j as f64)
                        .unwrap_or(0.0) as f32
                })
                .collect()
        })
        .collect()
}

/// PASS (separable): exact reconstruction at every lattice point by three 1D passes
/// (x, then y, then z), then the value-to-ordinate stencil.
fn separable_convolve(
    volume: &SampledVolume,
    kernel: &Kernel,
    refinement: usize,
    boundary: Boundary,
    dims: &LatticeDims,
    stage: Stage,
) -> Result<Vec<f32>> {
    let r = kernel.radius();
    let ph = 3 * refinement;
    let w = phase_weights(kernel, ph);
    let pad = volume.padded(r, boundary)?;
    let (pz, py, px) = pad.dim();
    let pad = pad.as_slice().expect("standard layout");
    let l = dims.points();
    let taps = 2 * r + 1;
    // PASS 1: along x, (pz, py, px) -> (pz, py, lx).
    let mut a = try_zeroed(pz * py * l[0], "the separable x pass")?;
    a.par_chunks_mut(l[0])
        .enumerate()
        .try_for_each(|(row, out)| {
            stage.check()?;
            let src = &pad[row * px..(row + 1) * px];
            for (m, o) in out.iter_mut().enumerate() {
                let (q, p) = (m / ph, m % ph);
                *o = (0..taps).map(|t| w[p][t] * src[q + t]).sum();
            }
            Ok::<_, Error>(())
        })?;
    stage.report(0.2)?;
    // PASS 2: along y, (pz, py, lx) -> (pz, ly, lx).
    let mut b = try_zeroed(pz * l[1] * l[0], "the separable y pass")?;
    b.par_chunks_mut(l[1] * l[0])
        .enumerate()
        .try_for_each(|(z, out)| {
            stage.check()?;
            let mut rows = Vec::with_capacity(taps);
            for (m, orow) in out.chunks_mut(l[0]).enumerate() {
                let (q, p) = (m / ph, m % ph);
                rows.clear();
                rows.extend(
                    (0..taps)
                        .filter(|&t| w[p][t] != 0.0)
                        .map(|t| (&a[(z * py + q + t) * l[0]..][..l[0]], w[p][t])),
                );
                combine_rows(orow, &rows);
            }
            Ok::<_, Error>(())
        })?;
    drop(a);
    stage.report(0.4)?;
    // PASS 3: along z, (pz, ly, lx) -> (lz, ly, lx). The `ph` output planes of one
    // integer step `q` read the same input rows, so they are made together, row by row.
    let plane = l[0] * l[1];
    let mut vals = try_zeroed(dims.len(), "the separable z pass")?;
    vals.par_chunks_mut(ph * plane)
        .enumerate()
        .try_for_each(|(q, out)| {
            stage.check()?;
            let mut rows = Vec::with_capacity(taps);
            for y in 0..l[1] {
                for (p, oplane) in out.chunks_mut(plane).enumerate() {
                    let orow = &mut oplane[y * l[0]..(y + 1) * l[0]];
                    rows.clear();
                    rows.extend(
                        (0..taps)
                            .filter(|&t| w[p][t] != 0.0)
                            .map(|t| (&b[(q + t) * plane + y * l[0]..][..l[0]], w[p][t])),
                    );
                    combine_rows(orow, &rows);
                }
            }
            Ok::<_, Error>(())
        })?;
    drop(b);
    stage.report(0.7)?;
    // PASS 4: values -> Bernstein ordinates.
    values_to_ordinates(&vals, dims)
}

/// Equation 13 per tetrahedron: each output tetrahedron's 20 coefficients are the sum,
/// over the samples whose shifted filter covers it, of the sample times the matching
/// filter tetrahedron's coefficients.
fn reference_convolve(
    volume: &SampledVolume,
    filter: &BtFilter,
    boundary: Boundary,
    dims: &LatticeDims,
    stage: Stage,
) -> Result<Vec<f32>> {
    let r = filter.refinement() as i64;
    let big_r = filter.radius() as i64;
    let kb = filter.bt();
    let kcubes = (2 * big_r * r) as usize;
    let mut out = try_zeroed(dims.len(), "the lattice ordinates")?;
    let c = dims.cubes;
    for cz in 0..c[2] {
        stage.report(cz as f64 / c[2] as f64)?;
        for cy in 0..c[1] {
            for cx in 0..c[0] {
                let cube = [cx as i64, cy as i64, cz as i64];
                // Samples n with kernel cube c - r n + R r inside [0, 2 R r).
                let lo = |ci: i64| {
                    (ci - big_r * r + 1).div_euclid(r)
                        + i64::from((ci - big_r * r + 1).rem_euclid(r) != 0)
                };
                let hi = |ci: i64| (ci + big_r * r).div_euclid(r);
                for h in 0..6 {
                    let mut acc = [0f64; 20];
                    for nz in lo(cube[2])..=hi(cube[2]) {
                        for ny in lo(cube[1])..=hi(cube[1]) {
                            for nx in lo(cube[0])..=hi(cube[0]) {
                                let kc = [
                                    cube[0] - r * nx + big_r * r,
                                    cube[1] - r * ny + big_r * r,
                                    cube[2] - r * nz + big_r * r,
                                ];
                                if kc.iter().any(|&k| k < 0 || k as usize >= kcubes) {
                                    continue;
                                }
                                let v =
                                    volume.sample(nx as isize, ny as isize, nz as isize, boundary)
                                        as f64;
                                if v == 0.0 {
                                    continue;
                                }
                                let kt = kb.tet_coefficients(
                                    [kc[0] as usize, kc[1] as usize, kc[2] as usize],
                                    h,
                                );
                                for (a, k) in acc.iter_mut().zip(kt.iter()) {
                                    *a += v * k;
                                }
                            }
                        }
                    }
                    for (i, a) in dims.tet_indices([cx, cy, cz], h).iter().zip(acc) {
                        out[*i] = a as f32;
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Unser's cubic B-spline prefilter, exact for the boundary rule: solves
/// `(c[n-1] + 4 c[n] + c[n+1]) / 6 = v[n]` along each axis, with `c[-1]` and `c[N]`
/// given by the same rule, so the B-spline through the coefficients interpolates the
/// samples. In place on one f32 copy (each line solved in f64), in parallel: rows along
/// x, planes along y, and along z a plane-by-plane sweep over column blocks.
///
/// Errors: `TooLarge` when the copy cannot be allocated.
pub fn prefilter_bspline(volume: &SampledVolume, boundary: Boundary) -> Result<SampledVolume> {
    prefilter_in(volume, boundary, Progress::none().stage())
}

/// [`prefilter_bspline`] reporting to `stage` (and stopping when it is cancelled).
fn prefilter_in(volume: &SampledVolume, boundary: Boundary, stage: Stage) -> Result<SampledVolume> {
    Ok(volume.with_data(prefilter_padded(volume, boundary, 0, stage)?))
}

/// [`prefilter_bspline`] into a copy padded by `pad` per side with the boundary rule
/// (what [`SampledVolume::padded`] of the prefiltered volume gives, bit for bit,
/// without the unpadded copy), reporting to `stage`.
pub(crate) fn prefilter_padded(
    volume: &SampledVolume,
    boundary: Boundary,
    pad: usize,
    stage: Stage,
) -> Result<ndarray::Array3<f32>> {
    let [nx, ny, nz] = volume.dims();
    volume.padded_after(pad, boundary, |v, len| {
        let plane = len[0] * len[1];
        let inside = |i: usize, n: usize| (pad..pad + n).contains(&i);
        // x: the inside of each inside row.
        let sx = Sweep::new(nx, boundary);
        v.par_chunks_mut(len[0])
            .enumerate()
            .filter(|(r, _)| inside(r % len[1], ny) && inside(r / len[1], nz))
            .try_for_each_init(Vec::new, |line, (_, row)| {
                stage.check()?;
                let row = &mut row[pad..pad + nx];
                line.clear();
                line.extend(row.iter().map(|&x| x as f64));
                sx.solve(line);
                row.iter_mut()
                    .zip(line.iter())
                    .for_each(|(o, &x)| *o = x as f32);
                Ok::<_, Error>(())
            })?;
        stage.report(1.0 / 3.0)?;
        // y: each inside plane as ny rows of nx, swept together.
        let sy = Sweep::new(ny, boundary);
        v.par_chunks_mut(plane)
            .enumerate()
            .filter(|(z, _)| inside(*z, nz))
            .try_for_each_init(Vec::new, |buf, (_, pl)| {
                stage.check()?;
                let rows = || pl.chunks(len[0]).skip(pad).take(ny);
                buf.clear();
                rows().for_each(|r| buf.extend(r[pad..pad + nx].iter().map(|&x| x as f64)));
                sy.solve_rows(buf, nx);
                for (r, src) in pl.chunks_mut(len[0]).skip(pad).zip(buf.chunks(nx)) {
                    r[pad..pad + nx]
                        .iter_mut()
                        .zip(src)
                        .for_each(|(o, &x)| *o = x as f32);
                }
                Ok::<_, Error>(())
            })?;
        stage.report(2.0 / 3.0)?;
        // z: blocks of columns (parts of inside rows), each swept through all planes.
        let sz = Sweep::new(nz, boundary);
        const BLOCK: usize = 1024;
        let per_row = nx.div_ceil(BLOCK);
        let mut blocks: Vec<Vec<&mut [f32]>> =
            (0..ny * per_row).map(|_| Vec::with_capacity(nz)).collect();
        for pl in v.chunks_mut(plane).skip(pad).take(nz) {
            for (y, row) in pl.chunks_mut(len[0]).skip(pad).take(ny).enumerate() {
                for (b, part) in row[pad..pad + nx].chunks_mut(BLOCK).enumerate() {
                    blocks[y * per_row + b].push(part);
                }
            }
        }
        blocks.into_par_iter().try_for_each(|mut planes| {
            stage.check()?;
            let w = planes[0].len();
            let mut buf: Vec<f64> = Vec::with_capacity(w * nz);
            for p in &planes {
                buf.extend(p.iter().map(|&x| x as f64));
            }
            sz.solve_rows(&mut buf, w);
            for (p, src) in planes.iter_mut().zip(buf.chunks(w)) {
                p.iter_mut().zip(src).for_each(|(o, &x)| *o = x as f32);
            }
            Ok::<_, Error>(())
        })?;
        stage.report(1.0)
    })
}

struct Sweep {
    /// Sub-diagonal multipliers `m[i] = a[i] / b[i - 1]`.
    m: Vec<f64>,
    /// Diagonal after the forward sweep.
    b: Vec<f64>,
    /// Super-diagonal.
    e: Vec<f64>,
    /// Length-1 lines with the zero rule scale by 1.5.
    single: f64,
}

impl Sweep {
    fn new(n: usize, boundary: Boundary) -> Self {
        let single = if boundary == Boundary::Zero { 1.5 } else { 1.0 };
        let (s, d) = (1.0 / 6.0, 4.0 / 6.0);
        // Row i: a[i] c[i-1] + b[i] c[i] + e[i] c[i+1] = v[i].
        let mut a = vec![s; n];
        let mut b = vec![d; n];
        let mut e = vec![s; n];
        if n >= 2 {
            match boundary {
                Boundary::Clamp => {
                    b[0] += s;
                    b[n - 1] += s;
                }
                Boundary::Mirror => {
                    e[0] += s;
                    a[n - 1] += s;
                }
                Boundary::Zero => {}
            }
            a[0] = 0.0;
            e[n - 1] = 0.0;
        }
        let mut m = vec![0.0; n];
        for i in 1..n {
            m[i] = a[i] / b[i - 1];
            b[i] -= m[i] * e[i - 1];
        }
        Self { m, b, e, single }
    }

    /// Solves one line in place: [`Self::solve_rows`] for one line (the same operations
    /// in the same order), without its per-row slicing.
    fn solve(&self, v: &mut [f64]) {
        let n = self.m.len();
        if n == 1 {
            v[0] *= self.single;
            return;
        }
        for i in 1..n {
            v[i] -= self.m[i] * v[i - 1];
        }
        v[n - 1] /= self.b[n - 1];
        for i in (0..n - 1).rev() {
            v[i] = (v[i] - self.e[i] * v[i + 1]) / self.b[i];
        }
    }

    /// Solves `w` interleaved lines at once: `v` holds `n` rows of `w` values, line `j`
    /// being column `j`.
    fn solve_rows(&self, v: &mut [f64], w: usize) {
        let n = self.m.len();
        if n == 1 {
            v.iter_mut().for_each(|x| *x *= self.single);
            return;
        }
        for i in 1..n {
            let (done, rest) = v.split_at_mut(i * w);
            let prev = &done[(i - 1) * w..];
            let m = self.m[i];
            for (x, &p) in rest[..w].iter_mut().zip(prev) {
                *x -= m * p;
            }
        }
        let last = self.b[n - 1];
        v[(n - 1) * w..].iter_mut().for_each(|x| *x /= last);
        for i in (0..n - 1).rev() {
            let (head, next) = v.split_at_mut((i + 1) * w);
            let (e, b) = (self.e[i], self.b[i]);
            for (x, &nv) in head[i * w..].iter_mut().zip(&next[..w]) {
                *x = (*x - e * nv) / b;
            }
        }
    }
}
