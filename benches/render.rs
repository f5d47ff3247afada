//! CPU rendering benchmark: prints frame times measured side by side in one run.
//!
//! `cargo bench --bench render` (BTVOL_BENCH_SIZE=WxH to change 1600x1200,
//! BTVOL_BENCH_RUNS=N for the frames averaged, default 3). Each scene is timed with
//! the default shading normals (the smooth filter of the samples) and with the BT
//! gradient's, which costs nothing beyond the trace.

mod common;

use btvol::render::{render_cpu, IsoLevel, Normals, RenderOptions};

use common::{runs, scenes, secs, size_from_env};

fn main() {
    let (w, h) = size_from_env("BTVOL_BENCH_SIZE").unwrap_or((1600, 1200));
    println!(
        "btvol CPU render benchmark, {w}x{h}, {} rayon threads",
        rayon::current_num_threads()
    );
    let runs = runs(3);
    for (s, normals) in scenes(w, h)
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
}
