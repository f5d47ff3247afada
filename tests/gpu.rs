//! The GPU renderer: WGSL validation (no adapter needed), the root finder's CPU twin,
//! and, on any adapter (Mesa lavapipe in CI), parity with the CPU renderer.

#![cfg(feature = "gpu")]

mod common;

use btvol::render::gpu::{shaders, twin, GpuContext, GpuRenderer, GpuRendererOptions};
use btvol::render::{render_cpu, Camera, Image, IsoLevel, RenderOptions};
use btvol::*;
use common::*;

#[test]
fn every_wgsl_stage_validates_with_naga() {
    for (name, stage) in shaders::STAGES {
        let src = shaders::source(stage);
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}.wgsl: {e:?}"));
    }
}

#[test]
fn gpu_root_finder_twin_agrees_with_the_cpu_solver() {
    let mut rng = common::Rng(5);
    let mut checked = 0;
    for _ in 0..50000 {
        let c: [f64; 4] = std::array::from_fn(|_| rng.range(-1.0, 1.0));
        let cpu = btvol::roots::roots(&c);
        let gpu = twin::cubic_roots(c.map(|v| v as f32));
        // Compare the first root where the CPU finds a well-separated simple one.
        if let Some(&t) = cpu.as_slice().first() {
            let slope = btvol::roots::derivative(&c, t).abs();
            if slope > 1e-2 && t > 1e-3 && t < 1.0 - 1e-3 {
                let g = gpu.first().copied().unwrap_or(f32::NAN);
                assert!((g as f64 - t).abs() < 1e-4, "{c:?}: cpu {t} gpu {gpu:?}");
                checked += 1;
            }
        } else {
            // No CPU root: the GPU may only report a near-touch.
            for g in gpu {
                assert!(
                    twin::cubic_eval(c.map(|v| v as f32), g).abs() < 1e-5,
                    "{c:?}"
                );
            }
        }
    }
    assert!(checked > 10000);
}

/// The GPU context, or None (with a message) when there is no adapter at all.
/// With BTVOL_REQUIRE_GPU set (CI), a missing adapter is a failure.
fn gpu() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(c) => {
            eprintln!("GPU adapter: {}", c.adapter_name());
            Some(c)
        }
        Err(e) => {
            if std::env::var_os("BTVOL_REQUIRE_GPU").is_some() {
                panic!("BTVOL_REQUIRE_GPU is set but {e}");
            }
            eprintln!("skipped: {e} (install mesa-vulkan-drivers for lavapipe)");
            None
        }
    }
}

fn convolved(vol: SampledVolume, k: Kernel) -> BtVolume {
    convolve(
        &vol,
        &BtFilter::new(k, FilterOptions::LEAST_SQUARES).unwrap(),
        &ConvolveOptions::default(),
    )
    .unwrap()
}

/// CPU/GPU parity: mean |difference| <= 1/255 per channel, >= 99.5% of pixels within
/// 2/255, depth within 1e-3 voxel where both hit. Depth along a ray that grazes the
/// surface is ill-conditioned (an f32 error e in the field moves the hit by
/// e / (|grad f| cos)), so pixels where the ray meets the surface within ~1 degree of
/// tangent (|cos| < 0.02) are counted separately and must be under 0.5%.
fn assert_parity(name: &str, cpu: &Image, gpu: &Image, cos_at: &dyn Fn(usize) -> f64) {
    assert_eq!((cpu.width, cpu.height), (gpu.width, gpu.height));
    let n = (cpu.width * cpu.height) as usize;
    let mean = cpu
        .rgba
        .iter()
        .zip(&gpu.rgba)
        .map(|(a, b)| a.abs_diff(*b) as f64)
        .sum::<f64>()
        / (4 * n) as f64;
    let within = cpu
        .rgba
        .chunks(4)
        .zip(gpu.rgba.chunks(4))
        .filter(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| x.abs_diff(*y) <= 2))
        .count() as f64
        / n as f64;
    let (mut worst, mut both, mut grazing) = (0.0f64, 0, 0);
    for (i, (a, b)) in cpu.depth.iter().zip(&gpu.depth).enumerate() {
        if a.is_finite() && b.is_finite() {
            both += 1;
            if cos_at(i).abs() < 0.02 {
                grazing += 1;
                continue;
            }
            worst = worst.max((a - b).abs() as f64);
        }
    }
    eprintln!(
        "{name}: mean diff {:.4}/255, {:.3}% within 2/255, depth max diff {worst:.2e} over {both} pixels ({grazing} grazing)",
        mean,
        within * 100.0
    );
    assert!(
        grazing * 200 < both,
        "{name}: {grazing} of {both} hits are grazing"
    );
    assert!(both > n / 20, "{name}: surface covers only {both} pixels");
    assert!(mean <= 1.0, "{name}: mean difference {mean}/255");
    assert!(
        within >= 0.995,
        "{name}: only {:.3}% of pixels within 2/255",
        within * 100.0
    );
    assert!(worst < 1e-3, "{name}: depth difference {worst}");
}

