//! Meshes of sub-boxes of cubes (`extract_mesh_box`, C: `btv_mesh_extract_box`), the
//! building block of distributed runs: boxes that tile the cubes give the serial
//! triangles exactly once, and pieces convolved with ghost layers as wide as the kernel
//! give the serial surface.

use std::collections::HashMap;

use btvol::mesh::{extract_mesh, extract_mesh_box, Mesh, MeshOptions};
use btvol::{convolve, BtFilter, ConvolveOptions, FilterOptions, Kernel, SampledVolume};
use btvol::{synthetic, WorldTransform};

/// Vertex positions quantised to 1e-9 voxel (exact duplicates only), with counts.
fn vertex_set(meshes: &[&Mesh]) -> HashMap<[i64; 3], usize> {
    let mut set = HashMap::new();
    for m in meshes {
        for p in &m.positions {
            *set.entry(p.map(|x| (x * 1e9).round() as i64)).or_insert(0) += 1;
        }
    }
    set
}

/// Triangles as sorted triples of quantised positions.
fn triangle_set(meshes: &[&Mesh]) -> Vec<[[i64; 3]; 3]> {
    let mut tris: Vec<[[i64; 3]; 3]> = meshes
        .iter()
        .flat_map(|m| {
            m.triangles.iter().map(move |t| {
                let mut v = t.map(|i| m.positions[i as usize].map(|x| (x * 1e9).round() as i64));
                v.sort();
                v
            })
        })
        .collect();
    tris.sort();
    tris
}

fn bt_of(vol: &SampledVolume, kernel: Kernel, refinement: usize) -> btvol::BtVolume {
    let f = BtFilter::new(
        kernel,
        FilterOptions {
            refinement,
            ..FilterOptions::LEAST_SQUARES
        },
    )
    .unwrap();
    convolve(vol, &f, &ConvolveOptions::default()).unwrap()
}

#[test]
fn whole_box_is_the_mesh_and_boxes_tile_it() {
    let vol = synthetic::bucky(24).unwrap();
    let bt = bt_of(&vol, Kernel::CatmullRom, 1);
    let opts = MeshOptions {
        subdivisions: 2,
        ..MeshOptions::default()
    };
    let cubes = bt.dims().cubes;
    let serial = extract_mesh(&bt, 50.0, &opts).unwrap();
    assert!(serial.triangles.len() > 1000);
    assert_eq!(
        extract_mesh_box(&bt, 50.0, &opts, [0; 3], cubes).unwrap(),
        serial
    );
    // 2 x 3 x 2 boxes with uneven cuts.
    let cuts = [
        vec![0, 9, cubes[0]],
        vec![0, 5, 14, cubes[1]],
        vec![0, 11, cubes[2]],
    ];
    let mut parts = Vec::new();
    for x in cuts[0].windows(2) {
        for y in cuts[1].windows(2) {
            for z in cuts[2].windows(2) {
                let (lo, hi) = ([x[0], y[0], z[0]], [x[1], y[1], z[1]]);
                parts.push(extract_mesh_box(&bt, 50.0, &opts, lo, hi).unwrap());
            }
        }
    }
    let refs: Vec<&Mesh> = parts.iter().collect();
    let n_tris: usize = parts.iter().map(|m| m.triangles.len()).sum();
    assert_eq!(n_tris, serial.triangles.len());
    assert_eq!(triangle_set(&refs), triangle_set(&[&serial]));
    let parts_v = vertex_set(&refs);
    let serial_v = vertex_set(&[&serial]);
    assert_eq!(parts_v.len(), serial_v.len());
    assert!(parts_v.keys().all(|k| serial_v.contains_key(k)));
    // Vertices on the cut planes appear in several parts.
    assert!(parts.iter().map(|m| m.positions.len()).sum::<usize>() > serial.positions.len());
}

