//! Error-driven meshes (the default `MeshOptions`): closed and consistently oriented,
//! every vertex on the exact surface, the flat triangles within the tolerance of it on
//! smooth surfaces, about marching cubes' size, boxes that tile the volume, the same
//! mesh from on-demand storage and for any thread count.

use btvol::mesh::{extract_mesh, extract_mesh_box, surface_distance, Mesh, MeshOptions};
use btvol::{convolve, BtFilter, BtVolume, ConvolveOptions, FilterOptions, SampledVolume};
use btvol::{defaults, synthetic, Storage, WorldTransform};

/// A sphere's distance field, radius `r` voxels, in an `n`^3 grid.
fn sphere(n: usize, r: f64) -> SampledVolume {
    let c = (n as f64 - 1.0) / 2.0 + 0.21;
    SampledVolume::from_fn([n, n, n], WorldTransform::default(), |p| {
        r - ((p[0] - c).powi(2) + (p[1] - c).powi(2) + (p[2] - c).powi(2)).sqrt()
    })
    .unwrap()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn bt_of(vol: &SampledVolume, storage: Storage) -> BtVolume {
    let f = BtFilter::new(defaults::KERNEL, FilterOptions::LEAST_SQUARES).unwrap();
    let opts = ConvolveOptions {
        storage,
        ..ConvolveOptions::default()
    };
    convolve(vol, &f, &opts).unwrap()
}

/// Uniform meshes at `subdivisions` per cube edge.
fn uniform(subdivisions: usize) -> MeshOptions {
    MeshOptions {
        subdivisions,
        ..MeshOptions::default()
    }
}

fn with_tolerance(tolerance: f64) -> MeshOptions {
    MeshOptions {
        subdivisions: 0,
        tolerance,
        ..MeshOptions::default()
    }
}

/// Share of triangles turning counter-clockwise around their vertices' normals.
fn counter_clockwise(m: &Mesh) -> f64 {
    let ok = m
        .triangles
        .iter()
        .filter(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = t.iter().fold([0.0; 3], |s, &i| {
                let v = m.normals[i as usize];
                [s[0] + v[0], s[1] + v[1], s[2] + v[2]]
            });
            dot(cross(sub(b, a), sub(c, a)), n) > 0.0
        })
        .count();
    ok as f64 / m.triangles.len() as f64
}

#[test]
fn sphere_meshes_are_closed_on_the_surface_and_within_the_tolerance() {
    let bt = bt_of(&sphere(32, 11.0), Storage::Lattice);
    let iso = 0.0;
    let default = extract_mesh(&bt, iso, &MeshOptions::default()).unwrap();
    let uniform = extract_mesh(
        &bt,
        iso,
        &MeshOptions {
            subdivisions: 1,
            ..MeshOptions::default()
        },
    )
    .unwrap();
    let mut last: Option<(usize, f64)> = None;
    for tolerance in [defaults::MESH_TOLERANCE, 0.02, 0.01, 0.005] {
        let m = extract_mesh(&bt, iso, &with_tolerance(tolerance)).unwrap();
        if tolerance == defaults::MESH_TOLERANCE {
            assert_eq!(m, default, "the default is the error-driven mesh");
        }
        assert_eq!(m.open_edges(), 0, "tolerance {tolerance}: closed");
        assert!(counter_clockwise(&m) > 0.999, "tolerance {tolerance}");
        let worst = m
            .positions
            .iter()
            .map(|&p| (bt.value(p) - iso).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-8,
            "tolerance {tolerance}: a vertex {worst} off the surface"
        );
        let d = surface_distance(&bt, &m).unwrap();
        eprintln!(
            "tolerance {tolerance}: {} triangles, distance max {:.4} mean {:.5} voxel",
            m.triangles.len(),
            d.max,
            d.mean
        );
        // Measured: max 0.9-1.0x the tolerance (10 points per triangle).
        assert!(d.max <= 1.2 * tolerance, "tolerance {tolerance}: {d:?}");
        assert_eq!(d.unreached, 0);
        if let Some((tris, max)) = last {
            assert!(
                m.triangles.len() > tris && d.max < max,
                "finer is larger and closer"
            );
        }
        assert!(tolerance > 0.03 || m.triangles.len() > default.triangles.len());
        last = Some((m.triangles.len(), d.max));
    }
    // About marching cubes' size: a third of uniform marching tetrahedra's.
    let (e, u) = (default.triangles.len(), uniform.triangles.len());
    assert!(3 * e < 2 * u, "error-driven {e}, uniform {u}");
    // At a tolerance of 0.02 voxel the error-driven mesh is both smaller and closer to
    // the surface than the uniform one (measured: 9026 triangles, max 0.019; uniform
    // 13740, max 0.033).
    let fine = extract_mesh(&bt, iso, &with_tolerance(0.02)).unwrap();
    let (fd, ud) = (
        surface_distance(&bt, &fine).unwrap(),
        surface_distance(&bt, &uniform).unwrap(),
    );
    assert!(fine.triangles.len() < u && fd.max < ud.max, "{fd:?} {ud:?}");
}

