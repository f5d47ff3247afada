//! Tests of the mathematical core: kappa, Bezier tetrahedra, fitting, convolution.

mod common;

use btvol::bezier::{self, Coeffs};
use btvol::lattice::{barycentric, from_barycentric, kuhn_tet, LatticeDims, KUHN_PERMS};
use btvol::*;
use common::*;

fn random_bt(cubes: [usize; 3], seed: u64) -> BtVolume {
    let n = LatticeDims { cubes }.len();
    let mut rng = Rng(seed);
    let ord = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    BtVolume::from_lattice(cubes, 1, ord, WorldTransform::default(), Precision::F32).unwrap()
}

fn eval_in(bt: &BtVolume, c: [usize; 3], h: usize, f: [f64; 3]) -> f64 {
    bezier::eval(&bt.tet_coefficients(c, h), barycentric(f, h))
}

#[test]
fn every_point_falls_in_exactly_one_tet() {
    let mut rng = Rng(1);
    for _ in 0..20000 {
        let f = [rng.f64(), rng.f64(), rng.f64()];
        let h = kuhn_tet(f);
        let inside: Vec<usize> = (0..6)
            .filter(|&t| barycentric(f, t).iter().all(|&l| l >= 0.0))
            .collect();
        assert_eq!(inside, vec![h], "point {f:?}");
        let l = barycentric(f, h);
        assert!((l.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        let p = from_barycentric(l, h);
        for d in 0..3 {
            assert!((p[d] - f[d]).abs() < 1e-14);
        }
    }
}

#[test]
fn ties_are_consistent_and_on_both_tets() {
    let mut rng = Rng(2);
    let bt = random_bt([2, 2, 2], 3);
    for _ in 0..2000 {
        let a = rng.f64();
        let b = rng.f64();
        for f in [[a, a, b], [a, b, a], [b, a, a], [a, a, a]] {
            let h = kuhn_tet(f);
            assert_eq!(h, kuhn_tet(f));
            assert!(barycentric(f, h).iter().all(|&l| l >= 0.0));
            // Every tet containing the point gives the same value.
            let v = eval_in(&bt, [0, 0, 0], h, f);
            for t in 0..6 {
                if barycentric(f, t).iter().all(|&l| l >= -1e-15) {
                    assert!((eval_in(&bt, [0, 0, 0], t, f) - v).abs() < 1e-12);
                }
            }
        }
    }
}

#[test]
fn c0_across_every_face_type() {
    let bt = random_bt([3, 3, 3], 7);
    let range = 2.0;
    let mut rng = Rng(9);
    let mut worst = 0.0f64;
    for _ in 0..5000 {
        // Interior faces: f_i = f_j for each axis pair, both adjacent tets.
        let mut f = [rng.f64(), rng.f64(), rng.f64()];
        let (i, j) = [(0, 1), (0, 2), (1, 2)][(rng.next_u64() % 3) as usize];
        f[j] = f[i];
        let c = [1, 1, 1];
        let vals: Vec<f64> = (0..6)
            .filter(|&t| barycentric(f, t).iter().all(|&l| l >= 0.0))
            .map(|t| eval_in(&bt, c, t, f))
            .collect();
        assert!(vals.len() >= 2);
        for v in &vals {
            worst = worst.max((v - vals[0]).abs());
        }
        // Cube faces: x_d = 1 in cube c equals x_d = 0 in cube c + e_d.
        let d = (rng.next_u64() % 3) as usize;
        let mut g = [rng.f64(), rng.f64(), rng.f64()];
        g[d] = 1.0;
        let mut g2 = g;
        g2[d] = 0.0;
        let mut c2 = c;
        c2[d] += 1;
        for t in 0..6 {
            if !barycentric(g, t).iter().all(|&l| l >= 0.0) {
                continue;
            }
            for t2 in 0..6 {
                if barycentric(g2, t2).iter().all(|&l| l >= 0.0) {
                    worst = worst.max((eval_in(&bt, c, t, g) - eval_in(&bt, c2, t2, g2)).abs());
                }
            }
        }
    }
    assert!(worst < 1e-6 * range, "C0 jump {worst}");
}

#[test]
fn gradient_matches_finite_differences() {
    let bt = random_bt([3, 3, 3], 11);
    let mut rng = Rng(12);
    for _ in 0..2000 {
        let p = [
            rng.range(0.1, 2.9),
            rng.range(0.1, 2.9),
            rng.range(0.1, 2.9),
        ];
        let (c, h, f) = bt.dims().locate(p);
        let b = bt.tet_coefficients(c, h);
        let (_, g) = bezier::eval_with_gradient(&b, h, barycentric(f, h));
        let e = 1e-6;
        for d in 0..3 {
            let mut fp = f;
            let mut fm = f;
            fp[d] += e;
            fm[d] -= e;
            // Stay inside the same polynomial piece: evaluate the same tet's polynomial.
            let num = (bezier::eval(&b, barycentric(fp, h)) - bezier::eval(&b, barycentric(fm, h)))
                / (2.0 * e);
            assert!(
                (num - g[d]).abs() < 1e-6 * (1.0 + g[d].abs()),
                "d={d} {num} vs {}",
                g[d]
            );
        }
    }
}

#[test]
fn segment_restriction_matches_direct_evaluation() {
    let mut rng = Rng(13);
    for _ in 0..200 {
        let b: Coeffs = std::array::from_fn(|_| rng.range(-1.0, 1.0));
        let h = (rng.next_u64() % 6) as usize;
        let mk = |rng: &mut Rng| {
            let mut l = [rng.f64(), rng.f64(), rng.f64(), rng.f64()];
            let s: f64 = l.iter().sum();
            l.iter_mut().for_each(|x| *x /= s);
            l
        };
        let (la, lb) = (mk(&mut rng), mk(&mut rng));
        let c = bezier::restrict_to_segment(&b, la, lb);
        for k in 0..100 {
            let t = k as f64 / 99.0;
            let l: [f64; 4] = std::array::from_fn(|a| la[a] * (1.0 - t) + lb[a] * t);
            let u = 1.0 - t;
            let cubic = c[0] * u * u * u
                + 3.0 * c[1] * u * u * t
                + 3.0 * c[2] * u * t * t
                + c[3] * t * t * t;
            assert!((cubic - bezier::eval(&b, l)).abs() < 1e-12);
        }
        let _ = KUHN_PERMS[h];
    }
}

fn cubic_poly(p: [f64; 3]) -> f64 {
    let [x, y, z] = p;
    0.3 + 0.5 * x - 0.2 * y + 0.1 * z + 0.07 * x * y - 0.04 * y * z + 0.02 * x * x - 0.03 * z * z
        + 0.011 * x * y * z
        - 0.004 * x * x * x
        + 0.003 * y * y * z
        + 0.002 * z * z * z
}

fn max_error_on(
    bt: &BtVolume,
    g: &dyn Fn([f64; 3]) -> f64,
    lo: [f64; 3],
    hi: [f64; 3],
    seed: u64,
) -> f64 {
    let mut rng = Rng(seed);
    let mut worst = 0.0f64;
    for _ in 0..20000 {
        let p = [
            rng.range(lo[0], hi[0]),
            rng.range(lo[1], hi[1]),
            rng.range(lo[2], hi[2]),
        ];
        worst = worst.max((bt.value(p) - g(p)).abs());
    }
    worst
}

#[test]
fn least_squares_fit_of_a_cubic_is_exact() {
    let grid = Grid {
        transform: WorldTransform {
            origin: [-2.0, -1.0, 0.5],
            spacing: [0.5, 0.75, 1.0],
            ..Default::default()
        },
        voxels: [5, 4, 3],
    };
    for mode in [FitMode::LeastSquares, FitMode::Interpolate] {
        let bt = fit(
            &cubic_poly,
            &grid,
            &FitOptions {
                mode,
                ..Default::default()
            },
        )
        .unwrap();
        let (lo, hi) = bt.world_bounds();
        let range = bt.value_range()[1] - bt.value_range()[0];
        let err = max_error_on(&bt, &cubic_poly, lo, hi, 5);
        assert!(
            err < 1e-5 * range as f64,
            "{mode:?}: max error {err}, range {range}"
        );
    }
}

#[test]
fn least_squares_beats_interpolation_in_l2() {
    // For a non-polynomial function the L2 fit has no larger RMS error than interpolation.
    let g = |p: [f64; 3]| (1.3 * p[0]).sin() * (0.7 * p[1]).cos() + (0.9 * p[2]).sin();
    let grid = Grid {
        transform: WorldTransform::default(),
        voxels: [4, 4, 4],
    };
    let rms = |bt: &BtVolume| {
        let mut rng = Rng(3);
        let n = 40000;
        let s: f64 = (0..n)
            .map(|_| {
                let p = [
                    rng.range(0.0, 4.0),
                    rng.range(0.0, 4.0),
                    rng.range(0.0, 4.0),
                ];
                (bt.value(p) - g(p)).powi(2)
            })
            .sum();
        (s / n as f64).sqrt()
    };
    let ls = fit(&g, &grid, &FitOptions::default()).unwrap();
    let ip = fit(
        &g,
        &grid,
        &FitOptions {
            mode: FitMode::Interpolate,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        rms(&ls) <= rms(&ip) * 1.02,
        "ls {} ip {}",
        rms(&ls),
        rms(&ip)
    );
}

#[test]
fn fit_error_falls_at_a_cubic_rate() {
    let g = |p: [f64; 3]| (0.9 * p[0]).sin() * (0.8 * p[1] + 0.3).cos() * (0.5 * p[2]).exp();
    let grid = Grid {
        transform: WorldTransform::default(),
        voxels: [3, 3, 3],
    };
    let mut errs = vec![];
    for r in 1..=3 {
        let bt = fit(
            &g,
            &grid,
            &FitOptions {
                refinement: r,
                ..Default::default()
            },
        )
        .unwrap();
        errs.push(max_error_on(&bt, &g, [0.0; 3], [3.0; 3], 8));
    }
    assert!(errs[0] / errs[1] >= 8.0, "refinement 1->2: {errs:?}");
    assert!(errs[2] < errs[1], "refinement 2->3: {errs:?}");
}

#[test]
fn tent_convolution_reproduces_trilinear_interpolation() {
    let vol = random_volume([6, 5, 4], 21);
    for fitm in [FitMode::LeastSquares, FitMode::Interpolate] {
        let filter = BtFilter::new(
            Kernel::Tent,
            FilterOptions {
                fit: fitm,
                refinement: 1,
            },
        )
        .unwrap();
        for method in [ConvolveMethod::Lattice, ConvolveMethod::Separable] {
            let bt = convolve(
                &vol,
                &filter,
                &ConvolveOptions {
                    method,
                    ..Default::default()
                },
            )
            .unwrap();
            let mut rng = Rng(4);
            for _ in 0..5000 {
                let p = [
                    rng.range(0.0, 5.0),
                    rng.range(0.0, 4.0),
                    rng.range(0.0, 3.0),
                ];
                let want = exact_reconstruction(&vol, &Kernel::Tent, p, Boundary::Clamp);
                assert!(
                    (bt.value(p) - want).abs() < 1e-6,
                    "{fitm:?} {method:?} at {p:?}"
                );
            }
        }
    }
}

#[test]
fn prefiltered_bspline_interpolates_the_samples() {
    let vol = random_volume([9, 8, 7], 31);
    for boundary in [Boundary::Clamp, Boundary::Mirror, Boundary::Zero] {
        // Interpolation makes the filter exact at the lattice vertices, so the BT Volume
        // passes through the samples; a least-squares filter only approximates them.
        for fitm in [FitMode::Interpolate] {
            let filter = BtFilter::new(
                Kernel::PrefilteredBSpline,
                FilterOptions {
                    fit: fitm,
                    refinement: 1,
                },
            )
            .unwrap();
            let bt = convolve(
                &vol,
                &filter,
                &ConvolveOptions {
                    boundary,
                    ..Default::default()
                },
            )
            .unwrap();
            let [nx, ny, nz] = vol.dims();
            let mut worst = 0.0f64;
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        let v = vol.data()[[z, y, x]] as f64;
                        worst = worst.max((bt.value([x as f64, y as f64, z as f64]) - v).abs());
                    }
                }
            }
            assert!(worst < 1e-3 * 2.0, "{boundary:?} {fitm:?}: {worst}");
        }
    }
}

