//! Convolution of a sampled volume with a BT filter into a new BT Volume (paper
//! equation 13), three ways:
//!
//! * [`ConvolveMethod::Lattice`]: the [`plan::LatticePlan`] of the filter. Separable
//!   kernels with an interpolating fit (the default) sum the field at every lattice
//!   point by 1D passes and turn values into ordinates by the local stencil; other
//!   filters use integer shifts, which map the ordinate lattice to itself, so
//!   `F[m] = sum_n v[n] H[m - 3 r n]`: splitting `m = 3 r q + p` gives `(3r)^3`
//!   ordinary 3D convolutions of `v`, one per phase `p`, with the sub-kernels
//!   `H_p[t] = H[3 r t + p]`. Exact, no per-tetrahedron work.
//! * [`ConvolveMethod::Separable`]: for separable kernels, the separable sums whatever
//!   the filter's fit (so the interpolating filter's result).
//! * [`ConvolveMethod::Reference`]: equation 13 evaluated per output tetrahedron by
//!   summing the shifted filter tetrahedra; slow and obviously correct, for tests.
//!
//! `plan.rs` holds the sums (`rows.rs` their vectorised row sums), `bounds.rs` what bounds their results from the samples
//! alone, `prefilter.rs` the cubic B-spline prefilter.

mod bounds;
mod plan;
mod prefilter;
mod rows;

pub(crate) use bounds::{window_bound, PhaseBound};
pub(crate) use plan::{FilledLattice, LatticePlan};
pub use prefilter::prefilter_bspline;
use prefilter::prefilter_in;

use crate::btvolume::{BtVolume, Precision};
use crate::error::{check_memory, invalid, try_zeroed, Result};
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
    convolve_from(volume.clone(), false, filter, opts, progress)
}

/// [`convolve_with_progress`], consuming `volume`, for a caller that does not keep it:
/// the same BT Volume, bit for bit, in less memory. On demand, the padded samples the
/// bricks are made from are made in the volume's own buffer, and the smooth shading
/// normals (the default) keep a copy of the samples in uint8 or int16 where every
/// sample is such an integer (as read from such files), so the f32 samples are never
/// held twice (a 1024^3 uint8 volume: one f32 copy and a uint8 one instead of two f32
/// copies).
pub fn convolve_owned(
    volume: SampledVolume,
    filter: &BtFilter,
    opts: &ConvolveOptions,
    progress: &Progress,
) -> Result<BtVolume> {
    convolve_from(volume, true, filter, opts, progress)
}

/// [`convolve_with_progress`] of `volume`, which nothing else keeps when `owned`.
fn convolve_from(
    volume: SampledVolume,
    owned: bool,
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
        let bt = convolve_on_demand(
            volume,
            owned,
            filter,
            opts,
            [brick_cubes, cache_bytes],
            cubes,
            stage,
        )?;
        stage.report(1.0)?;
        return Ok(bt);
    }
    let volume = &volume;
    let (dims, points) = LatticeDims::checked(cubes, "output lattice")?;
    // f32 output (and, separable, the values before the stencil), f16 copy, padded
    // and prefiltered (f64) copies of the samples (the reconstruction kept for the
    // shading normals shares the samples it reads).
    let bytes = points
        .saturating_mul(12)
        .saturating_add(volume.data().len().saturating_mul(16));
    check_memory(bytes, "the convolution")?;
    let raw = volume;
    let coeffs;
    let volume = if filter.kernel().needs_prefilter() {
        coeffs = prefilter_in(volume, opts.boundary, stage.sub(0.0, 0.1))?;
        &coeffs
    } else {
        volume
    };
    let (transform, precision) = (volume.transform(), opts.precision);
    let fill = |plan: LatticePlan| -> Result<BtVolume> {
        let filled = plan.fill_lattice(&dims, stage.sub(0.1, 1.0))?;
        BtVolume::from_filled(cubes, r, filled, transform, precision)
    };
    let mut bt = match opts.method {
        ConvolveMethod::Lattice => fill(LatticePlan::new(volume.clone(), filter, opts.boundary)?)?,
        ConvolveMethod::Separable => {
            if !filter.kernel().is_separable() {
                return Err(invalid(format!(
                    "the separable method needs a separable kernel, not {}",
                    filter.kernel().name()
                )));
            }
            fill(LatticePlan::separable(
                volume,
                filter.kernel(),
                r,
                opts.boundary,
            )?)?
        }
        ConvolveMethod::Reference => {
            let ord =
                reference_convolve(volume, filter, opts.boundary, &dims, stage.sub(0.1, 1.0))?;
            BtVolume::from_lattice(cubes, r, ord, transform, precision)?
        }
    };
    stage.report(1.0)?;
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
/// now, the ordinates later, per brick (`brick` = [cubes per brick edge, cache bytes]).
/// When `owned` (nothing else keeps `volume`), the smooth shading normals keep an exact
/// narrow copy of integer samples and the padded copy reuses the samples' buffer.
fn convolve_on_demand(
    volume: SampledVolume,
    owned: bool,
    filter: &BtFilter,
    opts: &ConvolveOptions,
    brick: [usize; 2],
    cubes: [usize; 3],
    stage: Stage,
) -> Result<BtVolume> {
    let (dims, _) = LatticeDims::checked_within(
        cubes,
        crate::ondemand::MAX_POINTS,
        "output lattice (on demand)",
    )?;
    // At most two f32 copies of the samples at once besides the input (kernel
    // shading: the prefiltered ones, which the reconstruction shares, and their padded
    // copy; else the padded prefiltered copy, the reconstruction sharing the input).
    check_memory(
        volume.data().len().saturating_mul(8),
        "the on-demand convolution",
    )?;
    let transform = volume.transform();
    let (plan, shading) =
        if filter.kernel().needs_prefilter() && opts.shading == ShadingFilter::Kernel {
            // The kernel's reconstruction reads the coefficients too.
            let coeffs = prefilter_in(&volume, opts.boundary, stage.sub(0.0, 0.4))?;
            let plan = LatticePlan::new(coeffs.clone(), filter, opts.boundary)?;
            let shading = shading_reconstruction(&volume, &coeffs, filter, opts)?;
            (plan, shading)
        } else {
            // The smooth filter reads the raw samples (or the kernel's, unprefiltered):
            // shared with the volume, or a narrow copy when the volume is given up.
            let mut shading = shading_reconstruction(&volume, &volume, filter, opts)?;
            if owned {
                if let Some(narrow) = shading
                    .as_deref()
                    .map(Reconstruction::narrowed)
                    .transpose()?
                {
                    shading = narrow.map(std::sync::Arc::new).or(shading);
                }
            }
            let plan = if filter.kernel().needs_prefilter() {
                // The coefficients exist only padded.
                LatticePlan::prefiltered(volume, filter, opts.boundary, stage.sub(0.0, 0.4))?
            } else {
                LatticePlan::new(volume, filter, opts.boundary)?
            };
            (plan, shading)
        };
    stage.report(0.6)?;
    let od = crate::ondemand::OnDemand::new(plan, dims, brick[0], opts.precision, brick[1])?;
    let mut bt = BtVolume::from_on_demand(dims, filter.refinement(), transform, od)?;
    bt.set_reconstruction(shading);
    Ok(bt)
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
