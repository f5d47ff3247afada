//! Shading normals: continuous across every kind of tetrahedron face with the default
//! (the kernel reconstruction's gradient), seams with the BT field's own gradient; the
//! renderer and the mesher use them; meshes of noisy data turn less.

mod common;

use btvol::convolve::SMOOTH_SHADING_KERNEL;
use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
use btvol::*;
use common::*;

/// Iso level of the noisy ball.
const ISO: f64 = 3.0;

/// A 10^3 volume of a ball (distance from its centre) with random noise on every
/// sample, like scanner data.
fn noisy_volume(seed: u64) -> SampledVolume {
    let mut rng = Rng(seed);
    let noise: Vec<f64> = (0..1000).map(|_| rng.range(-0.3, 0.3)).collect();
    SampledVolume::from_fn([10, 10, 10], WorldTransform::default(), |p| {
        let i = p[0].round() as usize + 10 * (p[1].round() as usize + 10 * p[2].round() as usize);
        let d: f64 = [4.6, 4.4, 4.5]
            .iter()
            .zip(p)
            .map(|(c, x)| (x - c) * (x - c))
            .sum();
        d.sqrt() + noise[i.min(999)]
    })
    .unwrap()
}

/// `vol` convolved with `kernel`, shading normals from the kernel itself.
fn convolved(vol: &SampledVolume, kernel: Kernel, fit: FitMode) -> BtVolume {
    convolved_with(vol, kernel, fit, ShadingFilter::Kernel)
}

fn convolved_with(
    vol: &SampledVolume,
    kernel: Kernel,
    fit: FitMode,
    shading: ShadingFilter,
) -> BtVolume {
    let filter = BtFilter::new(kernel, FilterOptions { fit, refinement: 1 }).unwrap();
    let opts = ConvolveOptions {
        shading,
        ..ConvolveOptions::default()
    };
    convolve(vol, &filter, &opts).unwrap()
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (n(a) * n(b));
    c.clamp(-1.0, 1.0).acos()
}

/// The largest angle between the shading normals on the two sides of random points of
/// the six kinds of face (3 Kuhn planes inside a cube, 3 cube faces).
fn worst_seam(bt: &BtVolume, normals: Normals, seed: u64) -> f64 {
    let mut rng = Rng(seed);
    let mut worst = 0.0f64;
    for face in 0..6 {
        for _ in 0..300 {
            let mut p = [
                rng.range(2.0, 7.0),
                rng.range(2.0, 7.0),
                rng.range(2.0, 7.0),
            ];
            // The plane's unit normal, and p moved onto it.
            let n = match face {
                0..=2 => {
                    p[face] = p[face].round();
                    let mut n = [0.0; 3];
                    n[face] = 1.0;
                    n
                }
                _ => {
                    // f_i = f_j inside the cube: x_i - x_j = floor(x_i) - floor(x_j).
                    let (i, j) = [(0, 1), (0, 2), (1, 2)][face - 3];
                    p[i] = p[i].floor() + (p[j] - p[j].floor());
                    let mut n = [0.0; 3];
                    n[i] = std::f64::consts::FRAC_1_SQRT_2;
                    n[j] = -std::f64::consts::FRAC_1_SQRT_2;
                    n
                }
            };
            let side = |s: f64| {
                let q: [f64; 3] = std::array::from_fn(|k| p[k] + s * 1e-7 * n[k]);
                let (_, g) = bt.value_gradient(q);
                bt.shading_gradient(q, g, normals)
            };
            worst = worst.max(angle(side(1.0), side(-1.0)));
        }
    }
    worst
}

#[test]
fn shading_normals_are_continuous_across_every_face_type() {
    let vol = noisy_volume(7);
    // The truncated Gaussian is C1 but at its support's edge, where its slope is
    // g(R) R / sigma^2 (relative): the bound says so.
    for (kernel, fit, bound) in [
        (Kernel::CatmullRom, FitMode::LeastSquares, 1e-5),
        (Kernel::PrefilteredBSpline, FitMode::Interpolate, 1e-5),
        (Kernel::CubicBSpline, FitMode::LeastSquares, 1e-5),
        (
            Kernel::MitchellNetravali {
                b: 1.0 / 3.0,
                c: 1.0 / 3.0,
            },
            FitMode::LeastSquares,
            1e-5,
        ),
        (Kernel::Lanczos { a: 3 }, FitMode::Interpolate, 1e-5),
        (
            Kernel::Gaussian {
                sigma: 0.7,
                radius: 3,
            },
            FitMode::Interpolate,
            1e-2,
        ),
    ] {
        let name = kernel.name();
        let bt = convolved(&vol, kernel, fit);
        assert!(bt.reconstruction().is_some(), "{name}");
        let smooth = worst_seam(&bt, Normals::Reconstruction, 1);
        let seams = worst_seam(&bt, Normals::Bt, 1);
        eprintln!("{name}: worst angle across a face {smooth:.2e} rad (BT gradient: {seams:.2e})");
        assert!(
            smooth < bound,
            "{name}: normals jump by {smooth} rad across a face"
        );
        // The BT gradient's seams are real, so the measure can fail.
        assert!(seams > 10.0 * smooth, "{name}: BT seams only {seams}");
    }
}

