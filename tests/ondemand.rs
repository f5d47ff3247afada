//! On-demand BT Volumes against the whole lattice: the same ordinates (bit for bit) for
//! every kernel, fit, boundary rule and refinement; conservative brick bounds; the same
//! images, meshes, surface samples, queries and default iso; the cache (iso changes make
//! only new bricks, eviction under a small budget, budgets too small for the work).

mod common;

use btvol::mesh::{extract_mesh, extract_mesh_box, MeshOptions};
use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
use btvol::sampling::sample_surface;
use btvol::*;
use common::*;

/// Both storages of `vol` convolved with `kernel` (on demand in bricks of `brick`
/// cubes, so that small volumes have many bricks and partial edge bricks).
fn both(
    vol: &SampledVolume,
    kernel: Kernel,
    fit: FitMode,
    refinement: usize,
    boundary: Boundary,
    precision: Precision,
    brick: usize,
) -> Option<(BtVolume, BtVolume)> {
    let filter = BtFilter::new(kernel, FilterOptions { fit, refinement }).ok()?;
    let opts = ConvolveOptions {
        boundary,
        precision,
        ..Default::default()
    };
    let whole = convolve(vol, &filter, &opts).unwrap();
    let lazy = convolve(
        vol,
        &filter,
        &ConvolveOptions {
            storage: Storage::OnDemand {
                brick_cubes: brick,
                cache_bytes: 1 << 30,
            },
            ..opts
        },
    )
    .unwrap();
    assert!(lazy.is_on_demand() && !whole.is_on_demand());
    Some((whole, lazy))
}

/// Both storages with the product's defaults, on demand in bricks of 8 cubes.
fn with_defaults(vol: &SampledVolume) -> (BtVolume, BtVolume) {
    both(
        vol,
        defaults::KERNEL,
        defaults::FIT,
        1,
        Boundary::Clamp,
        Precision::F32,
        8,
    )
    .unwrap()
}

fn bits(c: [f64; 20]) -> [u64; 20] {
    c.map(f64::to_bits)
}

/// The 6 tetrahedra of cube `c` have the same coefficients, bit for bit, in both.
fn assert_same_cube(whole: &BtVolume, lazy: &BtVolume, c: [usize; 3], what: &str) {
    for h in 0..6 {
        assert_eq!(
            bits(lazy.tet_coefficients(c, h)),
            bits(whole.tet_coefficients(c, h)),
            "{what}: cube {c:?} tet {h}"
        );
    }
}

const KERNELS: [Kernel; 8] = [
    Kernel::Tent,
    Kernel::CubicBSpline,
    Kernel::PrefilteredBSpline,
    Kernel::CatmullRom,
    Kernel::MitchellNetravali { b: 0.3, c: 0.35 },
    Kernel::Gaussian {
        sigma: 0.8,
        radius: 2,
    },
    Kernel::Lanczos { a: 2 },
    Kernel::Box,
];

