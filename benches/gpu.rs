//! GPU frame times next to the CPU renderer on the same scenes, printed side by side.
//!
//! `cargo bench --bench gpu` (BTVOL_BENCH_SIZE=WxH to change 1600x1200,
//! BTVOL_BENCH_RUNS=N for the GPU frames averaged, default 3; BTVOL_BENCH_LEVELS=1 to
//! skip the 3-level figures, which take minutes on a software adapter). On Mesa
//! lavapipe the "GPU" is the CPU too; scripts/gpu-fps.sh runs this on a real GPU.
//!
//! Then, where `invesalius-examples` is installed, the CT head (Cranium.inv3,
//! 256x256x108, Catmull-Rom, iso 300) at BTVOL_BENCH_CT_SIZE (default 400x300), f32
//! and f16: 720 MB of f32 ordinates as a whole lattice, of which the GPU holds only the
//! cubes that can hold the level.

mod common;

use btvol::render::gpu::{GpuContext, GpuRenderer};
use btvol::render::{render_cpu, Camera, Image, IsoLevel, RenderOptions};
use btvol::*;

use common::{runs, scenes, secs, size_from_env};

const CT_HEAD: &str = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3";

/// Mean |difference| per channel (of 255) and the share of pixels within 2/255.
fn compare(a: &Image, b: &Image) -> (f64, f64) {
    let n = a.rgba.len() / 4;
    let mean = a
        .rgba
        .iter()
        .zip(&b.rgba)
        .map(|(x, y)| x.abs_diff(*y) as f64)
        .sum::<f64>()
        / (4 * n) as f64;
    let within = a
        .rgba
        .chunks(4)
        .zip(b.rgba.chunks(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).all(|(x, y)| x.abs_diff(*y) <= 2))
        .count();
    (mean, within as f64 / n as f64)
}

/// The CT head on the GPU and the CPU at the same camera.
fn ct_head(ctx: &GpuContext, filter: &BtFilter) {
    if !std::path::Path::new(CT_HEAD).exists() {
        println!("CT head: skipped ({CT_HEAD} missing: install invesalius-examples)");
        return;
    }
    let (w, h) = size_from_env("BTVOL_BENCH_CT_SIZE").unwrap_or((400, 300));
    let (bt, t_conv) = secs(|| {
        let vol = io::read_volume(CT_HEAD, &io::ReadOptions::default()).unwrap();
        convolve(&vol, filter, &ConvolveOptions::default()).unwrap()
    });
    let levels = vec![IsoLevel::opaque(300.0, [0.96, 0.94, 0.89])];
    let (lo, hi) = bt
        .active_bounds(&[300.0])
        .expect("bounds")
        .unwrap_or_else(|| bt.world_bounds());
    let mut cam = Camera::framing(lo, hi, [0.6, -1.0, -0.3], [0.0, 0.0, 1.0], false, w, h);
    if let btvol::Projection::Orthographic { height } = &mut cam.projection {
        *height /= 1.1;
    }
    let opts = RenderOptions::default();
    println!(
        "CT head {:?} cubes, {} M tetrahedra, read + convolve {t_conv:.1} s; {w}x{h}, iso 300",
        bt.dims().cubes,
        bt.dims().cube_count() * 6 / 1_000_000
    );
    let (cpu, t_cpu) = secs(|| render_cpu(&bt, &cam, &levels, &opts).unwrap());
    let (_, t_cpu2) = secs(|| render_cpu(&bt, &cam, &levels, &opts).unwrap());
    println!(
        "  CPU render_cpu: {t_cpu:.2} s, again {t_cpu2:.2} s ({} active tetrahedra)",
        bt.count_active_tets(&[300.0]).unwrap()
    );
    for precision in [Precision::F32, Precision::F16] {
        let b = bt.with_precision(precision).unwrap();
        let (r, t_up) = secs(|| GpuRenderer::new(ctx, &b));
        let mut r = match r {
            Ok(r) => r,
            Err(e) => {
                println!("  GPU {precision:?}: {e}");
                continue;
            }
        };
        let (first, t1) = secs(|| r.render(&cam, &levels, &opts).unwrap());
        let (_, t2) = secs(|| r.render(&cam, &levels, &opts).unwrap());
        let (mean, within) = compare(&cpu, &first);
        println!(
            "  GPU {precision:?}: renderer {t_up:.2} s, first frame (upload of {} cubes, {:.0} MB, in {} chunks; culling + draw) {t1:.2} s, next frame {t2:.2} s, {} tetrahedra drawn; vs CPU: mean diff {mean:.3}/255, {:.2}% of pixels within 2/255",
            r.pool_cubes().0,
            r.pool_bytes() as f64 / 1e6,
            r.chunk_count(),
            r.drawn_tets(),
            100.0 * within
        );
    }
}

fn main() {
    let (w, h) = size_from_env("BTVOL_BENCH_SIZE").unwrap_or((1600, 1200));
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
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let opts = RenderOptions::default();
    let runs = runs(3);
    let one_level_only = std::env::var("BTVOL_BENCH_LEVELS").is_ok_and(|v| v.trim() == "1");
    let ms = |f: &mut dyn FnMut()| secs(f).1 * 1e3;
    for s in scenes(w, h) {
        let (gpu, upload) = secs(|| GpuRenderer::new(&ctx, &s.bt).unwrap());
        let mut gpu = gpu;
        let level_sets = [("1 level", &s.one), ("3 levels", &s.three)];
        for (label, levels) in &level_sets[..if one_level_only { 1 } else { 2 }] {
            gpu.render(&s.camera, levels, &opts).unwrap(); // culling + warm-up
            let g = (0..runs)
                .map(|_| ms(&mut || drop(gpu.render(&s.camera, levels, &opts).unwrap())))
                .sum::<f64>()
                / runs as f64;
            let c = ms(&mut || drop(render_cpu(&s.bt, &s.camera, levels, &opts).unwrap()));
            println!(
                "{:20} {label:8}: GPU {g:7.1} ms ({:5.2} fps, {} tets drawn)   CPU {c:7.1} ms ({:5.2} fps)",
                s.name,
                1e3 / g,
                gpu.drawn_tets(),
                1e3 / c
            );
        }
        // Changing the iso level: the new level's cubes are uploaded, the culling pass
        // runs again, then the frame.
        let g = ms(&mut || drop(gpu.render(&s.camera, &s.changed, &opts).unwrap()));
        println!(
            "{:20} iso change -> new image: GPU {g:7.1} ms (incl. uploading {} cubes and culling); renderer made in {:.0} ms",
            s.name,
            gpu.pool_cubes().1,
            upload * 1e3
        );
    }
    ct_head(&ctx, &filter);
}
