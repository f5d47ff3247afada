//! Mesh size, accuracy and extraction time: btvol's error-driven mesh (the default),
//! its uniform meshes, and vtkFlyingEdges3D on the same volume and iso, in one run.
//! Distances are measured by `mesh::surface_distance` (10 points per triangle
//! projected onto the BT Volume's exact surface), in voxels; extraction from a
//! convolved (materialised) BT Volume, the convolution timed apart.
//!
//! `cargo bench --bench mesh [-- NAME...]` (names: mri, cranium, bucky, ml); the real
//! volumes need the Debian packages of `scripts/install-deps.sh`; python3-vtk9 for the
//! FlyingEdges column.

use std::path::Path;

use btvol::io::{self, ReadOptions};
use btvol::mesh::{extract_mesh, surface_distance, MeshOptions};
use btvol::*;

mod common;
use common::{flying_edges, load_average, secs};

fn main() {
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let datasets: [(&str, &str, f64); 4] = [
        ("mri", "/usr/share/mricron/templates/ch2.nii.gz", 60.0),
        (
            "cranium",
            "/usr/share/doc/invesalius-examples/examples/Cranium.inv3",
            300.0,
        ),
        ("bucky", "synthetic", 50.0),
        ("ml", "synthetic", 0.5),
    ];
    let dir = tempfile::tempdir().expect("temp dir");
    for &(name, path, iso) in datasets
        .iter()
        .filter(|d| wanted.is_empty() || wanted.iter().any(|w| w == d.0))
    {
        let vol = match (name, path) {
            ("bucky", _) => synthetic::bucky(64).expect("bucky"),
            ("ml", _) => synthetic::marschner_lobb_volume(64).expect("ml"),
            _ if !Path::new(path).exists() => {
                println!("{name}: {path} not installed, skipped");
                continue;
            }
            _ => io::read_volume(path, &ReadOptions::default()).expect("read"),
        };
        let [nx, ny, nz] = vol.dims();
        println!(
            "\n{name} ({nx}x{ny}x{nz}), iso {iso}; load {}",
            load_average()
        );
        let fe = flying_edges(&vol, iso, dir.path());
        match fe {
            Some((tris, _, t)) => println!(
                "  {:<34} {:>9} triangles (1.00x)  {:>7.3} s (1.00x)",
                "vtkFlyingEdges3D", tris, t
            ),
            None => println!("  vtkFlyingEdges3D: not available (python3-vtk9)"),
        }
        let filter = BtFilter::new(defaults::KERNEL, FilterOptions::default()).expect("filter");
        let (bt, tc) =
            secs(|| convolve(&vol, &filter, &ConvolveOptions::default()).expect("convolve"));
        println!("  (btvol convolve, default kernel: {tc:.2} s)");
        let variants = [
            ("btvol error-driven, tol 0.05", 0, 0.05),
            ("btvol error-driven, tol 0.1", 0, 0.1),
            ("btvol error-driven, tol 0.02", 0, 0.02),
            ("btvol uniform, 1 subdivision", 1, 0.0),
        ];
        for (label, subdivisions, tolerance) in variants {
            let opts = MeshOptions {
                subdivisions,
                tolerance,
                ..MeshOptions::default()
            };
            let (mesh, tm) = secs(|| extract_mesh(&bt, iso, &opts).expect("mesh"));
            let d = surface_distance(&bt, &mesh).expect("distance");
            let ratio =
                |x: f64, y: Option<f64>| y.map_or(String::new(), |y| format!("({:.2}x)", x / y));
            println!(
                "  {label:<34} {:>9} triangles {:<7} {tm:>7.3} s {:<8} distance max {:.3} p99.9 {:.3} mean {:.4} voxel, {} open edges ({} with more than two triangles), turning {:.4}",
                mesh.triangles.len(),
                ratio(mesh.triangles.len() as f64, fe.map(|f| f.0 as f64)),
                ratio(tm, fe.map(|f| f.2)),
                d.max,
                d.p999,
                d.mean,
                mesh.open_edges(),
                mesh.nonmanifold_edges(),
                mesh.normal_turning_rate(),
            );
        }
    }
}
