//! CPU renderer and mesh extraction: exactness, watertightness, compositing, goldens.

mod common;

use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::render::{render_cpu, shade, Camera, IsoLevel, Projection, RenderOptions};
use btvol::sampling::sample_surface;
use btvol::*;
use common::*;

fn cameras(size: u32) -> Vec<Camera> {
    let bt = sphere_bt();
    let (lo, hi) = bt.world_bounds();
    let dir = [0.3, -0.45, -1.0];
    vec![
        Camera::framing(lo, hi, dir, [0.0, 1.0, 0.0], false, size, size),
        Camera::framing(lo, hi, dir, [0.0, 1.0, 0.0], true, size, size),
    ]
}

#[test]
fn sphere_is_watertight_and_exact_at_1024() {
    let bt = sphere_bt();
    let r = 7.3;
    let levels = [IsoLevel::opaque(r * r, [0.8, 0.8, 0.8])];
    let range = (bt.value_range()[1] - bt.value_range()[0]) as f64;
    for cam in cameras(1024) {
        let img = render_cpu(&bt, &cam, &levels, &RenderOptions::default()).unwrap();
        let (mut holes, mut outside, mut inside_n, mut worst_depth, mut worst_f) =
            (0, 0, 0, 0.0f64, 0.0f64);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                let ring: Vec<bool> = (0..16)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 16.0;
                        sphere_hit(&cam.ray(cx + 1.5 * a.cos(), cy + 1.5 * a.sin()), r).is_some()
                    })
                    .collect();
                let ray = cam.ray(cx, cy);
                let want = sphere_hit(&ray, r);
                let d = img.depth[(y * cam.width + x) as usize];
                if let (true, Some((t0, _))) = (ring.iter().all(|&h| h), want) {
                    inside_n += 1;
                    if !d.is_finite() {
                        holes += 1;
                        continue;
                    }
                    worst_depth = worst_depth.max((d as f64 - t0).abs());
                }
                if ring.iter().all(|&h| !h) && want.is_none() && d.is_finite() {
                    outside += 1;
                }
                if d.is_finite() {
                    let f = bt.value(ray.at(d as f64));
                    worst_f = worst_f.max((f - r * r).abs());
                }
            }
        }
        let name = format!("{:?}", cam.projection);
        assert!(
            inside_n > 100_000,
            "{name}: sphere covers only {inside_n} pixels"
        );
        assert_eq!(holes, 0, "{name}: {holes} hole pixels");
        assert_eq!(outside, 0, "{name}: {outside} hits outside the silhouette");
        assert!(worst_depth < 1e-4, "{name}: depth error {worst_depth}");
        assert!(
            worst_f < 1e-5 * range,
            "{name}: |f - iso| = {worst_f}, range {range}"
        );
    }
}

#[test]
fn every_hit_lies_on_its_surface() {
    // Marschner-Lobb with a Catmull-Rom filter: a field with detail, several levels.
    let vol = btvol::synthetic::marschner_lobb_volume(33).unwrap();
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let range = (bt.value_range()[1] - bt.value_range()[0]) as f64;
    let (lo, hi) = bt.world_bounds();
    let cam = Camera::framing(lo, hi, [0.4, 0.7, -0.6], [0.0, 0.0, 1.0], true, 256, 256);
    let isos = [0.3, 0.5, 0.7];
    let mut n = 0;
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
            btvol::render::trace(&bt, &ray, &isos, 0.0, f64::INFINITY, |hit| {
                let f = bt.value(hit.position);
                assert!(
                    (f - isos[hit.level]).abs() < 1e-5 * range,
                    "hit {hit:?}: f = {f}"
                );
                n += 1;
                true
            })
            .unwrap();
        }
    }
    assert!(n > 50_000, "only {n} hits");
}

