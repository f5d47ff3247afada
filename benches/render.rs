//! CPU rendering benchmark: prints frame times measured side by side in one run.
//!
//! `cargo bench --bench render` (BTVOL_BENCH_SIZE=WxH to change 1600x1200).

use std::time::Instant;

use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
use btvol::*;

fn main() {
    let (w, h) = std::env::var("BTVOL_BENCH_SIZE")
        .ok()
        .and_then(|s| {
            s.split_once('x')
                .map(|(a, b)| (a.parse().ok(), b.parse().ok()))
        })
        .and_then(|(a, b)| Some((a?, b?)))
        .unwrap_or((1600u32, 1200u32));
    println!(
        "btvol CPU render benchmark, {w}x{h}, {} rayon threads",
        rayon::current_num_threads()
    );
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::default()).unwrap();
    let scenes = [
        (
            "bucky 64^3",
            synthetic::bucky(64).unwrap(),
            [60.0, 120.0, 180.0],
        ),
        (
            "marschner-lobb 64^3",
            synthetic::marschner_lobb_volume(64).unwrap(),
            [0.3, 0.5, 0.7],
        ),
    ];
    for (name, vol, isos) in scenes {
        let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
        let (lo, hi) = bt.world_bounds();
        // Roughly screen-filling, as in the paper's table.
        let mut cam = Camera::framing(lo, hi, [0.4, 0.5, -0.75], [0.0, 0.0, 1.0], false, w, h);
        if let btvol::Projection::Orthographic { height } = &mut cam.projection {
            *height *= 0.75;
        }
        let colors = [[0.9, 0.5, 0.3], [0.3, 0.8, 0.4], [0.3, 0.5, 0.9]];
        let one = [IsoLevel::opaque(isos[1], colors[0])];
        let three: Vec<IsoLevel> = (0..3)
            .map(|i| IsoLevel {
                value: isos[i],
                color: colors[i],
                opacity: [0.3, 0.5, 1.0][i],
            })
            .collect();
        let opts = RenderOptions::default();
        let frame = |levels: &[IsoLevel]| {
            let t = Instant::now();
            let img = render_cpu(&bt, &cam, levels, &opts).unwrap();
            (t.elapsed().as_secs_f64(), img.hit_count())
        };
        frame(&one); // warm-up
        let runs = 3;
        let t1: f64 = (0..runs).map(|_| frame(&one).0).sum::<f64>() / runs as f64;
        let t3: f64 = (0..runs).map(|_| frame(&three).0).sum::<f64>() / runs as f64;
        // Changing the iso level needs no precomputation: the next frame is the cost.
        let changed = [IsoLevel::opaque(isos[0], colors[0])];
        let (tc, hits) = frame(&changed);
        println!(
            "{name:22} 1 level: {:6.1} ms ({:5.2} fps)   3 levels: {:6.1} ms ({:5.2} fps)   iso change -> new image: {:6.1} ms ({hits} surface pixels); paper: 5-8 fps (64^3, GeForce 8800 GTS)",
            t1 * 1e3,
            1.0 / t1,
            t3 * 1e3,
            1.0 / t3,
            tc * 1e3
        );
    }
}
