//! Convolution benchmark: prints figures measured side by side in one run.
//!
//! `cargo bench --bench convolve` (set BTVOL_BENCH_N to change the 128^3 size).

use std::time::Instant;

use btvol::*;

mod common;
use common::load_average;

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

fn volume(n: usize) -> SampledVolume {
    // A smooth field with detail everywhere (Marschner-Lobb-like), deterministic.
    SampledVolume::from_fn([n, n, n], WorldTransform::default(), |p| {
        let s = 2.0 / (n - 1) as f64;
        let (x, y, z) = (p[0] * s - 1.0, p[1] * s - 1.0, p[2] * s - 1.0);
        let r = (x * x + y * y).sqrt();
        (1.0 - (std::f64::consts::FRAC_PI_2 * z).sin()
            + 0.25
                * (1.0
                    + (12.0 * std::f64::consts::PI * (std::f64::consts::FRAC_PI_2 * r).cos())
                        .cos()))
            / 2.5
    })
    .unwrap()
}

fn main() {
    let n: usize = std::env::var("BTVOL_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(128);
    let small = 16;
    println!(
        "btvol convolution benchmark ({} rayon threads, load {})",
        rayon::current_num_threads(),
        load_average()
    );
    let big = volume(n);
    let little = volume(small);
    let voxels = |m: usize| ((m - 1) * (m - 1) * (m - 1)) as f64;
    for kernel in [
        Kernel::Gaussian {
            sigma: 1.0,
            radius: 3,
        },
        Kernel::CubicBSpline,
    ] {
        let (filter, tf) =
            time(|| BtFilter::new(kernel.clone(), FilterOptions::LEAST_SQUARES).unwrap());
        let e = filter.error();
        println!(
            "\n{}: filter {}^3 support, least-squares fit {:.3} s, max error {:.2e} rms {:.2e} (peak {:.3})",
            kernel.name(),
            2 * kernel.radius(),
            tf,
            e.max_abs,
            e.rms,
            e.peak
        );
        let opts = |method| ConvolveOptions {
            method,
            ..Default::default()
        };
        let _ = convolve(&little, &filter, &opts(ConvolveMethod::Lattice)).unwrap();
        let (bt, t_lat) = time(|| convolve(&big, &filter, &opts(ConvolveMethod::Lattice)).unwrap());
        // The separable path three times: its first run, and the best (the machine's
        // noise is up to 2x from run to run).
        let seps: Vec<f64> = (0..3)
            .map(|_| time(|| convolve(&big, &filter, &opts(ConvolveMethod::Separable)).unwrap()).1)
            .collect();
        let t_sep = seps.iter().copied().fold(f64::INFINITY, f64::min);
        let (_, t_ref) =
            time(|| convolve(&little, &filter, &opts(ConvolveMethod::Reference)).unwrap());
        let (_, t_lat_small) =
            time(|| convolve(&little, &filter, &opts(ConvolveMethod::Lattice)).unwrap());
        let per = |t: f64, m: usize| t / voxels(m) * 1e9;
        println!(
            "  lattice path   {n}^3: {t_lat:8.3} s  ({:7.1} ns/voxel)",
            per(t_lat, n)
        );
        println!(
            "  separable path {n}^3: {t_sep:8.3} s  ({:7.1} ns/voxel; best of 3, the first {:.3} s)",
            per(t_sep, n),
            seps[0]
        );
        println!(
            "  eq-13 reference {small}^3: {t_ref:7.3} s  ({:7.1} ns/voxel)",
            per(t_ref, small)
        );
        println!(
            "  speed-up per voxel over the reference: lattice {:.0}x, separable {:.0}x (lattice on {small}^3: {:.0}x)",
            per(t_ref, small) / per(t_lat, n),
            per(t_ref, small) / per(t_sep, n),
            t_ref / t_lat_small
        );
        let half = bt.with_precision(Precision::F16).unwrap();
        println!(
            "  memory: f32 {:.1} B/voxel ({:.1} values), f16 {:.1} B/voxel; paper ~120 floats = 480 B/voxel",
            bt.bytes_per_voxel(),
            bt.ordinates().unwrap().len() as f64 / voxels(n),
            half.bytes_per_voxel()
        );
    }

    // The default filter (separable sums: passes, then the stencil) next to the
    // least-squares fit of the same kernel (phase taps, the same support), whole and
    // brick by brick (an on-demand volume's bricks for one level, as a render makes),
    // the best of three runs.
    let iso = 0.5;
    println!(
        "\n{} (the default kernel), {n}^3: the whole lattice, and the bricks of an on-demand volume for iso {iso}:",
        defaults::KERNEL.name()
    );
    let mut whole = [0.0; 2];
    let mut bricks = [0.0; 2];
    for (i, (fit, sums)) in [
        (FitMode::Interpolate, "separable sums"),
        (FitMode::LeastSquares, "phase taps"),
    ]
    .into_iter()
    .enumerate()
    {
        let filter = BtFilter::new(defaults::KERNEL, FilterOptions { fit, refinement: 1 }).unwrap();
        // The best of three runs each (a fresh on-demand volume per run).
        let best = |f: &dyn Fn() -> f64| (0..3).map(|_| f()).fold(f64::INFINITY, f64::min);
        let t_whole = best(&|| time(|| convolve(&big, &filter, &ConvolveOptions::default())).1);
        let lazy = ConvolveOptions {
            storage: Storage::on_demand(),
            ..Default::default()
        };
        let od = convolve(&big, &filter, &lazy).unwrap();
        let t_bricks = best(&|| {
            let od = convolve(&big, &filter, &lazy).unwrap();
            time(|| od.count_active_tets(&[iso]).unwrap()).1
        });
        od.count_active_tets(&[iso]).unwrap();
        let c = od.cache_stats().unwrap();
        println!(
            "  {fit:?} fit ({sums}): whole lattice {t_whole:.3} s; bricks {t_bricks:.3} s ({} of {} bricks, {:.1}% of the cubes made) (load {})",
            c.cached,
            c.bricks,
            100.0 * c.cubes_made as f64 / od.dims().cube_count() as f64,
            load_average()
        );
        (whole[i], bricks[i]) = (t_whole, t_bricks);
    }
    println!(
        "  separable sums / phase taps: whole {:.2}x, bricks {:.2}x",
        whole[0] / whole[1],
        bricks[0] / bricks[1]
    );
}
