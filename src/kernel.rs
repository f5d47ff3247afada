//! Reconstruction kernels and their BT Volume filters (paper section 4.2.2).
//!
//! A kernel `h` with support `[-R, R]^3` becomes a BT Volume over that box, either by
//! the paper's least-squares fit with zero boundary or by interpolation. The filter
//! remembers how well it approximates the kernel.

use std::fmt;
use std::sync::Arc;

use crate::btvolume::{BtVolume, WorldTransform};
use crate::error::{invalid, Result};
use crate::fit::{FitMode, FitOptions, Grid};

/// A user-supplied 3D kernel: `f(x, y, z)` in voxel units, zero outside `[-radius, radius]^3`.
pub type KernelFn = Arc<dyn Fn([f64; 3]) -> f64 + Send + Sync>;

/// Largest kernel radius accepted, in voxels.
pub const MAX_RADIUS: usize = 16;

/// A reconstruction kernel.
#[derive(Clone)]
pub enum Kernel {
    /// Nearest neighbour: 1 on `|x| < 1/2`.
    Box,
    /// Linear (trilinear) interpolation.
    Tent,
    /// Uniform cubic B-spline (smooths; does not interpolate).
    CubicBSpline,
    /// Cubic B-spline after Unser's prefilter: interpolates the samples, `O(h^4)`.
    PrefilteredBSpline,
    /// Catmull-Rom spline (interpolating cubic).
    CatmullRom,
    /// Mitchell-Netravali family with parameters `(b, c)`.
    MitchellNetravali {
        /// The B parameter.
        b: f64,
        /// The C parameter.
        c: f64,
    },
    /// Gaussian, shifted to reach zero at `radius` and normalised to sum 1 over the integers.
    Gaussian {
        /// Standard deviation in voxels.
        sigma: f64,
        /// Support radius in voxels.
        radius: usize,
    },
    /// Lanczos windowed sinc with `a` lobes.
    Lanczos {
        /// Number of lobes = support radius.
        a: usize,
    },
    /// A user function with its support radius.
    Custom {
        /// Name shown in reports.
        name: String,
        /// The function.
        f: KernelFn,
        /// Support radius in voxels.
        radius: usize,
    },
}

impl fmt::Debug for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl Kernel {
    /// A short human-readable name with parameters.
    #[must_use]
    pub fn name(&self) -> String {
        match self {
            Kernel::Box => "box".into(),
            Kernel::Tent => "tent".into(),
            Kernel::CubicBSpline => "cubic-bspline".into(),
            Kernel::PrefilteredBSpline => "prefiltered-bspline".into(),
            Kernel::CatmullRom => "catmull-rom".into(),
            Kernel::MitchellNetravali { b, c } => format!("mitchell-netravali(b={b}, c={c})"),
            Kernel::Gaussian { sigma, radius } => {
                format!("gaussian(sigma={sigma}, radius={radius})")
            }
            Kernel::Lanczos { a } => format!("lanczos(a={a})"),
            Kernel::Custom { name, radius, .. } => format!("{name}(radius={radius})"),
        }
    }

