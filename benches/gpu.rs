//! GPU frame times next to the CPU renderer on the same scenes, printed side by side.
//!
//! `cargo bench --bench gpu` (BTVOL_BENCH_SIZE=WxH to change 1600x1200). On Mesa
//! lavapipe the "GPU" is the CPU too; scripts/gpu-fps.sh runs this on a real GPU.

use std::time::Instant;

use btvol::render::gpu::{GpuContext, GpuRenderer};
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
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            println!("skipped: {e}");
            return;
        }
    };
    println!(
        "btvol GPU vs CPU, {w}x{h}; GPU: {}; CPU: {} rayon threads",
        ctx.adapter_name(),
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
    let colors = [[0.9, 0.5, 0.3], [0.3, 0.8, 0.4], [0.3, 0.5, 0.9]];
    for (name, vol, isos) in scenes {
        let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
        let (lo, hi) = bt.world_bounds();
        let mut cam = Camera::framing(lo, hi, [0.4, 0.5, -0.75], [0.0, 0.0, 1.0], false, w, h);
        if let btvol::Projection::Orthographic { height } = &mut cam.projection {
            *height *= 0.75;
        }
        let one = vec![IsoLevel::opaque(isos[1], colors[0])];
        let three: Vec<IsoLevel> = (0..3)
            .map(|i| IsoLevel {
                value: isos[i],
                color: colors[i],
                opacity: [0.3, 0.5, 1.0][i],
            })
            .collect();
        let opts = RenderOptions::default();
        let t = Instant::now();
        let mut gpu = GpuRenderer::new(&ctx, &bt).unwrap();
        let upload = t.elapsed().as_secs_f64();
        let time = |f: &mut dyn FnMut()| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        };
        for (label, levels) in [("1 level", &one), ("3 levels", &three)] {
            gpu.render(&cam, levels, &opts).unwrap(); // culling + warm-up
            let g = (0..3)
                .map(|_| time(&mut || drop(gpu.render(&cam, levels, &opts).unwrap())))
                .sum::<f64>()
                / 3.0;
            let c = time(&mut || drop(render_cpu(&bt, &cam, levels, &opts).unwrap()));
            println!(
                "{name:20} {label:8}: GPU {g:7.1} ms ({:5.2} fps, {} tets drawn)   CPU {c:7.1} ms ({:5.2} fps)",
                1e3 / g,
                gpu.drawn_tets(),
                1e3 / c
            );
        }
        // Changing the iso level: the culling pass runs again, then the frame.
        let changed = vec![IsoLevel::opaque(isos[0], colors[0])];
        let g = time(&mut || drop(gpu.render(&cam, &changed, &opts).unwrap()));
        println!("{name:20} iso change -> new image: GPU {g:7.1} ms (incl. culling); upload of the BT Volume {:.0} ms", upload * 1e3);
    }
}
