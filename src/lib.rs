//! # btvol: exact isosurfaces of volume data with BT Volumes
//!
//! A BT Volume represents a volume's reconstruction as cubic Bezier tetrahedra, 6 per
//! cube, C0 across faces (Kloetzli, Olano, Rheingans, I3D 2008). On this grid such a
//! field is exactly a scalar lattice of ordinates at 1/3-cube spacing, which is how
//! btvol stores it. The pipeline, one module per stage:
//!
//! `lattice` (kappa, indexing) -> `bezier` (one tetrahedron) -> `volume` (samples) ->
//! `kernel` + `fit` (filters, least squares) -> `convolve` -> `btvolume` (storage) ->
//! renderers and meshing -> files -> C ABI.

#![warn(missing_docs)]

pub mod bezier;
pub mod btvolume;
pub mod convolve;
pub mod defaults;
pub mod error;
pub mod ffi;
pub mod fit;
pub mod io;
pub mod iso;
pub mod kernel;
pub mod lattice;
pub mod ondemand;
pub mod progress;
pub mod reconstruction;
pub mod transform;
pub mod volume;

pub use btvolume::{BtVolume, KeptLevels, Ordinates, Precision, WorldTransform};
pub use convolve::{convolve, ConvolveMethod, ConvolveOptions, ShadingFilter, Storage};
pub use error::{Error, Result};
pub use fit::{fit, FitMode, FitOptions, Grid};
pub use iso::{Histogram, IsoChoice};
pub use kernel::{BtFilter, FilterOptions, Kernel, KernelError};
pub use ondemand::CacheStats;
pub use progress::Progress;
pub use reconstruction::{Normals, Reconstruction};
pub use volume::{Boundary, SampledVolume};
pub mod mesh;
pub mod render;
pub mod roots;
pub mod sampling;
pub mod synthetic;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use render::{render_cpu, Camera, Image, IsoLevel, Projection, RenderOptions};