/// Every tetrahedron's coefficients, made brick by brick, equal the whole lattice's
/// bit for bit, every brick's bound holds the exact range of each of its cubes, and
/// bricks made for a few levels (cube by cube) miss no active tetrahedron.
#[test]
fn ordinates_and_bounds_match_every_kernel_fit_boundary_refinement() {
    let vol = random_volume([7, 6, 5], 11);
    let mut runs = 0;
    for kernel in KERNELS {
        for fit in [FitMode::Interpolate, FitMode::LeastSquares] {
            for boundary in [Boundary::Clamp, Boundary::Zero, Boundary::Mirror] {
                for refinement in [1, 2] {
                    let Some((whole, lazy)) = both(
                        &vol,
                        kernel.clone(),
                        fit,
                        refinement,
                        boundary,
                        Precision::F32,
                        3,
                    ) else {
                        continue;
                    };
                    runs += 1;
                    let what = format!("{} {fit:?} {boundary:?} r{refinement}", kernel.name());
                    // Bricks made for some levels hold only the cubes whose bound can
                    // hold one (extended for each new level): no active cube is missed.
                    let ranges = whole.cube_ranges().unwrap();
                    let lo = ranges.iter().map(|r| r[0]).fold(f32::INFINITY, f32::min) as f64;
                    let hi = ranges
                        .iter()
                        .map(|r| r[1])
                        .fold(f32::NEG_INFINITY, f32::max) as f64;
                    let near = |f: f64| lo + f * (hi - lo);
                    for iso in [near(0.1), near(0.45), near(0.8), near(0.95)] {
                        assert_eq!(
                            lazy.count_active_tets(&[iso]).unwrap(),
                            whole.count_active_tets(&[iso]).unwrap(),
                            "{what}: active tetrahedra at iso {iso}"
                        );
                    }
                    let c = whole.dims().cubes;
                    let bounds = lazy.macro_ranges();
                    let m = lazy.macrocell_size();
                    let g = lazy.macro_dims();
                    for z in 0..c[2] {
                        for y in 0..c[1] {
                            for x in 0..c[0] {
                                assert_same_cube(&whole, &lazy, [x, y, z], &what);
                                let r = ranges[x + c[0] * (y + c[1] * z)];
                                let b = bounds[x / m + g[0] * (y / m + g[1] * (z / m))];
                                assert!(
                                    b[0] <= r[0] && r[1] <= b[1],
                                    "{what}: brick bound {b:?} misses cube range {r:?}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(runs >= 40, "{runs} kernel/fit combinations ran");
}

/// Bounds stay conservative where they are tightest, a flat field (the f32 sums' and
/// the f16 store's rounding are in their margin: without either margin this fails), and
/// on f16 storage of random volumes; the f16 bricks equal the f16 lattice.
#[test]
fn f16_bricks_match_and_bounds_hold() {
    // A flat field, whose ordinates are the sums' rounding (and f16's) off its value: a
    // level at the stored value holds every tetrahedron only if the bounds allow for
    // that rounding.
    let flat = SampledVolume::from_fn([9, 8, 7], WorldTransform::default(), |_| 1000.3).unwrap();
    for precision in [Precision::F32, Precision::F16] {
        let (whole, lazy) = both(
            &flat,
            defaults::KERNEL,
            FitMode::Interpolate,
            1,
            Boundary::Clamp,
            precision,
            4,
        )
        .unwrap();
        let stored = whole.cube_ranges().unwrap()[0][0] as f64;
        if precision == Precision::F16 {
            assert_ne!(stored, 1000.3f32 as f64, "f16 rounds the field");
        }
        let all = whole.count_active_tets(&[stored]).unwrap();
        // (f32 ordinates differ by an ulp or so from cube to cube.)
        if precision == Precision::F16 {
            assert_eq!(all, 6 * 8 * 7 * 6);
        }
        assert!(all > 0);
        assert_eq!(
            lazy.count_active_tets(&[stored]).unwrap(),
            all,
            "{precision:?}"
        );
    }
    let vol = random_volume([9, 8, 7], 5);
    for kernel in [
        Kernel::CatmullRom,
        Kernel::Lanczos { a: 3 },
        defaults::KERNEL,
    ] {
        let (whole, lazy) = both(
            &vol,
            kernel.clone(),
            FitMode::Interpolate,
            1,
            Boundary::Clamp,
            Precision::F16,
            4,
        )
        .unwrap();
        let c = whole.dims().cubes;
        let ranges = whole.cube_ranges().unwrap();
        // The cube bounds (f16 rounding in their margin) miss no active tetrahedron.
        let lo = ranges.iter().map(|r| r[0]).fold(f32::INFINITY, f32::min) as f64;
        let hi = ranges
            .iter()
            .map(|r| r[1])
            .fold(f32::NEG_INFINITY, f32::max) as f64;
        for f in [0.1, 0.3, 0.5, 0.7, 0.9] {
            let iso = lo + f * (hi - lo);
            assert_eq!(
                lazy.count_active_tets(&[iso]).unwrap(),
                whole.count_active_tets(&[iso]).unwrap(),
                "{} f16 at iso {iso}",
                kernel.name()
            );
        }
        let (m, g) = (lazy.macrocell_size(), lazy.macro_dims());
        for (i, r) in ranges.iter().enumerate() {
            let p = [i % c[0], (i / c[0]) % c[1], i / (c[0] * c[1])];
            let b = lazy.macro_ranges()[p[0] / m + g[0] * (p[1] / m + g[1] * (p[2] / m))];
            assert!(b[0] <= r[0] && r[1] <= b[1], "{b:?} vs {r:?}");
            assert_eq!(
                bits(lazy.tet_coefficients(p, 3)),
                bits(whole.tet_coefficients(p, 3))
            );
        }
    }
}

fn levels(isos: &[f64]) -> Vec<IsoLevel> {
    isos.iter()
        .enumerate()
        .map(|(i, &v)| IsoLevel {
            value: v,
            color: [0.9, 0.3 + 0.2 * i as f32, 0.4],
            opacity: if i == 0 { 1.0 } else { 0.5 },
        })
        .collect()
}

/// The CPU renderer gives the same bytes and depths on both storages: one and several
/// levels, orthographic and perspective, supersampled, random levels, both precisions.
#[test]
fn images_are_identical() {
    let vol = synthetic::bucky(24).unwrap();
    let mut rng = Rng(3);
    for precision in [Precision::F32, Precision::F16] {
        let (whole, lazy) = both(
            &vol,
            defaults::KERNEL,
            defaults::FIT,
            1,
            Boundary::Clamp,
            precision,
            8,
        )
        .unwrap();
        let (lo, hi) = whole.world_bounds();
        for (k, persp) in [(0, false), (1, true), (2, false)] {
            let isos: Vec<f64> = match k {
                0 => vec![50.0],
                1 => vec![rng.range(20.0, 120.0)],
                _ => vec![rng.range(20.0, 60.0), rng.range(60.0, 140.0)],
            };
            let cam = Camera::framing(lo, hi, [0.4, 0.7, -0.6], [0.0, 0.0, 1.0], persp, 72, 56);
            let opts = RenderOptions {
                supersample: if k == 2 { 2 } else { 1 },
                ..Default::default()
            };
            let a = render_cpu(&whole, &cam, &levels(&isos), &opts).unwrap();
            let b = render_cpu(&lazy, &cam, &levels(&isos), &opts).unwrap();
            assert!(a.hit_count() > 200, "{isos:?}: {} hits", a.hit_count());
            assert!(a.rgba == b.rgba, "{precision:?} {isos:?}: images differ");
            assert_eq!(
                a.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                b.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
            );
            assert_eq!(
                whole.active_bounds(&isos).unwrap(),
                lazy.active_bounds(&isos).unwrap()
            );
            assert_eq!(
                whole.count_active_tets(&isos).unwrap(),
                lazy.count_active_tets(&isos).unwrap()
            );
        }
    }
}

/// Meshes (whole and by boxes), surface samples, value and gradient queries and the
/// default iso are the same on both storages.
#[test]
fn meshes_samples_queries_are_identical() {
    let vol = synthetic::marschner_lobb_volume(21).unwrap();
    let (whole, lazy) = both(
        &vol,
        Kernel::CatmullRom,
        FitMode::LeastSquares,
        2,
        Boundary::Mirror,
        Precision::F32,
        5,
    )
    .unwrap();
    for (iso, subdivisions) in [(0.5, 1), (0.31, 2)] {
        let opts = MeshOptions {
            subdivisions,
            ..Default::default()
        };
        let a = extract_mesh(&whole, iso, &opts).unwrap();
        let b = extract_mesh(&lazy, iso, &opts).unwrap();
        assert!(a.triangles.len() > 1000);
        assert_eq!(a, b, "iso {iso}");
        let (lo, hi) = ([3, 0, 7], [30, 17, 40]);
        assert_eq!(
            extract_mesh_box(&whole, iso, &opts, lo, hi).unwrap(),
            extract_mesh_box(&lazy, iso, &opts, lo, hi).unwrap()
        );
        assert_eq!(
            sample_surface(&whole, &a, iso, 500, 9).unwrap(),
            sample_surface(&lazy, &b, iso, 500, 9).unwrap()
        );
    }
    let mut rng = Rng(8);
    let (lo, hi) = whole.world_bounds();
    for _ in 0..300 {
        let p: [f64; 3] = std::array::from_fn(|k| rng.range(lo[k] - 0.5, hi[k] + 0.5));
        assert_eq!(whole.value_gradient(p), lazy.value_gradient(p), "{p:?}");
    }
    assert_eq!(iso::default_iso(&whole), iso::default_iso(&lazy));
    assert_eq!(Histogram::of_bt(&whole, 64), Histogram::of_bt(&lazy, 64));
}

/// Larger bricks (9^3 cubes, partial at the edges) give the same ordinates too, as made
/// for levels and as made for queries (a cube's neighbourhood, then the rest).
#[test]
fn bricks_filled_in_blocks_match() {
    let vol = random_volume([13, 12, 11], 5);
    for kernel in [defaults::KERNEL, Kernel::CatmullRom] {
        for fit in [FitMode::Interpolate, FitMode::LeastSquares] {
            for refinement in [1, 2] {
                let (whole, lazy) = both(
                    &vol,
                    kernel.clone(),
                    fit,
                    refinement,
                    Boundary::Zero,
                    Precision::F32,
                    9,
                )
                .unwrap();
                let what = format!("{} {fit:?} r{refinement}", kernel.name());
                let r = whole.value_range();
                for iso in [0.3, 0.6].map(|f| r[0] as f64 + f * (r[1] - r[0]) as f64) {
                    assert_eq!(
                        lazy.count_active_tets(&[iso]).unwrap(),
                        whole.count_active_tets(&[iso]).unwrap(),
                        "{what}: iso {iso}"
                    );
                }
                let c = whole.dims().cubes;
                for z in 0..c[2] {
                    for y in 0..c[1] {
                        for x in 0..c[0] {
                            assert_same_cube(&whole, &lazy, [x, y, z], &what);
                        }
                    }
                }
            }
        }
    }
}

/// Distance from the corner (0, 0, 0) on 33^3 samples: small levels have small
/// surfaces near the corner, larger ones cross more bricks.
fn corner_distance() -> SampledVolume {
    SampledVolume::from_fn([33, 33, 33], WorldTransform::default(), |p| {
        (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
    })
    .unwrap()
}

/// An iso change makes only the bricks that become active; returning to an earlier
/// level reuses them; nothing is made before the first request.
#[test]
fn iso_changes_make_only_new_bricks() {
    let vol = corner_distance();
    let (_, lazy) = with_defaults(&vol);
    let stats = || lazy.cache_stats().unwrap();
    assert_eq!(stats().made, 0);
    let (lo, hi) = lazy.world_bounds();
    let cam = Camera::framing(lo, hi, [0.0, 0.3, -1.0], [0.0, 1.0, 0.0], false, 40, 30);
    let render = |iso: f64| render_cpu(&lazy, &cam, &levels(&[iso]), &RenderOptions::default());
    let first = render(12.0).unwrap();
    let s1 = stats();
    assert!(s1.cached > 0 && s1.cached < s1.bricks / 3, "{s1:?}");
    // Inside those bricks, only the cubes near the surface get ordinates.
    let per_brick = 32 * 32 * 32 / s1.bricks;
    assert!(
        s1.cubes_made < s1.cached * per_brick / 2,
        "{} of the {} bricks' cubes made",
        s1.cubes_made,
        s1.cached
    );
    // And of those only the ones whose exact range holds the level are kept, as
    // compact blocks: the held bricks are far smaller than whole brick lattices.
    assert!(
        s1.cubes_kept > 0 && s1.cubes_kept < s1.cubes_made / 2,
        "{s1:?}"
    );
    assert!(s1.cached_bytes < s1.cached * s1.brick_bytes / 3, "{s1:?}");
    let _ = render(30.0).unwrap();
    let s2 = stats();
    assert!(
        s2.cached > s1.cached && s2.cubes_made > s1.cubes_made,
        "a wider surface needs more bricks and cubes: {s1:?} then {s2:?}"
    );
    assert!(s2.cubes_made < 32 * 32 * 32, "{s2:?}");
    assert_eq!(render(12.0).unwrap().rgba, first.rgba);
    assert_eq!(stats().made, s2.made, "going back reuses the cache");
    assert_eq!(stats().cached, s2.cached);
    assert!(stats().brick_bytes > 25 * 25 * 25 * 4 + 512 * 8);
}

/// Under a budget that holds a level's bricks but not also those that queries all over
/// the volume fill, bricks are evicted and made again, with the same images and
/// values; a budget below one brick, or below the bricks one request may need, is a
/// clear error.
#[test]
fn eviction_and_budgets() {
    let vol = corner_distance();
    let (whole, lazy) = with_defaults(&vol);
    let (lo, hi) = lazy.world_bounds();
    let cam = Camera::framing(lo, hi, [0.2, 0.5, -1.0], [0.0, 1.0, 0.0], true, 40, 30);
    let opts = RenderOptions::default();
    // The bricks a level may need: those whose bound holds it (the macrocells of an
    // on-demand volume are its bricks).
    let need = |iso: f64| {
        let b = lazy.macro_ranges();
        b.iter()
            .filter(|r| r[0] as f64 <= iso && iso <= r[1] as f64)
            .count()
    };
    let brick = lazy.cache_stats().unwrap().brick_bytes;
    lazy.set_cache_budget(need(12.0) * brick).unwrap();
    let mut made = vec![];
    for round in 0..2 {
        let want = render_cpu(&whole, &cam, &levels(&[12.0]), &opts).unwrap();
        let got = render_cpu(&lazy, &cam, &levels(&[12.0]), &opts).unwrap();
        assert!(got.rgba == want.rgba, "round {round}");
        made.push(lazy.cache_stats().unwrap().made);
        // A value at the centre of every cube: each brick gets all its cubes.
        for z in 0..32 {
            for y in 0..32 {
                for x in 0..32 {
                    let p = [x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5];
                    assert_eq!(lazy.value(p).to_bits(), whole.value(p).to_bits(), "{p:?}");
                }
            }
        }
        let s = lazy.cache_stats().unwrap();
        assert!(s.cached_bytes <= s.budget, "{s:?}");
    }
    assert!(
        made[1] > made[0],
        "bricks were evicted and made again: {made:?}"
    );
    // Too small for one brick.
    let e = lazy.set_cache_budget(brick / 2).unwrap_err();
    assert!(
        matches!(e, Error::TooLarge(_)) && e.to_string().contains("one brick"),
        "{e}"
    );
    // Too small for the bricks of a level: refused before anything is made.
    lazy.set_cache_budget(2 * brick).unwrap();
    let made = lazy.cache_stats().unwrap().made;
    let e = render_cpu(&lazy, &cam, &levels(&[30.0]), &opts).unwrap_err();
    assert!(e.to_string().contains("cache budget"), "{e}");
    assert_eq!(lazy.cache_stats().unwrap().made, made);
    assert!(whole.set_cache_budget(1 << 20).is_err());
}

/// Lattice storage of an on-demand volume (for files and the GPU) is the whole
/// convolution, and saves to the same .btv bytes.
#[test]
fn to_lattice_equals_the_whole_convolution() {
    let vol = random_volume([8, 7, 9], 2);
    let (whole, lazy) = both(
        &vol,
        Kernel::CatmullRom,
        FitMode::Interpolate,
        1,
        Boundary::Clamp,
        Precision::F32,
        4,
    )
    .unwrap();
    let made = lazy.to_lattice().unwrap();
    assert!(!made.is_on_demand());
    assert_eq!(made.ordinates(), whole.ordinates());
    assert_eq!(made.cube_ranges(), whole.cube_ranges());
    let (meta, opts) = (io::btv::BtvMeta::default(), io::btv::SaveOptions::default());
    assert_eq!(
        io::btv::encode(&whole, &meta, &opts).unwrap(),
        io::btv::encode(&lazy, &meta, &opts).unwrap()
    );
}

/// Convolving a volume that is given up (`convolve_owned`, as the CLI does) gives the
/// same BT Volume, bit for bit (ordinates, bounds, shading normals), for every boundary
/// rule, with and without the prefilter: its padded samples are made in the volume's
/// own buffer, and the smooth shading normals read a copy of integer samples in uint8
/// (1 byte each) or int16 (2 bytes), other samples where they are (4 bytes).
#[test]
fn owned_convolution_is_the_same_in_less_memory() {
    let dims = [9, 8, 7];
    let scale = |k: f64, t: f64| {
        let r = random_volume(dims, 7);
        let v: Vec<f64> = r
            .data()
            .iter()
            .map(|&x| (k * (x as f64 + t)).round())
            .collect();
        SampledVolume::from_slice(&v, dims, WorldTransform::default()).unwrap()
    };
    let make = |what: &str| match what {
        "uint8" => scale(127.0, 1.0),
        "int16" => scale(3000.0, 0.0),
        _ => random_volume(dims, 7),
    };
    for (what, bytes) in [("uint8", 1), ("int16", 2), ("float", 4)] {
        for boundary in [Boundary::Clamp, Boundary::Zero, Boundary::Mirror] {
            for kernel in [defaults::KERNEL, Kernel::CatmullRom] {
                let filter = BtFilter::new(kernel.clone(), FilterOptions::LEAST_SQUARES).unwrap();
                let opts = ConvolveOptions {
                    boundary,
                    storage: Storage::OnDemand {
                        brick_cubes: 4,
                        cache_bytes: 1 << 30,
                    },
                    ..Default::default()
                };
                let case = format!("{what} {boundary:?} {}", kernel.name());
                let vol = make(what);
                let kept = convolve(&vol, &filter, &opts).unwrap();
                drop(vol);
                let given =
                    btvol::convolve::convolve_owned(make(what), &filter, &opts, &Progress::none())
                        .unwrap();
                assert_eq!(
                    kept.to_lattice().unwrap().ordinates(),
                    given.to_lattice().unwrap().ordinates(),
                    "{case}"
                );
                assert_eq!(kept.macro_ranges(), given.macro_ranges(), "{case}");
                let rec = given.reconstruction().unwrap();
                assert_eq!(rec.memory_bytes(), bytes * 9 * 8 * 7, "{case}");
                assert_eq!(
                    kept.reconstruction().unwrap().memory_bytes(),
                    4 * 9 * 8 * 7,
                    "{case}"
                );
                let mut rng = Rng(3);
                for _ in 0..50 {
                    let p = [8.0, 7.0, 6.0].map(|n: f64| rng.range(-0.5, n + 0.5));
                    let g = |bt: &BtVolume| {
                        bt.shading_gradient(p, [0.0; 3], Normals::Reconstruction)
                            .map(f64::to_bits)
                    };
                    assert_eq!(g(&kept), g(&given), "{case} at {p:?}");
                }
            }
        }
    }
}

/// Cube bounds weigh the samples near a cube by the weight they carry: on a smooth
/// field a brick makes few more cubes than it keeps, and far from zero (a CT's air at
/// -1000, say) as few as near it, for every kind of filter. (Bounds by the weight sums'
/// extremes times the window's range made every cube of the field far from zero, and
/// 8-60 times the cubes kept near it.)
#[test]
fn cube_bounds_are_tight_wherever_the_values_lie() {
    let field = |offset: f64| {
        SampledVolume::from_fn([33, 33, 33], WorldTransform::default(), move |p| {
            offset + 40.0 * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
        })
        .unwrap()
    };
    let gaussian = Kernel::Gaussian {
        sigma: 1.0,
        radius: 3,
    };
    // Kernel, fit, and the most cubes made per cube kept at refinements 1 and 2.
    let cases = [
        (defaults::KERNEL, FitMode::Interpolate, [3.0, 4.5]),
        (Kernel::CatmullRom, FitMode::LeastSquares, [7.0, 7.5]),
        (gaussian, FitMode::Interpolate, [3.5, 6.5]),
        (Kernel::Lanczos { a: 3 }, FitMode::Interpolate, [20.0, 20.0]),
    ];
    for (kernel, fit, most) in cases {
        for (refinement, most) in [1, 2].into_iter().zip(most) {
            let made_per_kept = |offset: f64| {
                let (_, lazy) = both(
                    &field(offset),
                    kernel.clone(),
                    fit,
                    refinement,
                    Boundary::Clamp,
                    Precision::F32,
                    8,
                )
                .unwrap();
                lazy.count_active_tets(&[offset + 600.0]).unwrap();
                let s = lazy.cache_stats().unwrap();
                assert!(s.cubes_kept > 400, "{s:?}");
                s.cubes_made as f64 / s.cubes_kept as f64
            };
            let what = format!("{} {fit:?} r{refinement}", kernel.name());
            let (near, far) = (made_per_kept(0.0), made_per_kept(-20000.0));
            assert!(near <= most, "{what}: {near:.2} cubes made per cube kept");
            assert!(
                far <= 1.1 * near,
                "{what}: {far:.2} far from 0, {near:.2} near"
            );
        }
    }
}
