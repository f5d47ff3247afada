//! CPU rendering benchmark: prints frame times measured side by side in one run.
//!
//! `cargo bench --bench render` (BTVOL_BENCH_SIZE=WxH to change 1600x1200,
//! BTVOL_BENCH_RUNS=N for the frames averaged, default 3). Each scene is timed with
//! the default shading normals (the smooth filter of the samples) and with the BT
//! gradient's, which costs nothing beyond the trace. Then, per scene and level set,
//! where a frame's time goes: the cost per ray, the work per ray (macrocells, cubes,
//! segments, root finder calls) and the time of the trace stopped after the macrocell
//! walk, after the cube walks, and whole, next to the full render (shading and
//! pixels), all measured in the same run.

mod common;

use btvol::render::trace::{PreparedTrace, TraceCounts, TraceDepth};
use btvol::render::{render_cpu, IsoLevel, Normals, RenderOptions};
use rayon::prelude::*;

use common::{load_average, runs, scenes, secs, size_from_env, Scene};

fn main() {
    let (w, h) = size_from_env("BTVOL_BENCH_SIZE").unwrap_or((1600, 1200));
    let threads = rayon::current_num_threads();
    println!(
        "btvol CPU render benchmark, {w}x{h}, {threads} rayon threads, load {}",
        load_average()
    );
    let runs = runs(3);
    let scenes = scenes(w, h);
    for (s, normals) in scenes
        .iter()
        .flat_map(|s| [(s, Normals::Reconstruction), (s, Normals::Bt)])
    {
        let opts = RenderOptions {
            normals,
            ..RenderOptions::default()
        };
        let frame = |levels: &[IsoLevel]| {
            let (img, t) = secs(|| render_cpu(&s.bt, &s.camera, levels, &opts).unwrap());
            (t, img.hit_count())
        };
        frame(&s.one); // warm-up
        let t1: f64 = (0..runs).map(|_| frame(&s.one).0).sum::<f64>() / runs as f64;
        let t3: f64 = (0..runs).map(|_| frame(&s.three).0).sum::<f64>() / runs as f64;
        // Changing the iso level needs no precomputation: the next frame is the cost.
        let (tc, hits) = frame(&s.changed);
        println!(
            "{:22} {:<6} 1 level: {:6.1} ms ({:5.2} fps)   3 levels: {:6.1} ms ({:5.2} fps)   iso change -> new image: {:6.1} ms ({hits} surface pixels); paper: 5-8 fps (64^3, GeForce 8800 GTS)",
            s.name,
            if normals == Normals::Bt { "BT" } else { "smooth" },
            t1 * 1e3,
            1.0 / t1,
            t3 * 1e3,
            1.0 / t3,
            tc * 1e3
        );
    }
    println!(
        "\nwhere the time goes (BT normals; load {}):",
        load_average()
    );
    for s in &scenes {
        for (what, levels) in [("1 level", &s.one), ("3 levels", &s.three)] {
            breakdown(s, what, levels, threads, runs);
        }
    }
}

/// Traces every pixel's centre ray as the renderer does (in the same order, stopping
/// once opaque): stopped at `depth`, or whole and tallied when `counts`. The seconds,
/// and the tallies (empty unless `counts`).
fn trace_frame(
    s: &Scene,
    levels: &[IsoLevel],
    depth: TraceDepth,
    counts: bool,
) -> (f64, TraceCounts) {
    let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
    let rays = s.camera.rays();
    let (w, h) = (s.camera.width as usize, s.camera.height as usize);
    let (k, t) = secs(|| {
        let prepared = PreparedTrace::new(&s.bt, &isos).unwrap();
        // Bands of 16 rows in parallel, tiles of 16 columns in each, as the renderer.
        (0..h.div_ceil(16))
            .into_par_iter()
            .map(|band| {
                let mut k = TraceCounts::default();
                for x0 in (0..w).step_by(16) {
                    for y in band * 16..(band * 16 + 16).min(h) {
                        for x in x0..(x0 + 16).min(w) {
                            let ray = rays.ray(x as f64 + 0.5, y as f64 + 0.5);
                            let mut alpha = 0.0;
                            let on_hit = |hit: &btvol::render::Hit| {
                                alpha += (1.0 - alpha) * levels[hit.level].opacity as f64;
                                alpha < 0.9999
                            };
                            if counts {
                                prepared.trace_counted(&ray, 0.0, f64::INFINITY, &mut k, on_hit);
                            } else {
                                prepared.trace_to_depth(&ray, 0.0, f64::INFINITY, depth, on_hit);
                            }
                        }
                    }
                }
                k
            })
            .reduce(TraceCounts::default, |mut a, b| {
                a.add(&b);
                a
            })
    });
    (t, k)
}

/// Prints the cost per ray, the work per ray and the time shares of one scene.
fn breakdown(s: &Scene, what: &str, levels: &[IsoLevel], threads: usize, runs: usize) {
    let opts = RenderOptions {
        normals: Normals::Bt,
        ..RenderOptions::default()
    };
    // The variants alternate, so that a change in the machine's speed touches all.
    let mut t = [f64::INFINITY; 4];
    for _ in 0..runs {
        t[0] = t[0].min(trace_frame(s, levels, TraceDepth::Blocks, false).0);
        t[1] = t[1].min(trace_frame(s, levels, TraceDepth::Cubes, false).0);
        t[2] = t[2].min(trace_frame(s, levels, TraceDepth::Full, false).0);
        t[3] = t[3].min(secs(|| render_cpu(&s.bt, &s.camera, levels, &opts)).1);
    }
    let (_, k) = trace_frame(s, levels, TraceDepth::Full, true);
    let per = |v: usize| v as f64 / k.rays_in.max(1) as f64;
    let share = |a: f64, b: f64| 100.0 * (b - a).max(0.0) / t[3];
    println!(
        "{:22} {what:8}: {:5.0} ns per ray ({} threads x frame / {} rays; {:.0}% of them enter the volume); per entering ray: {:.2} macrocells, {:.2} entered, {:.2} cubes, {:.2} active, {:.2} segments, {:.2} root finder calls",
        s.name,
        t[3] * threads as f64 * 1e9 / k.rays as f64,
        threads,
        k.rays,
        100.0 * k.rays_in as f64 / k.rays as f64,
        per(k.blocks),
        per(k.block_entries),
        per(k.cubes),
        per(k.active_cubes),
        per(k.segments),
        per(k.root_calls),
    );
    println!(
        "{:22} {what:8}  time: ray set-up + macrocell walk {:4.1}%, cube walks {:4.1}%, segments + roots {:4.1}%, shading + pixels {:4.1}% of {:.1} ms",
        "",
        share(0.0, t[0]),
        share(t[0], t[1]),
        share(t[1], t[2]),
        share(t[2], t[3]),
        t[3] * 1e3
    );
}