#[test]
fn the_default_smooth_filter_is_continuous_and_smoother_than_the_kernel() {
    assert_eq!(ConvolveOptions::default().shading, defaults::SHADING);
    let vol = noisy_volume(9);
    let smooth = convolved_with(&vol, defaults::KERNEL, defaults::FIT, ShadingFilter::Smooth);
    let kernel = convolved(&vol, defaults::KERNEL, defaults::FIT);
    let rec = smooth.reconstruction().unwrap();
    assert_eq!(rec.kernel().name(), SMOOTH_SHADING_KERNEL.name());
    let seam = worst_seam(&smooth, Normals::Reconstruction, 2);
    assert!(seam < 1e-2, "smooth normals jump by {seam}");
    let opts = |normals| MeshOptions {
        subdivisions: 2,
        normals,
        ..MeshOptions::default()
    };
    let a = extract_mesh(&smooth, ISO, &opts(Normals::Reconstruction)).unwrap();
    let b = extract_mesh(&kernel, ISO, &opts(Normals::Reconstruction)).unwrap();
    assert_eq!(
        a.positions, b.positions,
        "the shading filter does not move the surface"
    );
    let (ta, tb) = (a.normal_turning_rate(), b.normal_turning_rate());
    eprintln!("turning rate: smooth {ta:.4}, kernel {tb:.4}");
    assert!(ta < 0.9 * tb, "smooth normals turn {ta}, the kernel's {tb}");
}

#[test]
fn volumes_without_a_reconstruction_shade_with_the_bt_gradient() {
    let bt = sphere_bt();
    assert!(bt.reconstruction().is_none());
    let p = [12.0, 9.0, 11.0];
    let (_, g) = bt.value_gradient(p);
    assert_eq!(bt.shading_gradient(p, g, Normals::Reconstruction), g);
    // The box has no gradient to shade with; a loaded .btv keeps no samples.
    let vol = noisy_volume(3);
    assert!(convolved(&vol, Kernel::Box, FitMode::LeastSquares)
        .reconstruction()
        .is_none());
}

#[test]
fn mesh_normals_are_the_reconstruction_gradient_and_turn_less() {
    let vol = noisy_volume(11);
    let bt = convolved(&vol, Kernel::CatmullRom, FitMode::LeastSquares);
    let iso = ISO;
    let smooth = extract_mesh(&bt, iso, &MeshOptions::default()).unwrap();
    let seamed = extract_mesh(
        &bt,
        iso,
        &MeshOptions {
            normals: Normals::Bt,
            ..MeshOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        smooth.positions, seamed.positions,
        "normals do not move vertices"
    );
    assert!(smooth.triangles.len() > 500);
    let rec = bt.reconstruction().unwrap();
    for (p, n) in smooth.positions.iter().zip(&smooth.normals) {
        let (_, g) = rec.value_gradient_voxel(*p);
        assert!(angle(*n, g) < 1e-6, "vertex {p:?}");
    }
    let (a, b) = (smooth.normal_turning_rate(), seamed.normal_turning_rate());
    eprintln!("turning rate: reconstruction normals {a:.4}, BT normals {b:.4} rad per voxel");
    assert!(
        a < 0.97 * b,
        "reconstruction normals turn {a}, BT normals {b}"
    );
}

#[test]
fn turning_rate_of_a_sphere_is_its_curvature() {
    // Exact normals of a sphere of radius r turn by 1/r per unit length.
    let bt = sphere_bt();
    let m = extract_mesh(&bt, 36.0, &MeshOptions::default()).unwrap();
    let t = m.normal_turning_rate();
    assert!((t - 1.0 / 6.0).abs() < 0.01, "turning rate {t}, want 1/6");
}

#[test]
fn the_renderer_shades_with_the_chosen_normals() {
    let vol = noisy_volume(5);
    let bt = convolved(&vol, Kernel::CatmullRom, FitMode::LeastSquares);
    let (lo, hi) = bt.world_bounds();
    let cam = Camera::framing(lo, hi, [1.0, 0.6, -0.8], [0.0, 0.0, 1.0], false, 96, 80);
    let levels = [IsoLevel::opaque(ISO, [0.9, 0.8, 0.6])];
    let smooth = render_cpu(&bt, &cam, &levels, &RenderOptions::default()).unwrap();
    let seamed = render_cpu(
        &bt,
        &cam,
        &levels,
        &RenderOptions {
            normals: Normals::Bt,
            ..RenderOptions::default()
        },
    )
    .unwrap();
    assert!(
        smooth.hit_count() > 300,
        "{} pixels hit",
        smooth.hit_count()
    );
    assert_eq!(
        smooth.depth, seamed.depth,
        "normals do not move the surface"
    );
    let differ = smooth
        .rgba
        .chunks(4)
        .zip(seamed.rgba.chunks(4))
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differ > smooth.hit_count() / 2,
        "only {differ} pixels differ"
    );
}
