//! One set of defaults: the C ABI's `btv_get_defaults` is `btvol::defaults`, and the
//! ParaView plugin's XML (whose defaults ParaView reads from the XML, not from the VTK
//! filter) spells the same values.

use btvol::ffi::{btv_defaults, btv_get_defaults, btv_status};

fn c_defaults() -> btv_defaults {
    let mut d = std::mem::MaybeUninit::<btv_defaults>::zeroed();
    assert_eq!(btv_get_defaults(d.as_mut_ptr()), btv_status::Ok);
    // SAFETY: zeroed is a valid btv_defaults, and btv_get_defaults filled it.
    unsafe { d.assume_init() }
}

#[test]
fn the_c_abi_gives_the_library_defaults() {
    use btvol::defaults as d;
    let c = c_defaults();
    assert_eq!(c.kernel.kind, 3, "prefiltered B-spline");
    assert!(matches!(d::KERNEL, btvol::Kernel::PrefilteredBSpline));
    assert_eq!(c.kernel.fit, 1, "interpolate");
    assert!(matches!(d::FIT, btvol::FitMode::Interpolate));
    assert_eq!(c.kernel.refinement as usize, d::REFINEMENT);
    assert_eq!(c.kernel.sigma, d::GAUSSIAN_SIGMA);
    assert_eq!(c.kernel.radius as usize, d::GAUSSIAN_RADIUS);
    assert_eq!((c.kernel.b, c.kernel.c), d::MITCHELL_BC);
    assert_eq!(c.mesh_subdivisions as usize, d::MESH_SUBDIVISIONS);
    assert_eq!(c.mesh_tolerance, d::MESH_TOLERANCE);
    assert_eq!(c.boundary, 0, "clamp");
    assert_eq!(c.surface_color, d::SURFACE_COLOR);
    assert_eq!(c.background, d::BACKGROUND);
    assert_eq!(
        btv_get_defaults(std::ptr::null_mut()),
        btv_status::NullPointer
    );
}

/// The Rust API's defaults are the same: `FilterOptions::default()` is the fit and
/// refinement the C ABI, the command line and the VTK filter use (it was the paper's
/// least-squares fit), and `ConvolveOptions::default()` is the C ABI's boundary and
/// shading.
#[test]
fn the_rust_api_defaults_are_the_library_defaults() {
    use btvol::{ConvolveOptions, FilterOptions, FitMode};
    let c = c_defaults();
    let f = FilterOptions::default();
    assert_eq!(
        f.fit,
        if c.kernel.fit == 1 {
            FitMode::Interpolate
        } else {
            FitMode::LeastSquares
        }
    );
    assert_eq!(f.refinement, c.kernel.refinement as usize);
    assert_eq!(f.fit, btvol::defaults::FIT);
    let o = ConvolveOptions::default();
    assert_eq!(o.boundary, btvol::Boundary::Clamp);
    assert_eq!(c.boundary, 0, "clamp");
    assert_eq!(o.shading, btvol::defaults::SHADING);
}

/// `default_values` of the plugin property `name`.
fn xml_default(xml: &str, name: &str) -> String {
    let at = xml
        .find(&format!("name=\"{name}\""))
        .unwrap_or_else(|| panic!("BTVol.xml has no property {name}"));
    let rest = &xml[at..];
    let end = rest.find('>').unwrap();
    let tag = &rest[..end];
    let v = tag
        .split("default_values=\"")
        .nth(1)
        .unwrap_or_else(|| panic!("{name} has no default_values"));
    v[..v.find('"').unwrap()].to_string()
}

#[test]
fn the_paraview_plugin_defaults_are_the_library_defaults() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/paraview/BTVol/BTVol.xml");
    let xml = std::fs::read_to_string(path).unwrap();
    let c = c_defaults();
    let int = |n: &str| xml_default(&xml, n).parse::<u32>().unwrap();
    let real = |n: &str| xml_default(&xml, n).parse::<f64>().unwrap();
    assert_eq!(int("KernelType"), c.kernel.kind);
    assert_eq!(int("FitMode"), c.kernel.fit);
    assert_eq!(int("Refinement"), c.kernel.refinement);
    assert_eq!(int("Radius"), c.kernel.radius);
    assert_eq!(int("MeshSubdivisions"), c.mesh_subdivisions);
    assert_eq!(real("MeshTolerance"), c.mesh_tolerance);
    assert_eq!(int("BoundaryMode"), c.boundary);
    assert_eq!(real("Sigma"), c.kernel.sigma);
    assert!((real("B") - c.kernel.b).abs() < 1e-15);
    assert!((real("C") - c.kernel.c).abs() < 1e-15);
}