#[test]
fn pieces_with_ghost_layers_give_the_serial_surface() {
    // Two pieces split at sample 13 along x or z (a shared sample plane), each with as many
    // ghost samples as the kernel's radius: bit-identical ordinates, so the same vertices.
    let n = 26;
    let full = synthetic::bucky(n).unwrap();
    let opts = MeshOptions {
        subdivisions: 2,
        ..MeshOptions::default()
    };
    for (kernel, refinement) in [(Kernel::CatmullRom, 1), (Kernel::CubicBSpline, 2)] {
        let ghost = kernel.radius();
        let serial = extract_mesh(&bt_of(&full, kernel.clone(), refinement), 50.0, &opts).unwrap();
        for axis in [0, 2] {
            let split = 13;
            let mut parts = Vec::new();
            for (a0, a1) in [(0, split), (split, n - 1)] {
                let (g0, g1) = (a0.saturating_sub(ghost), (a1 + ghost).min(n - 1));
                // ndarray axes are [z, y, x].
                let view = full
                    .data()
                    .slice_axis(ndarray::Axis(2 - axis), ndarray::Slice::from(g0..=g1));
                let data: Vec<f32> = view.iter().copied().collect();
                let mut dims = [n; 3];
                dims[axis] = g1 - g0 + 1;
                let mut origin = [0.0; 3];
                origin[axis] = g0 as f64;
                let t = WorldTransform {
                    origin,
                    spacing: [1.0; 3],
                    ..Default::default()
                };
                let piece = SampledVolume::from_slice(&data, dims, t).unwrap();
                let bt = bt_of(&piece, kernel.clone(), refinement);
                let (mut lo, mut hi) = ([0; 3], bt.dims().cubes);
                lo[axis] = refinement * (a0 - g0);
                hi[axis] = refinement * (a1 - g0);
                parts.push(extract_mesh_box(&bt, 50.0, &opts, lo, hi).unwrap());
            }
            let what = format!("{} split along axis {axis}", kernel.name());
            assert_eq!(
                parts.iter().map(|m| m.triangles.len()).sum::<usize>(),
                serial.triangles.len(),
                "{what}"
            );
            let q = |p: [f64; 3]| p.map(|x| (x * 1e6).round() as i64);
            let serial_v: std::collections::HashSet<[i64; 3]> =
                serial.positions.iter().map(|p| q(*p)).collect();
            let parts_v: std::collections::HashSet<[i64; 3]> = parts
                .iter()
                .flat_map(|m| m.positions.iter().map(|p| q(*p)))
                .collect();
            assert_eq!(parts_v, serial_v, "{what}");
            let refs: Vec<&Mesh> = parts.iter().collect();
            assert_eq!(
                triangle_set(&refs).len(),
                triangle_set(&[&serial]).len(),
                "{what}"
            );
        }
    }
}

#[test]
fn bad_boxes_are_errors() {
    let vol = synthetic::bucky(8).unwrap();
    let bt = bt_of(&vol, Kernel::CatmullRom, 1);
    let opts = MeshOptions::default();
    let c = bt.dims().cubes;
    assert!(extract_mesh_box(&bt, 50.0, &opts, [0; 3], [c[0] + 1, c[1], c[2]]).is_err());
    assert!(extract_mesh_box(&bt, 50.0, &opts, [3, 0, 0], [2, c[1], c[2]]).is_err());
    let empty = extract_mesh_box(&bt, 50.0, &opts, [2, 0, 0], [2, c[1], c[2]]).unwrap();
    assert!(empty.triangles.is_empty() && empty.positions.is_empty());
}

/// Sampling a mesh at another level than its own is an error (it used to give points
/// near 1e23 with success): named from the mesh's level, and for a mesh made by hand
/// (no level) from points that do not reach the level near the mesh.
#[test]
fn sampling_a_mesh_at_another_level_is_an_error() {
    let vol = SampledVolume::from_fn([24; 3], WorldTransform::default(), |p| {
        let d = p.map(|x| x - 11.5);
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    })
    .unwrap();
    let bt = bt_of(&vol, Kernel::CatmullRom, 1);
    let mesh = extract_mesh(&bt, 4.0, &MeshOptions::default()).unwrap();
    assert_eq!(mesh.iso, Some(4.0));
    assert!(btvol::sampling::sample_surface(&bt, &mesh, 4.0, 200, 3).is_ok());
    let e = btvol::sampling::sample_surface(&bt, &mesh, 9.0, 200, 3).unwrap_err();
    assert!(e.to_string().contains("the mesh is of iso 4"), "{e}");
    // A mesh made by hand, far from any surface of a blob (values and gradient near
    // 0 there): Newton shoots off instead of meeting the level.
    let blob = SampledVolume::from_fn([24; 3], WorldTransform::default(), |p| {
        let d = p.map(|x| x - 11.5);
        (-(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / 4.0).exp()
    })
    .unwrap();
    let bt = bt_of(&blob, Kernel::CatmullRom, 1);
    let by_hand = Mesh {
        positions: vec![[1.0, 1.0, 1.0], [2.0, 1.0, 1.0], [1.0, 2.0, 1.0]],
        normals: vec![[0.0, 0.0, 1.0]; 3],
        triangles: vec![[0, 1, 2]],
        iso: None,
    };
    let e = btvol::sampling::sample_surface(&bt, &by_hand, 0.5, 20, 3).unwrap_err();
    assert!(
        e.to_string().contains("did not reach the isosurface 0.5"),
        "{e}"
    );
}