/// Per pixel, the cosine between the ray and the field's gradient at the CPU hit
/// (grazing rays have |cos| near 0).
fn cos_at_hits<'a>(
    bt: &'a BtVolume,
    cam: &'a Camera,
    cpu: &'a Image,
) -> impl Fn(usize) -> f64 + 'a {
    move |i: usize| {
        let w = cam.width as usize;
        let ray = cam.ray((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
        let (_, g) = bt.value_gradient(ray.at(cpu.depth[i] as f64));
        let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        (g[0] * ray.dir[0] + g[1] * ray.dir[1] + g[2] * ray.dir[2]) / gn.max(1e-300)
    }
}

#[test]
fn gpu_matches_cpu_on_spheres_and_synthetic_volumes() {
    let Some(ctx) = gpu() else { return };
    let sphere = sphere_bt();
    let bucky = convolved(btvol::synthetic::bucky(32).unwrap(), Kernel::CatmullRom);
    let ml = convolved(
        btvol::synthetic::marschner_lobb_volume(41).unwrap(),
        Kernel::CubicBSpline,
    );
    let nested = nested_sphere_levels();
    let scenes: Vec<(&str, &BtVolume, Vec<IsoLevel>, bool)> = vec![
        (
            "sphere ortho",
            &sphere,
            vec![IsoLevel::opaque(53.29, [0.8, 0.8, 0.8])],
            false,
        ),
        (
            "sphere perspective",
            &sphere,
            vec![IsoLevel::opaque(53.29, [0.8, 0.8, 0.8])],
            true,
        ),
        ("nested spheres", &sphere, nested, false),
        (
            "bucky",
            &bucky,
            vec![
                IsoLevel {
                    value: 40.0,
                    color: [0.3, 0.6, 1.0],
                    opacity: 0.35,
                },
                IsoLevel::opaque(120.0, [1.0, 0.8, 0.3]),
            ],
            true,
        ),
        (
            "marschner-lobb",
            &ml,
            vec![IsoLevel::opaque(0.5, [0.9, 0.7, 0.3])],
            false,
        ),
    ];
    for (name, bt, levels, persp) in scenes {
        let (lo, hi) = bt.world_bounds();
        let cam = Camera::framing(lo, hi, [0.3, -0.45, -1.0], [0.0, 1.0, 0.0], persp, 200, 160);
        let opts = RenderOptions::default();
        let cpu = render_cpu(bt, &cam, &levels, &opts).unwrap();
        let mut r = GpuRenderer::new(&ctx, bt).unwrap();
        let gpu = r.render(&cam, &levels, &opts).unwrap();
        assert_parity(name, &cpu, &gpu, &cos_at_hits(bt, &cam, &cpu));
    }
}

#[test]
fn gpu_sphere_at_1024_has_no_holes() {
    let Some(ctx) = gpu() else { return };
    let bt = sphere_bt();
    let r = 7.3;
    let (lo, hi) = bt.world_bounds();
    let mut ren = GpuRenderer::new(&ctx, &bt).unwrap();
    for persp in [false, true] {
        let cam = Camera::framing(
            lo,
            hi,
            [0.3, -0.45, -1.0],
            [0.0, 1.0, 0.0],
            persp,
            1024,
            1024,
        );
        let img = ren
            .render(
                &cam,
                &[IsoLevel::opaque(r * r, [0.8; 3])],
                &RenderOptions::default(),
            )
            .unwrap();
        let hit = |x: f64, y: f64| sphere_hit(&cam.ray(x, y), r).is_some();
        let (mut holes, mut outside, mut inside) = (0, 0, 0);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                let ring: Vec<bool> = (0..16)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 16.0;
                        hit(cx + 1.5 * a.cos(), cy + 1.5 * a.sin())
                    })
                    .collect();
                let d = img.depth[(y * cam.width + x) as usize];
                if ring.iter().all(|&h| h) && hit(cx, cy) {
                    inside += 1;
                    holes += usize::from(!d.is_finite());
                }
                if ring.iter().all(|&h| !h) && !hit(cx, cy) && d.is_finite() {
                    outside += 1;
                }
            }
        }
        assert!(inside > 100_000);
        assert_eq!(holes, 0, "perspective={persp}: {holes} hole pixels");
        assert_eq!(outside, 0, "perspective={persp}: {outside} hits outside");
    }
}

