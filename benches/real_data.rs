//! Real-data figures: for the CT head (Cranium, InVesalius), the water molecule
//! (OpenDX) and the MRI brain (Colin27 brain-extracted, NIfTI), from Debian packages
//! (`scripts/install-deps.sh`): read and convolution time, .btv size and bytes per
//! voxel for f32 / f16 / f16 + culled, .btv load time, and render time at 1600x1200
//! on the CPU and on the GPU (whatever adapter wgpu finds; lavapipe here).
//!
//! `cargo bench --bench real_data [-- NAME...]` (names: cranium, water, mri; a dataset
//! whose package is missing is skipped). BTVOL_BENCH_SIZE=WxH changes 1600x1200;
//! BTVOL_BENCH_NO_GPU=1 skips the GPU.

use std::path::Path;
use std::time::{Duration, Instant};

use btvol::io::{self, BtvMeta, CullWindow, ReadOptions, SaveOptions};
use btvol::render::{render_cpu, Camera, IsoLevel, Projection, RenderOptions};
use btvol::*;

struct Dataset {
    name: &'static str,
    path: &'static str,
    package: &'static str,
    /// Iso levels rendered (the last one opaque).
    levels: Vec<IsoLevel>,
    /// Culling window: around the iso levels.
    window: CullWindow,
    view: [f64; 3],
    up: [f64; 3],
    zoom: f64,
}

fn datasets() -> Vec<Dataset> {
    let see = |value, color, opacity| IsoLevel {
        value,
        color,
        opacity,
    };
    vec![
        Dataset {
            name: "cranium",
            path: "/usr/share/doc/invesalius-examples/examples/Cranium.inv3",
            package: "invesalius-examples",
            levels: vec![
                see(-500.0, [0.94, 0.72, 0.60], 0.4),
                IsoLevel::opaque(300.0, [0.96, 0.94, 0.89]),
            ],
            window: CullWindow {
                lo: -600.0,
                hi: 400.0,
            },
            view: [0.6, -1.0, -0.3],
            up: [0.0, 0.0, 1.0],
            zoom: 1.1,
        },
        Dataset {
            name: "water",
            path: "/usr/share/dx/samples/data/watermolecule.dx",
            package: "dxsamples",
            levels: vec![
                see(0.1, [0.35, 0.58, 0.95], 0.25),
                see(0.3, [0.49, 0.84, 0.49], 0.4),
                IsoLevel::opaque(0.7, [0.92, 0.42, 0.32]),
            ],
            window: CullWindow { lo: 0.08, hi: 0.8 },
            view: [0.4, 0.6, -1.0],
            up: [0.0, 0.0, 1.0],
            zoom: 1.4,
        },
        Dataset {
            name: "mri",
            path: "/usr/share/mricron/templates/ch2bet.nii.gz",
            package: "mricron-data",
            levels: vec![IsoLevel::opaque(50.0, [0.91, 0.77, 0.72])],
            window: CullWindow { lo: 40.0, hi: 60.0 },
            view: [0.8, -0.5, -0.4],
            up: [0.0, 0.0, 1.0],
            zoom: 1.2,
        },
    ]
}

fn camera(bt: &BtVolume, d: &Dataset, w: u32, h: u32) -> Camera {
    let isos: Vec<f64> = d.levels.iter().map(|l| l.value).collect();
    let (lo, hi) = bt
        .active_bounds(&isos)
        .expect("bounds")
        .unwrap_or_else(|| bt.world_bounds());
    let mut cam = Camera::framing(lo, hi, d.view, d.up, false, w, h);
    if let Projection::Orthographic { height } = &mut cam.projection {
        *height /= d.zoom;
    }
    cam
}