#[test]
fn prepared_traces_equal_plain_traces() {
    // Per-frame preparation (cell bits, its own block size) must not change a single
    // bit of any hit, for one or several levels and both storage precisions.
    let vol = btvol::synthetic::marschner_lobb_volume(25).unwrap();
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let (lo, hi) = bt.world_bounds();
    for bt in [bt.clone(), bt.with_precision(Precision::F16).unwrap()] {
        for isos in [vec![0.5], vec![0.3, 0.5, 0.7], vec![0.7, 0.2]] {
            let prepared = btvol::render::PreparedTrace::new(&bt, &isos).unwrap();
            for persp in [false, true] {
                let cam = Camera::framing(lo, hi, [0.3, 0.8, -0.5], [0.0, 0.0, 1.0], persp, 48, 40);
                for y in 0..cam.height {
                    for x in 0..cam.width {
                        let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                        let (mut a, mut b) = (vec![], vec![]);
                        let na = btvol::render::trace(&bt, &ray, &isos, 0.0, f64::INFINITY, |h| {
                            a.push(*h);
                            true
                        })
                        .unwrap();
                        let nb = prepared.trace(&ray, 0.0, f64::INFINITY, |h| {
                            b.push(*h);
                            true
                        });
                        assert_eq!(na, nb);
                        assert_eq!(a.len(), b.len());
                        for (p, q) in a.iter().zip(&b) {
                            assert_eq!(p.level, q.level);
                            assert_eq!(p.t.to_bits(), q.t.to_bits());
                            for k in 0..3 {
                                assert_eq!(p.gradient[k].to_bits(), q.gradient[k].to_bits());
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn nested_spheres_composite_as_expected() {
    let bt = sphere_bt();
    let radii = [7.0, 5.0, 3.0];
    let levels = nested_sphere_levels();
    let opts = RenderOptions {
        background: [0.1, 0.1, 0.1, 1.0],
        ..Default::default()
    };
    for cam in cameras(160) {
        let img = render_cpu(&bt, &cam, &levels, &opts).unwrap();
        let mut checked = 0;
        for y in 0..cam.height {
            for x in 0..cam.width {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                // Skip pixels within 2 px of any silhouette: the expectation is per ray.
                let near_edge = radii.iter().any(|&r| {
                    let c = sphere_hit(&cam.ray(cx, cy), r).is_some();
                    (0..8).any(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 8.0;
                        sphere_hit(&cam.ray(cx + 2.0 * a.cos(), cy + 2.0 * a.sin()), r).is_some()
                            != c
                    })
                });
                if near_edge {
                    continue;
                }
                let ray = cam.ray(cx, cy);
                // All crossings in depth order, composited front to back.
                let mut hits: Vec<(f64, usize)> = vec![];
                for (i, &r) in radii.iter().enumerate() {
                    if let Some((t0, t1)) = sphere_hit(&ray, r) {
                        hits.push((t0, i));
                        hits.push((t1, i));
                    }
                }
                hits.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (mut c, mut a) = ([0.0f64; 3], 0.0f64);
                for (t, i) in hits {
                    let p = ray.at(t);
                    let g: [f64; 3] = std::array::from_fn(|k| 2.0 * (p[k] - CENTER[k]));
                    let s = shade(g, ray.dir, levels[i].color, &opts.shading);
                    let w = (1.0 - a) * levels[i].opacity as f64;
                    for k in 0..3 {
                        c[k] += w * s[k];
                    }
                    a += w;
                }
                let px = &img.rgba[4 * (y * cam.width + x) as usize..][..3];
                for k in 0..3 {
                    let want = 255.0 * (c[k] + (1.0 - a) * opts.background[k] as f64);
                    assert!(
                        (px[k] as f64 - want).abs() <= 1.0,
                        "pixel ({x},{y}) channel {k}: {} vs {want}",
                        px[k]
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 10_000, "{checked}");
    }
}

#[test]
fn supersampling_smooths_edges() {
    let bt = sphere_bt();
    let cam = &cameras(64)[0];
    let levels = [IsoLevel::opaque(49.0, [1.0, 1.0, 1.0])];
    let opts = RenderOptions {
        background: [0.0, 0.0, 0.0, 1.0],
        ..Default::default()
    };
    let one = render_cpu(&bt, cam, &levels, &opts).unwrap();
    let four = render_cpu(
        &bt,
        cam,
        &levels,
        &RenderOptions {
            supersample: 4,
            ..opts
        },
    )
    .unwrap();
    let grey = |img: &Image| img.rgba.chunks(4).filter(|p| p[0] > 0 && p[0] < 30).count();
    // Edge pixels get intermediate (partially covered) values only with supersampling.
    assert!(
        grey(&four) > grey(&one) + 20,
        "{} vs {}",
        grey(&four),
        grey(&one)
    );
}

#[test]
fn bad_render_inputs_are_errors() {
    let bt = sphere_bt();
    let cam = cameras(16)[0];
    let lv = [IsoLevel::opaque(49.0, [1.0; 3])];
    let o = RenderOptions::default();
    assert!(render_cpu(&bt, &Camera { width: 0, ..cam }, &lv, &o).is_err());
    assert!(render_cpu(
        &bt,
        &Camera {
            eye: [f64::NAN; 3],
            ..cam
        },
        &lv,
        &o
    )
    .is_err());
    assert!(render_cpu(
        &bt,
        &Camera {
            target: cam.eye,
            ..cam
        },
        &lv,
        &o
    )
    .is_err());
    assert!(render_cpu(
        &bt,
        &Camera {
            projection: Projection::Perspective {
                fov_y_degrees: 180.0
            },
            ..cam
        },
        &lv,
        &o
    )
    .is_err());
    assert!(render_cpu(&bt, &cam, &[IsoLevel::opaque(f64::NAN, [1.0; 3])], &o).is_err());
    assert!(render_cpu(
        &bt,
        &cam,
        &[IsoLevel {
            opacity: 2.0,
            ..lv[0]
        }],
        &o
    )
    .is_err());
    assert!(render_cpu(
        &bt,
        &cam,
        &lv,
        &RenderOptions {
            supersample: 0,
            ..o
        }
    )
    .is_err());
}

#[test]
fn sphere_mesh_is_closed_exact_and_has_the_right_area() {
    let bt = sphere_bt();
    let r = 7.3;
    let range = (bt.value_range()[1] - bt.value_range()[0]) as f64;
    let mesh = extract_mesh(&bt, r * r, &MeshOptions::default()).unwrap();
    assert!(mesh.triangles.len() > 1000);
    for p in &mesh.positions {
        assert!((bt.value(*p) - r * r).abs() < 1e-5 * range, "vertex {p:?}");
    }
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let want: [f64; 3] = std::array::from_fn(|k| (p[k] - CENTER[k]) / r);
        assert!((0..3).map(|k| (n[k] - want[k]).powi(2)).sum::<f64>().sqrt() < 1e-4);
    }
    let mut edges = std::collections::HashMap::new();
    for t in &mesh.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let bad = edges.values().filter(|&&c| c != 2).count();
    assert_eq!(bad, 0, "{bad} edges not shared by exactly two triangles");
    let want = 4.0 * std::f64::consts::PI * r * r;
    assert!(
        (mesh.area() - want).abs() < 0.005 * want,
        "area {} vs {want}",
        mesh.area()
    );
    let samples = sample_surface(&bt, &mesh, r * r, 5000, 7).unwrap();
    let (pts, nrm) = (samples.positions, samples.normals);
    assert_eq!(pts.len(), 5000);
    for (p, n) in pts.iter().zip(&nrm) {
        assert!((bt.value(*p) - r * r).abs() < 1e-5 * range);
        assert!(((0..3).map(|k| n[k] * n[k]).sum::<f64>() - 1.0).abs() < 1e-9);
    }
}

// ---- golden images -------------------------------------------------------------

fn golden_scenes() -> Vec<(&'static str, BtVolume, Camera, Vec<IsoLevel>)> {
    let ml = convolve(
        &btvol::synthetic::marschner_lobb_volume(41).unwrap(),
        &BtFilter::new(Kernel::CubicBSpline, FilterOptions::LEAST_SQUARES).unwrap(),
        &ConvolveOptions::default(),
    )
    .unwrap();
    let bucky = convolve(
        &btvol::synthetic::bucky(32).unwrap(),
        &BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap(),
        &ConvolveOptions::default(),
    )
    .unwrap();
    let view = |bt: &BtVolume, persp| {
        let (lo, hi) = bt.world_bounds();
        Camera::framing(lo, hi, [0.5, 0.6, -0.8], [0.0, 0.0, 1.0], persp, 128, 128)
    };
    vec![
        (
            "ml_bspline",
            ml.clone(),
            view(&ml, false),
            vec![IsoLevel::opaque(0.5, [0.9, 0.7, 0.3])],
        ),
        (
            "bucky_two_levels",
            bucky.clone(),
            view(&bucky, true),
            vec![
                IsoLevel {
                    value: 40.0,
                    color: [0.3, 0.6, 1.0],
                    opacity: 0.35,
                },
                IsoLevel::opaque(120.0, [1.0, 0.8, 0.3]),
            ],
        ),
    ]
}

#[test]
fn golden_images() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let update = std::env::var_os("BTVOL_UPDATE_GOLDEN").is_some();
    let mut failures = vec![];
    for (name, bt, cam, levels) in golden_scenes() {
        let img = render_cpu(&bt, &cam, &levels, &RenderOptions::default()).unwrap();
        let path = dir.join(format!("{name}.png"));
        if update {
            std::fs::create_dir_all(&dir).unwrap();
            img.write_png(&path).unwrap();
            continue;
        }
        let (w, h, want) = btvol::render::read_png(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; regenerate with BTVOL_UPDATE_GOLDEN=1",
                path.display()
            )
        });
        assert_eq!((w, h), (img.width, img.height));
        let diffs: Vec<u8> = img
            .rgba
            .iter()
            .zip(&want)
            .map(|(a, b)| a.abs_diff(*b))
            .collect();
        let mean = diffs.iter().map(|&d| d as f64).sum::<f64>() / diffs.len() as f64;
        let within = img
            .rgba
            .chunks(4)
            .zip(want.chunks(4))
            .filter(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| x.abs_diff(*y) <= 2))
            .count() as f64
            / (w * h) as f64;
        if mean > 0.5 || within < 0.995 {
            // 3-panel diff: expected | actual | |difference| x 8.
            let out =
                std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-diff.png"));
            let (w3, mut buf) = (3 * w, vec![0u8; (12 * w * h) as usize]);
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let s = 4 * (y * w as usize + x);
                    for (panel, px) in [&want[s..s + 4], &img.rgba[s..s + 4]].iter().enumerate() {
                        buf[4 * (y * w3 as usize + panel * w as usize + x)..][..4]
                            .copy_from_slice(px);
                    }
                    let d = 4 * (y * w3 as usize + 2 * w as usize + x);
                    for k in 0..3 {
                        buf[d + k] = diffs[s + k].saturating_mul(8);
                    }
                    buf[d + 3] = 255;
                }
            }
            btvol::render::write_png(&out, w3, h, &buf).unwrap();
            failures.push(format!(
                "{name}: mean diff {mean:.3}, {:.2}% within 2/255; diff in {}",
                within * 100.0,
                out.display()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{failures:#?}\n(regenerate with BTVOL_UPDATE_GOLDEN=1 cargo test --test render golden)"
    );
}

#[test]
fn rendering_into_caller_buffers_equals_render_cpu() {
    let bt = sphere_bt();
    let levels = [IsoLevel::opaque(53.29, [0.8, 0.7, 0.6])];
    let opts = RenderOptions::default();
    for cam in cameras(96) {
        let img = render_cpu(&bt, &cam, &levels, &opts).unwrap();
        assert!(img.hit_count() > 0);
        let n = (cam.width * cam.height) as usize;
        // Longer buffers: only their start is written.
        let mut rgba = vec![7u8; 4 * n + 5];
        btvol::render::render_cpu_into(&bt, &cam, &levels, &opts, &mut rgba, None).unwrap();
        assert_eq!(&rgba[..4 * n], &img.rgba[..]);
        assert_eq!(&rgba[4 * n..], &[7u8; 5]);
        let mut depth = vec![0f32; n];
        btvol::render::render_cpu_into(&bt, &cam, &levels, &opts, &mut rgba, Some(&mut depth))
            .unwrap();
        assert_eq!(depth, img.depth);
        // Short buffers are an error, before any pixel is written.
        let mut short = vec![0u8; 4 * n - 1];
        assert!(matches!(
            btvol::render::render_cpu_into(&bt, &cam, &levels, &opts, &mut short, None),
            Err(Error::InvalidArgument(_))
        ));
        assert!(short.iter().all(|&b| b == 0));
    }
}
