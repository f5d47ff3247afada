//! The product's defaults (`btvol::defaults`) through the C ABI: the front ends built on
//! it (the VTK filter, the ParaView plugin, the demo) start from the same kernel, fit,
//! refinement, mesh size and colours as the CLI and the viewer.

use super::{
    boundary, btv_boundary, btv_fit_mode, btv_kernel_desc, btv_kernel_type, btv_status, out,
};
use crate::defaults as d;
use crate::{Boundary, FitMode, Kernel};

/// The library's defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_defaults {
    /// The reconstruction kernel, its fit and refinement; `b`, `c`, `sigma` and
    /// `radius` hold the defaults of the kernels that take them (Mitchell-Netravali B
    /// and C, the Gaussian's sigma and radius, which is also the Lanczos lobes).
    pub kernel: btv_kernel_desc,
    /// Samples outside the volume: a `btv_boundary` value.
    pub boundary: u32,
    /// `btv_mesh_extract`'s `subdivisions`: 0, error-driven meshes (to
    /// `mesh_tolerance`), or mesh cells per BT cube edge for uniform meshes.
    pub mesh_subdivisions: u32,
    /// Colour of the first iso level, RGB in [0, 1].
    pub surface_color: [f32; 3],
    /// Background of the front ends' images, RGB in [0, 1].
    pub background: [f32; 3],
    /// Error-driven meshes: how far, in voxels, the flat triangles may stay from the
    /// exact surface (`btv_mesh_extract_tolerance`).
    pub mesh_tolerance: f64,
}

/// The C kernel type of a built-in kernel (None for a custom one).
fn kernel_type(k: &Kernel) -> Option<btv_kernel_type> {
    Some(match k {
        Kernel::Box => btv_kernel_type::Box,
        Kernel::Tent => btv_kernel_type::Tent,
        Kernel::CubicBSpline => btv_kernel_type::CubicBspline,
        Kernel::PrefilteredBSpline => btv_kernel_type::PrefilteredBspline,
        Kernel::CatmullRom => btv_kernel_type::CatmullRom,
        Kernel::MitchellNetravali { .. } => btv_kernel_type::MitchellNetravali,
        Kernel::Gaussian { .. } => btv_kernel_type::Gaussian,
        Kernel::Lanczos { .. } => btv_kernel_type::Lanczos,
        Kernel::Custom { .. } => return None,
    })
}

/// The defaults as the C ABI spells them.
pub(crate) fn defaults() -> btv_defaults {
    const _: () = assert!(d::GAUSSIAN_RADIUS == d::LANCZOS_LOBES, "one radius field");
    btv_defaults {
        kernel: btv_kernel_desc {
            // The default kernel is a built-in one (tests/defaults.rs).
            kind: kernel_type(&d::KERNEL).map_or(btv_kernel_type::PrefilteredBspline, |k| k) as u32,
            b: d::MITCHELL_BC.0,
            c: d::MITCHELL_BC.1,
            sigma: d::GAUSSIAN_SIGMA,
            radius: d::GAUSSIAN_RADIUS as u32,
            fit: match d::FIT {
                FitMode::LeastSquares => btv_fit_mode::LeastSquares,
                FitMode::Interpolate => btv_fit_mode::Interpolate,
            } as u32,
            refinement: d::REFINEMENT as u32,
        },
        boundary: match Boundary::default() {
            Boundary::Clamp => btv_boundary::Clamp,
            Boundary::Zero => btv_boundary::Zero,
            Boundary::Mirror => btv_boundary::Mirror,
        } as u32,
        mesh_subdivisions: d::MESH_SUBDIVISIONS as u32,
        surface_color: d::SURFACE_COLOR,
        background: d::BACKGROUND,
        mesh_tolerance: d::MESH_TOLERANCE,
    }
}

/// Fills `out` with the library's defaults (those of the CLI and the viewer): a
/// front end that starts from them looks and measures like the rest of btvol.
///
/// Errors: NULL_POINTER (out).
#[no_mangle]
pub extern "C" fn btv_get_defaults(out_defaults: *mut btv_defaults) -> btv_status {
    boundary(|| {
        *out(out_defaults, "out_defaults")? = defaults();
        Ok(())
    })
}
