//! Surface sampling (`btvol::sampling`): points on the exact surface, uniform by area
//! whatever the mesh, on the BT surface and on the kernel reconstruction's surface.

mod common;

use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::sampling::{sample_isosurface, sample_surface, SampledSurface};
use btvol::{convolve, BtFilter, BtVolume, ConvolveOptions, FilterOptions};
use btvol::{Boundary, Reconstruction, SampledVolume, WorldTransform};

const CENTER: [f64; 3] = common::CENTER;

/// The centre of the test sphere on a 22^3 grid of `spacing` (off the lattice).
fn center(spacing: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| (10.5 + CENTER[k] - 10.0) * spacing[k])
}

/// |x - center| (world x) on a 22^3 grid of the given spacing, convolved with the default kernel.
fn sphere_distance_bt(spacing: [f64; 3]) -> BtVolume {
    let c = center(spacing);
    let t = WorldTransform {
        origin: [0.0; 3],
        spacing,
        ..Default::default()
    };
    let vol = SampledVolume::from_fn([22; 3], t, |p| {
        (0..3)
            .map(|k| (p[k] * spacing[k] - c[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    })
    .unwrap();
    let filter = BtFilter::new(btvol::defaults::KERNEL, FilterOptions::LEAST_SQUARES).unwrap();
    convolve(&vol, &filter, &ConvolveOptions::default()).unwrap()
}

fn mesh(bt: &BtVolume, iso: f64, subdivisions: usize) -> btvol::mesh::Mesh {
    let opts = MeshOptions {
        subdivisions,
        ..MeshOptions::default()
    };
    extract_mesh(bt, iso, &opts).unwrap()
}

/// Chi-square of the samples' counts over `k * k` patches of equal area of a sphere
/// around `c`: `k` bands of equal height times `k` sectors of longitude (Archimedes).
fn chi_square(points: &[[f64; 3]], c: [f64; 3], k: usize) -> f64 {
    let mut counts = vec![0usize; k * k];
    for p in points {
        let d: [f64; 3] = std::array::from_fn(|a| p[a] - c[a]);
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let band = (((d[2] / r + 1.0) * 0.5 * k as f64) as usize).min(k - 1);
        let phi = d[1].atan2(d[0]) + std::f64::consts::PI;
        let sector = ((phi / std::f64::consts::TAU * k as f64) as usize).min(k - 1);
        counts[k * band + sector] += 1;
    }
    let expect = points.len() as f64 / (k * k) as f64;
    counts
        .iter()
        .map(|&c| (c as f64 - expect).powi(2) / expect)
        .sum()
}

/// The 99.9% point of chi-square with `df` degrees of freedom (Wilson-Hilferty, within
/// 0.1% here): a uniform sampler exceeds it once in a thousand seeds.
fn chi_square_999(df: usize) -> f64 {
    let d = df as f64;
    let h = 2.0 / (9.0 * d);
    d * (1.0 - h + 3.0902 * h.sqrt()).powi(3)
}

#[test]
fn samples_are_uniform_by_area_for_any_mesh() {
    // A sphere of radius 1.5 voxels (|x - c|^2, reproduced by the cubic B-spline):
    // its subdivision-1 mesh has 252 triangles, each spanning 1/3 radian, and picking
    // by area on them and projecting puts measurably more points where the triangles
    // lie deep under the surface (chi-square 1421 here over 1024 patches, against a
    // 99.9% point of 1169); refined first, the points are uniform.
    let c = [6.3, 5.7, 6.1];
    let vol = SampledVolume::from_fn([13; 3], WorldTransform::default(), |p| {
        (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>()
    })
    .unwrap();
    let filter = BtFilter::new(btvol::defaults::KERNEL, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    for s in [1, 3] {
        let m = mesh(&bt, 1.5 * 1.5, s);
        let samples = sample_surface(&bt, &m, 1.5 * 1.5, 200_000, 11).unwrap();
        let chi2 = chi_square(&samples.positions, c, 32);
        assert!(
            chi2 < chi_square_999(1023),
            "subdivisions {s}: chi-square {chi2:.1} over 1024 patches of equal area \
             (99.9% point {:.1})",
            chi_square_999(1023)
        );
    }
    // Voxels 2.5x longer in z, whose meshes have long triangles tilted against the
    // surface.
    let spacing = [0.8, 0.8, 2.0];
    let bt = sphere_distance_bt(spacing);
    let m = mesh(&bt, 6.5, 1);
    let samples = sample_surface(&bt, &m, 6.5, 64_000, 11).unwrap();
    let chi2 = chi_square(&samples.positions, center(spacing), 8);
    assert_eq!(samples.unresolved, 0.0);
    assert!(
        chi2 < chi_square_999(63),
        "anisotropic voxels: chi-square {chi2:.1}"
    );
}

/// Points end on the surface to 1e-6 voxel (the first-order distance |f - iso| / |g|),
/// also from a coarse mesh on a rippled surface where Newton alone left points
/// 3e-3 voxel off.
#[test]
fn samples_lie_on_the_exact_surface() {
    let vol = btvol::synthetic::marschner_lobb_volume(41).unwrap();
    let voxel = vol.transform().spacing[0];
    let filter = BtFilter::new(btvol::defaults::KERNEL, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let m = mesh(&bt, 0.5, 1);
    let s = sample_surface(&bt, &m, 0.5, 20_000, 3).unwrap();
    let worst = s
        .positions
        .iter()
        .map(|&p| {
            let (f, g) = bt.value_gradient(p);
            (f - 0.5).abs() / (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() / voxel
        })
        .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-6,
        "a sample is {worst:.2e} voxel off the surface"
    );
    // Ripples finer than a one-subdivision mesh near the corners: said, and gone at 3.
    let fine = sample_surface(&bt, &mesh(&bt, 0.5, 3), 0.5, 2_000, 3).unwrap();
    eprintln!(
        "unresolved: {} at 1 subdivision, {} at 3",
        s.unresolved, fine.unresolved
    );
    assert!(s.unresolved > 0.05 && fine.unresolved < 0.2 * s.unresolved);
    for n in &s.normals {
        assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) - 1.0).abs() < 1e-9);
    }

    // The kernel reconstruction's own surface, seeded from the same mesh.
    let rec = Reconstruction::of_kernel(&vol, &btvol::defaults::KERNEL, Boundary::Clamp)
        .unwrap()
        .unwrap();
    let r =
        sample_isosurface(&bt, &m, 0.5, SampledSurface::Reconstruction(&rec), 5_000, 3).unwrap();
    let s_vox = vol.transform().spacing;
    let worst = r
        .positions
        .iter()
        .map(|&p| {
            let (f, g) = rec.value_gradient_voxel(bt.transform().to_voxel(p));
            let g: [f64; 3] = std::array::from_fn(|k| g[k] / s_vox[k]);
            (f - 0.5).abs() / (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() / voxel
        })
        .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-6,
        "a reconstruction sample is {worst:.2e} voxel off"
    );
    // The two surfaces differ (the BT is a C0 fit of the kernel's), but not by much.
    assert_ne!(r.positions[0], s.positions[0]);
}

#[test]
fn a_reconstruction_of_another_grid_is_an_error() {
    let bt = sphere_distance_bt([1.0; 3]);
    let m = mesh(&bt, 6.5, 1);
    let other = SampledVolume::from_fn([21, 22, 22], WorldTransform::default(), |p| p[0]).unwrap();
    let rec = Reconstruction::of_kernel(&other, &btvol::defaults::KERNEL, Boundary::Clamp)
        .unwrap()
        .unwrap();
    let e =
        sample_isosurface(&bt, &m, 6.5, SampledSurface::Reconstruction(&rec), 10, 1).unwrap_err();
    assert!(
        e.to_string()
            .contains("the reconstruction is of [21, 22, 22] samples"),
        "{e}"
    );
    assert!(sample_isosurface(&bt, &m, 6.5, SampledSurface::Bt, 10, 1).is_ok());
}

#[test]
fn samples_do_not_depend_on_the_thread_count() {
    let bt = sphere_distance_bt([1.0; 3]);
    let m = mesh(&bt, 6.5, 2);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| sample_surface(&bt, &m, 6.5, 3000, 5).unwrap());
    let all = sample_surface(&bt, &m, 6.5, 3000, 5).unwrap();
    assert_eq!(one, all);
    assert_ne!(all, sample_surface(&bt, &m, 6.5, 3000, 6).unwrap());
}