#[test]
fn gpu_culling_draws_exactly_the_active_tetrahedra() {
    let Some(ctx) = gpu() else { return };
    let bt = convolved(btvol::synthetic::bucky(32).unwrap(), Kernel::CatmullRom);
    for precision in [Precision::F32, Precision::F16] {
        let bt = bt.with_precision(precision).unwrap();
        let mut r = GpuRenderer::new(&ctx, &bt).unwrap();
        let (lo, hi) = bt.world_bounds();
        let cam = Camera::framing(lo, hi, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], false, 64, 64);
        for isos in [vec![100.0], vec![30.0, 150.0], vec![1000.0]] {
            let levels: Vec<IsoLevel> = isos
                .iter()
                .map(|&v| IsoLevel::opaque(v, [1.0; 3]))
                .collect();
            r.render(&cam, &levels, &RenderOptions::default()).unwrap();
            let want = bt.count_active_tets(&isos).unwrap();
            assert_eq!(r.drawn_tets() as usize, want, "{precision:?} isos {isos:?}");
        }
    }
}

/// Bytes of the blocks of `cubes` cubes (as the renderer packs them: 64 ordinates each).
fn block_bytes(bt: &BtVolume, cubes: u64) -> u64 {
    match bt.precision() {
        Precision::F32 => 256 * cubes,
        Precision::F16 => 128 * cubes,
    }
}

/// Pixels whose colour or depth differ between two images.
fn differing(a: &Image, b: &Image) -> usize {
    a.rgba
        .chunks(4)
        .zip(b.rgba.chunks(4))
        .zip(a.depth.iter().zip(&b.depth))
        .filter(|((x, y), (dx, dy))| x != y || dx.to_bits() != dy.to_bits())
        .count()
}