    /// Support radius `R` in voxels: the kernel vanishes outside `[-R, R]^3`.
    #[must_use]
    pub fn radius(&self) -> usize {
        match self {
            Kernel::Box | Kernel::Tent => 1,
            Kernel::CubicBSpline
            | Kernel::PrefilteredBSpline
            | Kernel::CatmullRom
            | Kernel::MitchellNetravali { .. } => 2,
            Kernel::Gaussian { radius, .. } => *radius,
            Kernel::Lanczos { a } => *a,
            Kernel::Custom { radius, .. } => *radius,
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        let r = self.radius();
        if r == 0 || r > MAX_RADIUS {
            return Err(invalid(format!(
                "kernel radius {r} must be in 1..={MAX_RADIUS}"
            )));
        }
        match self {
            Kernel::MitchellNetravali { b, c } if !(b.is_finite() && c.is_finite()) => {
                Err(invalid("Mitchell-Netravali b and c must be finite"))
            }
            Kernel::Gaussian { sigma, .. } if !(sigma.is_finite() && *sigma > 0.0) => Err(invalid(
                format!("Gaussian sigma {sigma} must be finite and > 0"),
            )),
            _ => Ok(()),
        }
    }

    /// True when the kernel is a product `h1(x) h1(y) h1(z)` of a 1D profile.
    #[must_use]
    pub fn is_separable(&self) -> bool {
        !matches!(self, Kernel::Custom { .. })
    }

    /// True when samples must be prefiltered before convolving with this kernel.
    #[must_use]
    pub fn needs_prefilter(&self) -> bool {
        matches!(self, Kernel::PrefilteredBSpline)
    }

    /// The 1D profile `h1(x)` of a separable kernel (None for custom kernels).
    #[must_use]
    pub fn profile(&self, x: f64) -> Option<f64> {
        let a = x.abs();
        Some(match self {
            Kernel::Box => {
                if a < 0.5 {
                    1.0
                } else {
                    0.0
                }
            }
            Kernel::Tent => (1.0 - a).max(0.0),
            Kernel::CubicBSpline | Kernel::PrefilteredBSpline => mitchell_netravali(a, 1.0, 0.0),
            Kernel::CatmullRom => mitchell_netravali(a, 0.0, 0.5),
            Kernel::MitchellNetravali { b, c } => mitchell_netravali(a, *b, *c),
            Kernel::Gaussian { sigma, radius } => {
                let r = *radius as f64;
                if a >= r {
                    0.0
                } else {
                    let (tail, norm) = gaussian_tail_norm(*sigma, *radius);
                    ((-a * a / (2.0 * sigma * sigma)).exp() - tail).max(0.0) / norm
                }
            }
            Kernel::Lanczos { a: lobes } => {
                let n = *lobes as f64;
                if a >= n {
                    0.0
                } else {
                    sinc(a) * sinc(a / n)
                }
            }
            Kernel::Custom { .. } => return None,
        })
    }

    /// The kernel's value at `p` (voxel units).
    #[must_use]
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        match self {
            Kernel::Custom { f, radius, .. } => {
                let r = *radius as f64;
                if p.iter().any(|v| v.abs() > r) {
                    0.0
                } else {
                    f(p)
                }
            }
            _ => {
                self.profile(p[0]).unwrap_or(0.0)
                    * self.profile(p[1]).unwrap_or(0.0)
                    * self.profile(p[2]).unwrap_or(0.0)
            }
        }
    }
}

/// The truncated Gaussian's constants: its value at the radius (subtracted, so the
/// kernel ends at zero) and its sum over the integers (so it sums to 1).
pub(crate) fn gaussian_tail_norm(sigma: f64, radius: usize) -> (f64, f64) {
    let g = |t: f64| (-t * t / (2.0 * sigma * sigma)).exp();
    let tail = g(radius as f64);
    let norm = (-(radius as i64)..=radius as i64)
        .map(|n| (g(n as f64) - tail).max(0.0))
        .sum();
    (tail, norm)
}

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        1.0
    } else {
        let px = std::f64::consts::PI * x;
        px.sin() / px
    }
}

/// The Mitchell-Netravali cubic at `|x| = a`.
fn mitchell_netravali(a: f64, b: f64, c: f64) -> f64 {
    if a < 1.0 {
        ((12.0 - 9.0 * b - 6.0 * c) * a * a * a
            + (-18.0 + 12.0 * b + 6.0 * c) * a * a
            + (6.0 - 2.0 * b))
            / 6.0
    } else if a < 2.0 {
        ((-b - 6.0 * c) * a * a * a
            + (6.0 * b + 30.0 * c) * a * a
            + (-12.0 * b - 48.0 * c) * a
            + (8.0 * b + 24.0 * c))
            / 6.0
    } else {
        0.0
    }
}

/// How well a BT filter approximates its kernel, sampled on a regular grid of the support.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelError {
    /// Largest absolute difference.
    pub max_abs: f64,
    /// Root-mean-square difference.
    pub rms: f64,
    /// Largest absolute kernel value, to put the errors in scale.
    pub peak: f64,
}

/// How a kernel is turned into a BT filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FilterOptions {
    /// Least squares with zero boundary (paper) or interpolation.
    pub fit: FitMode,
    /// Cubes per voxel edge (1..=4).
    pub refinement: usize,
}

impl FilterOptions {
    /// The paper's fit: least squares with zero boundary, refinement 1.
    pub const LEAST_SQUARES: FilterOptions = FilterOptions {
        fit: FitMode::LeastSquares,
        refinement: 1,
    };
}