fn all_kernels() -> Vec<Kernel> {
    vec![
        Kernel::Box,
        Kernel::Tent,
        Kernel::CubicBSpline,
        Kernel::PrefilteredBSpline,
        Kernel::CatmullRom,
        Kernel::MitchellNetravali {
            b: 1.0 / 3.0,
            c: 1.0 / 3.0,
        },
        Kernel::Gaussian {
            sigma: 0.8,
            radius: 3,
        },
        Kernel::Lanczos { a: 2 },
        Kernel::Custom {
            name: "bump".into(),
            f: std::sync::Arc::new(|p: [f64; 3]| {
                let r2 = (p[0] * p[0] + 0.5 * p[1] * p[1] + p[2] * p[2] + 0.3 * p[0] * p[2]) / 4.0;
                (1.0 - r2).max(0.0).powi(2)
            }),
            radius: 2,
        },
    ]
}

fn max_rel_diff(a: &BtVolume, b: &BtVolume) -> f64 {
    let (x, y) = (
        a.ordinates().unwrap().to_f32(),
        b.ordinates().unwrap().to_f32(),
    );
    assert_eq!(x.len(), y.len());
    let scale = y.iter().fold(0f32, |m, v| m.max(v.abs())) as f64;
    x.iter()
        .zip(&y)
        .map(|(p, q)| (p - q).abs() as f64)
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn fast_paths_equal_the_equation_13_reference() {
    let vol = random_volume([12, 12, 12], 41);
    for kernel in all_kernels() {
        for fitm in [FitMode::LeastSquares, FitMode::Interpolate] {
            let filter = BtFilter::new(
                kernel.clone(),
                FilterOptions {
                    fit: fitm,
                    refinement: 1,
                },
            )
            .unwrap();
            for boundary in [Boundary::Clamp, Boundary::Mirror, Boundary::Zero] {
                let run = |method| {
                    convolve(
                        &vol,
                        &filter,
                        &ConvolveOptions {
                            method,
                            boundary,
                            ..Default::default()
                        },
                    )
                    .unwrap()
                };
                let reference = run(ConvolveMethod::Reference);
                let d = max_rel_diff(&run(ConvolveMethod::Lattice), &reference);
                assert!(
                    d < 1e-5,
                    "lattice vs reference, {kernel:?} {fitm:?} {boundary:?}: {d}"
                );
                if kernel.is_separable() && fitm == FitMode::Interpolate {
                    let d = max_rel_diff(&run(ConvolveMethod::Separable), &reference);
                    assert!(
                        d < 1e-5,
                        "separable vs reference, {kernel:?} {boundary:?}: {d}"
                    );
                }
            }
        }
    }
}

/// The cube ranges the convolution keeps (folded while it makes the lattice, slab by
/// slab) are those of its ordinates, for both sums (separable and phase taps) and grids
/// whose cube layers fill their last slab exactly, by one, or by less.
#[test]
fn convolved_cube_ranges_are_those_of_their_ordinates() {
    let filters = [
        (Kernel::PrefilteredBSpline, FitMode::Interpolate, 1),
        (Kernel::CatmullRom, FitMode::LeastSquares, 1),
        (Kernel::CatmullRom, FitMode::LeastSquares, 2),
    ];
    for (i, dims) in [[6, 5, 17], [5, 7, 18], [4, 3, 33], [17, 4, 3]]
        .into_iter()
        .enumerate()
    {
        let vol = random_volume(dims, 90 + i as u64);
        for (kernel, fit, refinement) in filters.clone() {
            let filter = BtFilter::new(kernel.clone(), FilterOptions { fit, refinement }).unwrap();
            let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
            let ordinates = bt.ordinates().unwrap().to_f32();
            let again = BtVolume::from_lattice(
                bt.dims().cubes,
                refinement,
                ordinates,
                WorldTransform::default(),
                Precision::F32,
            )
            .unwrap();
            let what = format!("{kernel:?} {fit:?} r{refinement} on {dims:?}");
            assert_eq!(bt.cube_ranges(), again.cube_ranges(), "{what}");
            assert_eq!(bt.macro_ranges(), again.macro_ranges(), "{what}");
            assert_eq!(bt.value_range(), again.value_range(), "{what}");
        }
    }
}

/// Samples near the f32 limit whose sums overflow give an error that says so, by
/// either sum, not infinite ordinates or a panic.
#[test]
fn convolution_past_the_f32_range_is_an_error() {
    let v: Vec<f32> = (0..6 * 6 * 6)
        .map(|i| {
            if (i + i / 6 + i / 36) % 2 == 0 {
                3e38
            } else {
                -3e38
            }
        })
        .collect();
    let vol = SampledVolume::from_slice(&v, [6, 6, 6], WorldTransform::default()).unwrap();
    for (kernel, fit) in [
        (Kernel::CatmullRom, FitMode::LeastSquares),
        (Kernel::CatmullRom, FitMode::Interpolate),
        (Kernel::PrefilteredBSpline, FitMode::Interpolate),
    ] {
        let filter = BtFilter::new(kernel.clone(), FilterOptions { fit, refinement: 1 }).unwrap();
        let err = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap_err();
        assert!(
            err.to_string().contains("not finite"),
            "{kernel:?} {fit:?}: {err}"
        );
    }
}

#[test]
fn refined_filters_convolve_consistently() {
    let vol = random_volume([7, 6, 5], 43);
    let filter = BtFilter::new(
        Kernel::CatmullRom,
        FilterOptions {
            fit: FitMode::Interpolate,
            refinement: 2,
        },
    )
    .unwrap();
    let run = |method| {
        convolve(
            &vol,
            &filter,
            &ConvolveOptions {
                method,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let reference = run(ConvolveMethod::Reference);
    assert!(max_rel_diff(&run(ConvolveMethod::Lattice), &reference) < 1e-5);
    assert!(max_rel_diff(&run(ConvolveMethod::Separable), &reference) < 1e-5);
}

#[test]
fn marschner_lobb_matches_the_exact_reconstruction() {
    let vol = marschner_lobb_volume(41);
    let range = 1.0;
    for (kernel, r) in [(Kernel::CubicBSpline, 1), (Kernel::CatmullRom, 2)] {
        for fitm in [FitMode::LeastSquares, FitMode::Interpolate] {
            let filter = BtFilter::new(
                kernel.clone(),
                FilterOptions {
                    fit: fitm,
                    refinement: r,
                },
            )
            .unwrap();
            let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
            let mut rng = Rng(77);
            let n = 20000;
            let s: f64 = (0..n)
                .map(|_| {
                    let p = [
                        rng.range(2.0, 38.0),
                        rng.range(2.0, 38.0),
                        rng.range(2.0, 38.0),
                    ];
                    (bt.value(p) - exact_reconstruction(&vol, &kernel, p, Boundary::Clamp)).powi(2)
                })
                .sum();
            let rms = (s / n as f64).sqrt();
            assert!(rms < 1e-3 * range, "{kernel:?} {fitm:?} r={r}: rms {rms}");
        }
    }
}

#[test]
fn f16_storage_round_trips() {
    let vol = marschner_lobb_volume(21);
    let filter = BtFilter::new(Kernel::CubicBSpline, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let half = bt.with_precision(Precision::F16).unwrap();
    assert!(half.memory_bytes() < bt.memory_bytes() * 6 / 10);
    let range = (bt.value_range()[1] - bt.value_range()[0]) as f64;
    let d = bt
        .ordinates()
        .unwrap()
        .to_f32()
        .iter()
        .zip(half.ordinates().unwrap().to_f32())
        .map(|(a, b)| (a - b).abs() as f64)
        .fold(0.0, f64::max);
    assert!(d < 1e-3 * range, "f16 error {d}, range {range}");
}

#[test]
fn kernel_errors_are_reported_and_small_for_smooth_kernels() {
    for kernel in [
        Kernel::CubicBSpline,
        Kernel::Gaussian {
            sigma: 0.7,
            radius: 3,
        },
    ] {
        for fitm in [FitMode::LeastSquares, FitMode::Interpolate] {
            let f = BtFilter::new(
                kernel.clone(),
                FilterOptions {
                    fit: fitm,
                    refinement: 1,
                },
            )
            .unwrap();
            let e = f.error();
            assert!(
                e.peak > 0.1 && e.max_abs < 0.05 * e.peak && e.rms < 0.005 * e.peak,
                "{kernel:?} {fitm:?}: {e:?}"
            );
            let f2 = BtFilter::new(
                kernel.clone(),
                FilterOptions {
                    fit: fitm,
                    refinement: 2,
                },
            )
            .unwrap();
            assert!(
                f2.error().rms < e.rms / 4.0,
                "{kernel:?} {fitm:?}: r=2 {:?} vs r=1 {e:?}",
                f2.error()
            );
        }
    }
}

#[test]
fn bad_inputs_are_errors() {
    let t = WorldTransform::default();
    assert!(SampledVolume::from_slice(&[1.0f32, f32::NAN], [2, 1, 1], t).is_err());
    assert!(SampledVolume::from_slice::<f32>(&[], [0, 1, 1], t).is_err());
    assert!(SampledVolume::from_slice(&[1u8; 3], [2, 1, 1], t).is_err());
    assert!(SampledVolume::from_slice(
        &[1u8; 2],
        [2, 1, 1],
        WorldTransform {
            spacing: [0.0, 1.0, 1.0],
            ..t
        }
    )
    .is_err());
    assert!(BtFilter::new(
        Kernel::Gaussian {
            sigma: -1.0,
            radius: 2
        },
        FilterOptions::LEAST_SQUARES
    )
    .is_err());
    assert!(BtFilter::new(Kernel::Lanczos { a: 0 }, FilterOptions::LEAST_SQUARES).is_err());
    assert!(BtFilter::new(Kernel::Lanczos { a: 1000 }, FilterOptions::LEAST_SQUARES).is_err());
    let flat = SampledVolume::from_slice(&[1u8; 4], [4, 1, 1], t).unwrap();
    let f = BtFilter::new(Kernel::Tent, FilterOptions::LEAST_SQUARES).unwrap();
    assert!(convolve(&flat, &f, &ConvolveOptions::default()).is_err());
    let huge = [1usize << 40, 1 << 40, 1 << 40];
    assert!(matches!(
        BtVolume::from_lattice(huge, 1, vec![], t, Precision::F32),
        Err(Error::TooLarge(_))
    ));
}