/// `WxH` from an environment variable.
fn env_size(var: &str) -> Option<(u32, u32)> {
    let s = std::env::var(var).ok()?;
    let (a, b) = s.split_once('x')?;
    Some((a.parse().ok()?, b.parse().ok()?))
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, secs(t.elapsed()))
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let (w, h) = env_size("BTVOL_BENCH_SIZE").unwrap_or((1600, 1200));
    let no_gpu = std::env::var_os("BTVOL_BENCH_NO_GPU").is_some();
    println!(
        "btvol real-data benchmark: Catmull-Rom (least squares, refinement 1), {w}x{h}, {} rayon threads",
        rayon::current_num_threads()
    );
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    #[cfg(feature = "gpu")]
    let gpu = if no_gpu {
        None
    } else {
        match btvol::render::gpu::GpuContext::new() {
            Ok(c) => {
                println!("GPU: {}", c.adapter_name());
                Some(c)
            }
            Err(e) => {
                println!("GPU: none ({e})");
                None
            }
        }
    };
    #[cfg(not(feature = "gpu"))]
    let _ = no_gpu;
    for d in datasets() {
        if !args.is_empty() && !args.iter().any(|a| a == d.name) {
            continue;
        }
        if !Path::new(d.path).exists() {
            println!("{}: skipped ({} is not installed)", d.name, d.package);
            continue;
        }
        let (vol, t_read) = timed(|| io::read_volume(d.path, &ReadOptions::default()).unwrap());
        let n = vol.dims();
        let voxels = ((n[0] - 1) * (n[1] - 1) * (n[2] - 1)) as f64;
        let [vlo, vhi] = vol.range();
        println!(
            "\n{} ({}): {}x{}x{} samples, values [{vlo}, {vhi}], read in {t_read:.2} s",
            d.name, d.path, n[0], n[1], n[2]
        );
        let (bt, t_conv) = timed(|| convolve(&vol, &filter, &ConvolveOptions::default()).unwrap());
        println!(
            "  convolve: {t_conv:.2} s ({:.1} M lattice points)",
            bt.dims().len() as f64 / 1e6
        );
        drop(vol);
        let meta = BtvMeta::from_filter(&filter, d.path);
        let variants = [
            ("f32", SaveOptions::default()),
            (
                "f16",
                SaveOptions {
                    precision: Some(Precision::F16),
                    ..SaveOptions::default()
                },
            ),
            (
                "f16+culled",
                SaveOptions {
                    precision: Some(Precision::F16),
                    cull: Some(d.window),
                    flat_threshold: None,
                },
            ),
        ];
        let mut loaded = Vec::new();
        for (label, opts) in variants {
            let p = tmp.path().join(format!("{}-{label}.btv", d.name));
            let ((), t_save) = timed(|| io::save_btv(&p, &bt, &meta, &opts).unwrap());
            let size = std::fs::metadata(&p).unwrap().len() as f64;
            let ((b, _), t_load) = timed(|| io::load_btv(&p).unwrap());
            std::fs::remove_file(&p).unwrap();
            let window = opts
                .cull
                .map(|w| format!(" (window [{}, {}])", w.lo, w.hi))
                .unwrap_or_default();
            println!(
                "  .btv {label:10}: {:8.1} MB, {:6.1} B/voxel{window}; save {t_save:.2} s, load {t_load:.2} s",
                size / 1e6,
                size / voxels
            );
            loaded.push((label, b));
        }
        drop(bt);
        let cam = camera(&loaded[0].1, &d, w, h);
        let opts = RenderOptions::default();
        let isos: Vec<String> = d.levels.iter().map(|l| format!("{}", l.value)).collect();
        let (img, t_cpu) = timed(|| render_cpu(&loaded[0].1, &cam, &d.levels, &opts).unwrap());
        println!(
            "  render CPU {w}x{h}, iso {}: {t_cpu:.2} s ({:.0}% of pixels hit)",
            isos.join(" + "),
            100.0 * img.hit_count() as f64 / (w * h) as f64
        );
        #[cfg(feature = "gpu")]
        if let (Some(ctx), Some((label, b))) = (&gpu, loaded.last()) {
            use btvol::render::gpu::GpuRenderer;
            // A software adapter (lavapipe) rasterises on the CPU: a 1600x1200 frame
            // takes minutes there, so it renders a smaller image, with the CPU beside it.
            let software = ctx.adapter_name().contains(", Cpu)");
            let (gw, gh) = env_size("BTVOL_BENCH_GPU_SIZE").unwrap_or(if software {
                (400, 300)
            } else {
                (w, h)
            });
            let gcam = camera(&loaded[0].1, &d, gw, gh);
            if (gw, gh) != (w, h) {
                let (_, t) = timed(|| render_cpu(b, &gcam, &d.levels, &opts).unwrap());
                println!("  render CPU {gw}x{gh}: {t:.2} s");
            }
            // The culled f16 file is what a GPU is given (same surfaces as f16).
            let (r, t_up) = timed(|| GpuRenderer::new(ctx, b));
            let frame = || -> btvol::Result<String> {
                let mut r = r?;
                let (first, t1) = timed(|| r.render(&gcam, &d.levels, &opts));
                first?;
                let (next, t2) = timed(|| r.render(&gcam, &d.levels, &opts));
                next?;
                Ok(format!(
                    "renderer {t_up:.2} s, first frame (uploads {} cubes) {t1:.2} s, next frame {t2:.2} s ({} tetrahedra drawn)",
                    r.pool_cubes().0,
                    r.drawn_tets()
                ))
            };
            match frame() {
                Ok(m) => println!("  render GPU {gw}x{gh} ({label}): {m}"),
                Err(e) => println!("  render GPU ({label}): {e}"),
            }
        }
    }
}
