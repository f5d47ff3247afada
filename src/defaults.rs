//! The product's defaults, defined once: the library's `Default`s ([`ConvolveOptions`],
//! [`MeshOptions`]), the CLI, the viewer and the C ABI read them. Chosen by measurement
//! (`cargo bench --bench smoothness`, the ctest deviation suite; README, "Choosing a
//! kernel"): the prefiltered cubic B-spline interpolates the samples with `O(h^4)`
//! accuracy, so the surface is where the data says; the smooth shading filter makes
//! the normals turn no more than vtkFlyingEdges3D's on real CT and MRI data.
//!
//! [`ConvolveOptions`]: crate::ConvolveOptions
//! [`MeshOptions`]: crate::mesh::MeshOptions

use crate::convolve::ShadingFilter;
use crate::fit::FitMode;
use crate::kernel::Kernel;

/// Reconstruction kernel of sampled volumes.
pub const KERNEL: Kernel = Kernel::PrefilteredBSpline;
/// [`KERNEL`]'s name on the command line (`btvol --kernel`).
pub const KERNEL_NAME: &str = "prefiltered-bspline";
/// How the kernel is fitted into a BT filter.
pub const FIT: FitMode = FitMode::Interpolate;
/// [`FIT`]'s name on the command line (`btvol --fit`).
pub const FIT_NAME: &str = "interpolate";
/// Cubes per voxel edge.
pub const REFINEMENT: usize = 1;
/// The filter of the shading normals.
pub const SHADING: ShadingFilter = ShadingFilter::Smooth;
/// [`SHADING`]'s name on the command line (`btvol --shading`).
pub const SHADING_NAME: &str = "smooth";
/// Meshes: 0, error-driven (about marching cubes' triangles, refined where they leave
/// the exact surface by more than [`MESH_TOLERANCE`]); 1..=8 for uniform meshes.
pub const MESH_SUBDIVISIONS: usize = 0;
/// Error-driven meshes: the largest distance, in voxels, of the flat triangles from
/// the exact surface at their edge midpoints and centres.
pub const MESH_TOLERANCE: f64 = 0.05;
/// Gaussian kernel: standard deviation and support radius, in voxels.
pub const GAUSSIAN_SIGMA: f64 = 1.0;
/// Gaussian kernel support radius, in voxels.
pub const GAUSSIAN_RADIUS: usize = 3;
/// Lanczos lobes.
pub const LANCZOS_LOBES: usize = 3;
/// Mitchell-Netravali B and C (Mitchell and Netravali's recommendation).
pub const MITCHELL_BC: (f64, f64) = (1.0 / 3.0, 1.0 / 3.0);
/// Surface colour of the first iso level (linear RGB in [0, 1]).
pub const SURFACE_COLOR: [f32; 3] = [0.93, 0.89, 0.80];
/// Colours of the iso levels of `btvol render`, the viewer and the Python module, in
/// the order given (the first is [`SURFACE_COLOR`]).
pub const LEVEL_COLORS: [[f32; 3]; crate::render::MAX_LEVELS] = [
    SURFACE_COLOR,
    [0.90, 0.40, 0.32],
    [0.35, 0.58, 0.95],
    [0.45, 0.80, 0.45],
];
/// Opacity of a level left unset when several are drawn: all but the highest value
/// are see-through (in density-like data higher values lie inside); also the opacity
/// of a level the viewer adds.
pub const SEE_THROUGH: f32 = 0.4;
/// Background of the front ends' images (`btvol render`, the viewer, the demo, the C
/// ABI's `btv_get_defaults`): a dark grey the surface colour stands out on.
/// [`RenderOptions::default`](crate::render::RenderOptions) keeps white, the neutral
/// choice of a library call.
pub const BACKGROUND: [f32; 3] = [28.0 / 255.0, 31.0 / 255.0, 36.0 / 255.0];
/// [`BACKGROUND`] as `#RRGGBB` (the CLI's `--background` default).
pub const BACKGROUND_HEX: &str = "#1c1f24";
/// Brick edge of on-demand BT Volumes, in BT cubes (`cargo bench --bench scale`).
pub const BRICK_CUBES: usize = crate::ondemand::DEFAULT_BRICK_CUBES;

/// Cache budget of an on-demand BT Volume: half the memory limit
/// ([`crate::error::memory_limit`]).
#[must_use]
pub fn cache_budget() -> usize {
    crate::error::memory_limit() / 2
}