#[test]
fn bucky_meshes_are_closed_and_tile_by_boxes() {
    let vol = synthetic::bucky(40).unwrap();
    let bt = bt_of(&vol, Storage::Lattice);
    let opts = MeshOptions::default();
    let whole = extract_mesh(&bt, 50.0, &opts).unwrap();
    assert!(whole.triangles.len() > 1000);
    assert_eq!(whole.open_edges(), 0);
    // Boxes that tile the cubes give the whole mesh's triangles, once each, at the same
    // positions (a refined edge on a box face is refined alike on both sides).
    let cubes = bt.dims().cubes;
    let cut = [cubes[0] / 2, cubes[1] / 3, cubes[2] / 2];
    let key = |p: [f64; 3]| p.map(|x| (x * 1e9).round() as i64);
    let tri_set = |meshes: &[&Mesh]| {
        let mut v: Vec<[[i64; 3]; 3]> = meshes
            .iter()
            .flat_map(|m| {
                m.triangles.iter().map(move |t| {
                    let mut k = t.map(|i| key(m.positions[i as usize]));
                    k.sort();
                    k
                })
            })
            .collect();
        v.sort();
        v
    };
    let mut pieces = Vec::new();
    for z in 0..2 {
        for x in 0..2 {
            let lo = [[0, cut[0]][x], 0, [0, cut[2]][z]];
            let hi = [[cut[0], cubes[0]][x], cubes[1], [cut[2], cubes[2]][z]];
            pieces.push(extract_mesh_box(&bt, 50.0, &opts, lo, hi).unwrap());
        }
    }
    let refs: Vec<&Mesh> = pieces.iter().collect();
    assert_eq!(tri_set(&refs), tri_set(&[&whole]));
}

#[test]
fn on_demand_storage_and_thread_counts_give_the_same_mesh() {
    let vol = synthetic::bucky(40).unwrap();
    let lattice = bt_of(&vol, Storage::Lattice);
    let on_demand = bt_of(
        &vol,
        Storage::OnDemand {
            brick_cubes: 8,
            cache_bytes: 64 << 20,
        },
    );
    let opts = with_tolerance(0.02);
    let a = extract_mesh(&lattice, 50.0, &opts).unwrap();
    let b = extract_mesh(&on_demand, 50.0, &opts).unwrap();
    assert_eq!(a, b);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| extract_mesh(&lattice, 50.0, &opts).unwrap());
    assert_eq!(a, one);
}

#[test]
fn bad_mesh_options_are_refused() {
    let bt = bt_of(&sphere(12, 4.0), Storage::Lattice);
    for tolerance in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let e = extract_mesh(&bt, 0.0, &with_tolerance(tolerance)).unwrap_err();
        assert!(e.to_string().contains("tolerance"), "{e}");
    }
    let e = extract_mesh(
        &bt,
        0.0,
        &MeshOptions {
            subdivisions: 9,
            ..MeshOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("subdivisions"), "{e}");
    // A uniform mesh ignores the tolerance.
    let m = extract_mesh(
        &bt,
        0.0,
        &MeshOptions {
            subdivisions: 1,
            tolerance: f64::NAN,
            ..MeshOptions::default()
        },
    );
    assert!(m.is_ok());
}

/// White noise: ambiguous faces everywhere, so both cubes across a face often have
/// loops whose fans could take the same diagonal in that face.
#[test]
fn noise_meshes_keep_two_triangles_per_edge() {
    let vol = SampledVolume::from_fn([24, 24, 24], WorldTransform::default(), |p| {
        // A hash of the sample's index (splitmix64), in [0, 1).
        let i = p.iter().fold(0u64, |h, &x| h * 64 + x.round() as u64);
        let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    })
    .unwrap();
    let bt = bt_of(&vol, Storage::Lattice);
    let extent = bt.extent_voxels();
    // Within `margin` voxels of the grid's boundary.
    let near_boundary =
        |p: [f64; 3], margin: f64| (0..3).any(|k| p[k] <= margin || p[k] >= extent[k] - margin);
    // Error-driven (coarse and default), then uniform meshes (marching tetrahedra on
    // the BT tetrahedra and on a grid twice as fine, oriented from the signs alone).
    let cases = [
        (with_tolerance(1e3), 1e-9),
        (with_tolerance(defaults::MESH_TOLERANCE), 1.0),
        (uniform(1), 1e-9),
        (uniform(2), 1e-9),
    ];
    for (opts, margin) in cases {
        let m = extract_mesh(&bt, 0.5, &opts).unwrap();
        let over = m.nonmanifold_edges();
        let open = m.open_edge_list();
        println!(
            "noise 24^3, subdivisions {} tolerance {}: {} triangles, {over} edges with more than two, {} open",
            opts.subdivisions,
            opts.tolerance,
            m.triangles.len(),
            open.len()
        );
        assert!(m.triangles.len() > 40_000);
        // Where every fan of a loop has a diagonal in a cube face, the loop is
        // triangulated to a centre point (before: 1 edge in ~1700 had four triangles).
        assert_eq!(over, 0);
        // Open edges are the surface's rim on the grid's boundary (refined ones move
        // off it by less than a voxel): every triangle turns the way its neighbours do
        // (uniform meshes oriented by their vertex normals had 12052 of 138048 edges
        // the wrong way round on this volume at subdivisions 1).
        for (a, b) in open {
            let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
            assert!(
                near_boundary(pa, margin) && near_boundary(pb, margin),
                "{pa:?} {pb:?}"
            );
        }
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!(
                (bt.value(*p) - 0.5).abs() < 1e-8,
                "vertex {p:?} off the surface"
            );
            assert!((dot(*n, *n) - 1.0).abs() < 1e-9);
        }
    }
}