#[test]
fn gpu_pool_split_into_chunks_renders_like_one_chunk_and_the_cpu() {
    let Some(ctx) = gpu() else { return };
    let bt = convolved(btvol::synthetic::bucky(32).unwrap(), Kernel::CatmullRom);
    let levels = vec![
        IsoLevel {
            value: 40.0,
            color: [0.3, 0.6, 1.0],
            opacity: 0.35,
        },
        IsoLevel::opaque(120.0, [1.0, 0.8, 0.3]),
    ];
    let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
    let (lo, hi) = bt.world_bounds();
    let cam = Camera::framing(lo, hi, [0.3, -0.45, -1.0], [0.0, 1.0, 0.0], true, 200, 160);
    let opts = RenderOptions::default();
    for precision in [Precision::F32, Precision::F16] {
        let bt = bt.with_precision(precision).unwrap();
        let cpu = render_cpu(&bt, &cam, &levels, &opts).unwrap();
        let mut whole = GpuRenderer::new(&ctx, &bt).unwrap();
        assert_eq!(whole.chunk_count(), 0, "nothing is uploaded before a frame");
        let one = whole.render(&cam, &levels, &opts).unwrap();
        assert_eq!(whole.chunk_count(), 1);
        assert_eq!(
            whole.drawn_tets() as usize,
            bt.count_active_tets(&isos).unwrap()
        );
        let (cubes, uploaded) = whole.pool_cubes();
        assert_eq!(cubes, uploaded);
        // The pool holds the cubes whose range holds a level: a small share of them all.
        let ranges = bt.cube_ranges().unwrap();
        let active = ranges
            .iter()
            .filter(|r| isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64))
            .count();
        assert_eq!(cubes, active, "{precision:?}");
        assert!(
            cubes * 5 < ranges.len(),
            "{cubes} of {} cubes",
            ranges.len()
        );
        // Buffers of 256 KB, then 64 KB: several chunks, and at 64 KB several slabs of
        // sample planes too.
        for max_buffer_bytes in [256 << 10, 64 << 10] {
            let mut r = match GpuRenderer::with_options(
                &ctx,
                &bt,
                &GpuRendererOptions {
                    max_buffer_bytes,
                    ..Default::default()
                },
            ) {
                Ok(r) => r,
                Err(e) => panic!("{precision:?} {max_buffer_bytes} bytes per buffer: {e}"),
            };
            let img = r.render(&cam, &levels, &opts).unwrap();
            let chunks = r.chunk_count();
            let name = format!("{precision:?}, {chunks} chunks");
            let per = max_buffer_bytes / block_bytes(&bt, 1);
            assert!(chunks as u64 >= (cubes as u64).div_ceil(per), "{name}");
            assert!(chunks > 2, "{name}");
            assert_eq!(r.drawn_tets(), whole.drawn_tets(), "{name}");
            let differ = differing(&one, &img);
            eprintln!("{name}: {differ} pixels differ from the one-chunk image");
            // Bit-identical here; only the order of equal-depth fragments may differ.
            assert!(
                differ * 1000 <= one.rgba.len() / 4,
                "{name}: {differ} pixels differ"
            );
            let cos_at = cos_at_hits(&bt, &cam, &cpu);
            assert_parity(&format!("{name} vs one chunk"), &one, &img, &cos_at);
            assert_parity(&format!("{name} vs CPU"), &cpu, &img, &cos_at);
        }
        // Less than one block per buffer: a clear error.
        let max_buffer_bytes = block_bytes(&bt, 1) - 4;
        let err = GpuRenderer::with_options(
            &ctx,
            &bt,
            &GpuRendererOptions {
                max_buffer_bytes,
                ..Default::default()
            },
        )
        .err()
        .expect("one block does not fit");
        let msg = err.to_string();
        eprintln!("{precision:?}: {msg}");
        assert!(matches!(err, Error::TooLarge(_)), "{msg}");
        assert!(msg.contains("one cube's block"), "{msg}");
    }
}

