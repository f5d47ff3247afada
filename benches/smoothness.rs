//! How smooth the surfaces look (issue: "what users see"): the normal turning rate
//! (`Mesh::normal_turning_rate`, radians per world unit) of btvol's meshes next to
//! vtkFlyingEdges3D's with its gradient normals, on the same volume and iso, per kernel
//! and shading normals (BT gradient with its C0 seams, the kernel reconstruction's
//! gradient, the smooth B-spline filter), plus triangles and times.
//!
//! `cargo bench --bench smoothness [-- NAME...]` (names: mri, cranium). Needs the
//! Debian packages of `scripts/install-deps.sh` (mricron-data, invesalius-examples,
//! python3-vtk9 for the FlyingEdges column); a missing dataset is skipped, a missing
//! VTK leaves its column empty. Meshes at subdivisions 1 (about marching cubes' size).

use std::path::Path;

use btvol::io::{self, ReadOptions};
use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::*;

mod common;
use common::{flying_edges, load_average, secs};

struct Dataset {
    name: &'static str,
    path: &'static str,
    iso: f64,
}

/// (label, kernel, fit, shading filter, normals)
fn variants() -> Vec<(&'static str, Kernel, FitMode, ShadingFilter, Normals)> {
    let (ls, interp) = (FitMode::LeastSquares, FitMode::Interpolate);
    let (same, smooth) = (ShadingFilter::Kernel, ShadingFilter::Smooth);
    let (bt, rec) = (Normals::Bt, Normals::Reconstruction);
    let (cr, pf, bs) = (
        Kernel::CatmullRom,
        Kernel::PrefilteredBSpline,
        Kernel::CubicBSpline,
    );
    vec![
        ("catmull-rom LS, BT normals", cr.clone(), ls, same, bt),
        ("catmull-rom LS, kernel normals", cr.clone(), ls, same, rec),
        ("catmull-rom LS, smooth normals", cr, ls, smooth, rec),
        (
            "prefiltered b-spline, BT normals",
            pf.clone(),
            interp,
            same,
            bt,
        ),
        (
            "prefiltered b-spline, kernel normals",
            pf.clone(),
            interp,
            same,
            rec,
        ),
        (
            "prefiltered b-spline, smooth normals",
            pf,
            interp,
            smooth,
            rec,
        ),
        ("cubic b-spline LS, BT normals", bs.clone(), ls, same, bt),
        ("cubic b-spline LS, kernel normals", bs, ls, same, rec),
    ]
}

fn main() {
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let datasets = [
        Dataset {
            name: "mri",
            path: "/usr/share/mricron/templates/ch2.nii.gz",
            iso: 60.0,
        },
        Dataset {
            name: "cranium",
            path: "/usr/share/doc/invesalius-examples/examples/Cranium.inv3",
            iso: 300.0,
        },
    ];
    let dir = tempfile::tempdir().expect("temp dir");
    for d in datasets
        .iter()
        .filter(|d| wanted.is_empty() || wanted.iter().any(|w| w == d.name))
    {
        if !Path::new(d.path).exists() {
            println!("{}: {} not installed, skipped", d.name, d.path);
            continue;
        }
        let vol = io::read_volume(d.path, &ReadOptions::default()).expect("read");
        let [nx, ny, nz] = vol.dims();
        println!(
            "\n{} ({nx}x{ny}x{nz}), iso {}; load {}",
            d.name,
            d.iso,
            load_average()
        );
        let fe = flying_edges(&vol, d.iso, dir.path());
        match fe {
            Some((tris, rate, t)) => println!(
                "  {:<40} {:>9} triangles  turning {:.4}  (1.00x)  {:.3} s",
                "vtkFlyingEdges3D + its normals", tris, rate, t
            ),
            None => println!("  vtkFlyingEdges3D: not available (python3-vtk9)"),
        }
        for (label, kernel, fit, shading, normals) in variants() {
            let filter =
                BtFilter::new(kernel, FilterOptions { fit, refinement: 1 }).expect("filter");
            let opts = ConvolveOptions {
                shading,
                ..ConvolveOptions::default()
            };
            let (bt, tc) = secs(|| convolve(&vol, &filter, &opts).expect("convolve"));
            let mopts = MeshOptions {
                subdivisions: 1,
                normals,
                ..MeshOptions::default()
            };
            let (mesh, tm) = secs(|| extract_mesh(&bt, d.iso, &mopts).expect("mesh"));
            let rate = mesh.normal_turning_rate();
            let ratio = fe.map_or(String::new(), |f| format!("({:.2}x)", rate / f.1));
            println!(
                "  {label:<40} {:>9} triangles  turning {rate:.4}  {ratio:<7}  convolve {tc:.2} s, mesh {tm:.2} s",
                mesh.triangles.len()
            );
        }
    }
}