/// The library's defaults ([`crate::defaults::FIT`], [`crate::defaults::REFINEMENT`]),
/// as the command line, the C ABI and the VTK filter use them.
impl Default for FilterOptions {
    fn default() -> Self {
        Self {
            fit: crate::defaults::FIT,
            refinement: crate::defaults::REFINEMENT,
        }
    }
}

/// A reconstruction kernel expressed as a BT Volume over `[-R, R]^3`.
#[derive(Clone, Debug)]
pub struct BtFilter {
    kernel: Kernel,
    options: FilterOptions,
    bt: BtVolume,
    error: KernelError,
}

impl BtFilter {
    /// Fits `kernel` into a BT Volume filter.
    pub fn new(kernel: Kernel, options: FilterOptions) -> Result<Self> {
        Self::new_with_progress(kernel, options, &crate::Progress::none())
    }

    /// [`BtFilter::new`] reporting to `progress` (large radii and refinements take
    /// seconds to minutes); [`crate::Error::Cancelled`] when it is cancelled.
    pub fn new_with_progress(
        kernel: Kernel,
        options: FilterOptions,
        progress: &crate::Progress,
    ) -> Result<Self> {
        let stage = progress.stage();
        stage.report(0.0)?;
        kernel.validate()?;
        if !(1..=4).contains(&options.refinement) {
            return Err(invalid(format!(
                "filter refinement {} must be in 1..=4",
                options.refinement
            )));
        }
        let r = kernel.radius();
        let grid = Grid {
            transform: WorldTransform {
                origin: [-(r as f64); 3],
                spacing: [1.0; 3],
                ..Default::default()
            },
            voxels: [2 * r; 3],
        };
        let opts = FitOptions {
            mode: options.fit,
            refinement: options.refinement,
            // C0 across the filter's edge needs zero there (the paper does the same).
            zero_boundary: true,
            quadrature_points: 6,
            ..FitOptions::default()
        };
        let k = kernel.clone();
        let bt = crate::fit::fit_in(&move |p| k.eval(p), &grid, &opts, stage.sub(0.0, 0.95))?;
        stage.check()?;
        let error = measure_error(&kernel, &bt);
        stage.report(1.0)?;
        Ok(Self {
            kernel,
            options,
            bt,
            error,
        })
    }

    /// The kernel.
    #[must_use]
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The options it was built with.
    #[must_use]
    pub fn options(&self) -> FilterOptions {
        self.options
    }

    /// The filter as a BT Volume over `[-R, R]^3` (world = voxel offset from the centre).
    #[must_use]
    pub fn bt(&self) -> &BtVolume {
        &self.bt
    }

    /// Support radius in voxels.
    #[must_use]
    pub fn radius(&self) -> usize {
        self.kernel.radius()
    }

    /// Cubes per voxel edge.
    #[must_use]
    pub fn refinement(&self) -> usize {
        self.options.refinement
    }

    /// Approximation error of the BT filter against the kernel.
    #[must_use]
    pub fn error(&self) -> KernelError {
        self.error
    }
}

/// Samples kernel and BT filter on a regular grid offset from the lattice (so points
/// fall inside tetrahedra) and reports max, RMS and peak.
fn measure_error(kernel: &Kernel, bt: &BtVolume) -> KernelError {
    use rayon::prelude::*;
    let r = kernel.radius() as f64;
    let n = (12 * kernel.radius()).max(24);
    let step = 2.0 * r / n as f64;
    let (max_abs, sum2, peak) = (0..n)
        .into_par_iter()
        .map(|k| {
            let mut acc = (0.0f64, 0.0f64, 0.0f64);
            for j in 0..n {
                for i in 0..n {
                    let p = [
                        -r + (i as f64 + 0.37) * step,
                        -r + (j as f64 + 0.53) * step,
                        -r + (k as f64 + 0.61) * step,
                    ];
                    let want = kernel.eval(p);
                    let d = (bt.value(p) - want).abs();
                    acc.0 = acc.0.max(d);
                    acc.1 += d * d;
                    acc.2 = acc.2.max(want.abs());
                }
            }
            acc
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0f64, 0.0f64, 0.0f64), |a, b| {
            (a.0.max(b.0), a.1 + b.1, a.2.max(b.2))
        });
    KernelError {
        max_abs,
        rms: (sum2 / (n * n * n) as f64).sqrt(),
        peak,
    }
}