/// An on-demand volume on the GPU: the same image as its whole lattice, from only the
/// cubes of the levels drawn; a new level uploads only the cubes the pool lacks, an
/// earlier one none; a pool budget smaller than a level's cubes is a clear refusal, and
/// one that holds them but not the earlier levels' too drops those.
#[test]
fn gpu_renders_on_demand_volumes_from_the_cubes_of_their_levels() {
    let Some(ctx) = gpu() else { return };
    let vol = btvol::synthetic::bucky(40).unwrap();
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let whole = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let lazy = convolve(
        &vol,
        &filter,
        &ConvolveOptions {
            storage: Storage::OnDemand {
                brick_cubes: 8,
                cache_bytes: 1 << 30,
            },
            ..Default::default()
        },
    )
    .unwrap();
    assert!(lazy.is_on_demand());
    let (lo, hi) = whole.world_bounds();
    let cam = Camera::framing(lo, hi, [0.3, -0.45, -1.0], [0.0, 1.0, 0.0], true, 160, 128);
    let opts = RenderOptions::default();
    let levels = |v: f64| vec![IsoLevel::opaque(v, [1.0, 0.8, 0.3])];
    let mut a = GpuRenderer::new(&ctx, &whole).unwrap();
    let mut b = GpuRenderer::new(&ctx, &lazy).unwrap();
    let mut uploads = Vec::new();
    for iso in [120.0, 60.0, 120.0] {
        let ia = a.render(&cam, &levels(iso), &opts).unwrap();
        let ib = b.render(&cam, &levels(iso), &opts).unwrap();
        assert_eq!(ia.rgba, ib.rgba, "iso {iso}");
        assert_eq!(a.drawn_tets(), b.drawn_tets(), "iso {iso}");
        assert_eq!(a.pool_cubes(), b.pool_cubes(), "iso {iso}");
        uploads.push(b.pool_cubes());
    }
    let stats = lazy.cache_stats().unwrap();
    eprintln!("pool (cubes, uploaded) per frame: {uploads:?}; cache: {stats:?}");
    let first = uploads[0].1;
    assert!(first > 0 && uploads[0].0 == first);
    // The second level adds its cubes only (some are shared with the first).
    assert!(uploads[1].1 > 0 && uploads[1].0 == first + uploads[1].1);
    // Back to the first level: nothing to upload.
    assert_eq!(uploads[2], (uploads[1].0, 0));
    // On demand, the cubes of neither level were made beyond the bricks of the levels.
    assert!(
        stats.cubes_kept < whole.dims().cube_count() / 3,
        "{stats:?}"
    );

    // A budget of the first level's cubes only: the second level's cubes do not fit,
    // a clear error; the first level still renders.
    let per_cube = |bt: &BtVolume| block_bytes(bt, 1) + 12 + 24;
    let with_budget = |max_pool_bytes| {
        let opts = GpuRendererOptions {
            max_pool_bytes,
            ..Default::default()
        };
        GpuRenderer::with_options(&ctx, &lazy, &opts).unwrap()
    };
    let mut small = with_budget(first as u64 * per_cube(&lazy));
    let img = small.render(&cam, &levels(120.0), &opts).unwrap();
    assert_eq!(
        differing(&img, &a.render(&cam, &levels(120.0), &opts).unwrap()),
        0
    );
    let err = small
        .render(&cam, &levels(60.0), &opts)
        .expect_err("over budget");
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(
        matches!(err, Error::TooLarge(_)) && msg.contains("max_pool_bytes"),
        "{msg}"
    );
    // A budget that holds either level but not both: the pool is rebuilt per level.
    let need = |iso: f64| {
        let mut r = GpuRenderer::new(&ctx, &lazy).unwrap();
        r.render(&cam, &levels(iso), &opts).unwrap();
        r.pool_cubes().0
    };
    let (n120, n60) = (need(120.0), need(60.0));
    assert!(n120 == first && uploads[1].1 <= n60);
    let budget = n120.max(n60) as u64 * per_cube(&lazy);
    assert!(budget < uploads[1].0 as u64 * per_cube(&lazy));
    let mut tight = with_budget(budget);
    for (iso, n) in [(120.0, n120), (60.0, n60), (120.0, n120)] {
        let img = tight.render(&cam, &levels(iso), &opts).unwrap();
        assert_eq!(
            tight.pool_cubes(),
            (n, n),
            "iso {iso}: rebuilt with its cubes only"
        );
        assert_eq!(
            differing(&img, &a.render(&cam, &levels(iso), &opts).unwrap()),
            0
        );
    }
}

/// A rotated, and a rotated and mirrored, volume (anisotropic spacing): the GPU works
/// in the grid frame (the camera carried there, faces turned for the mirror) and must
/// give the CPU's image of the world-space volume.
#[test]
fn gpu_matches_cpu_on_rotated_and_mirrored_volumes() {
    let Some(ctx) = gpu() else { return };
    let (s, c) = 0.8f64.sin_cos();
    // About (0, 0, 1) then about (1, 0, 0).
    let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
    let rot: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| rx[i][k] * rz[k][j]).sum()));
    let mut mirror = rot;
    for row in &mut mirror {
        row[2] = -row[2];
    }
    let bucky = convolved(btvol::synthetic::bucky(32).unwrap(), Kernel::CatmullRom);
    let levels = vec![
        IsoLevel {
            value: 20.0,
            color: [0.3, 0.6, 1.0],
            opacity: 0.35,
        },
        IsoLevel::opaque(120.0, [1.0, 0.8, 0.3]),
    ];
    for (name, d) in [("rotated", rot), ("mirrored", mirror)] {
        let mut bt = bucky.clone();
        bt.set_transform(WorldTransform {
            origin: [4.0, -2.0, 7.0],
            spacing: [1.0, 0.8, 1.25],
            direction: d,
        })
        .unwrap();
        for persp in [false, true] {
            let (lo, hi) = bt.world_bounds();
            let cam = Camera::framing(lo, hi, [0.3, -0.45, -1.0], [0.0, 1.0, 0.0], persp, 200, 160);
            let opts = RenderOptions::default();
            let cpu = render_cpu(&bt, &cam, &levels, &opts).unwrap();
            let mut r = GpuRenderer::new(&ctx, &bt).unwrap();
            let gpu = r.render(&cam, &levels, &opts).unwrap();
            assert_parity(
                &format!("{name} persp={persp}"),
                &cpu,
                &gpu,
                &cos_at_hits(&bt, &cam, &cpu),
            );
        }
    }
}
