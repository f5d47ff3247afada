//! Surfaces coloured by a scalar at each hit (`render_cpu_colored`): the colour map's
//! lookup, each pixel equal to the map of the scalar at the CPU renderer's own hit,
//! the plain render reproduced, cancellation, determinism across thread counts.

mod common;

use std::sync::Mutex;

use btvol::progress::Progress;
use btvol::render::{
    render_cpu, render_cpu_colored, render_cpu_colored_into, shade, trace, Camera, ColorMap,
    HitColoring, IsoLevel, RenderOptions,
};
use btvol::*;
use common::*;

/// Marschner-Lobb 24^3 (world = voxel coordinates, 0..23) convolved with Catmull-Rom:
/// shading normals from its kernel reconstruction, as users get them.
fn ml_bt() -> BtVolume {
    let vol = marschner_lobb_volume(24);
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    convolve(&vol, &filter, &ConvolveOptions::default()).unwrap()
}

fn camera(bt: &BtVolume, perspective: bool, w: u32, h: u32) -> Camera {
    let (lo, hi) = bt.world_bounds();
    Camera::framing(
        lo,
        hi,
        [-0.6, 0.5, -0.7],
        [0.0, 0.0, 1.0],
        perspective,
        w,
        h,
    )
}

#[test]
fn color_map_lookup_is_vtk_lookup_table_rule() {
    let stops = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0]];
    let map = ColorMap::from_stops(&stops, 256, [2.0, 6.0]).unwrap();
    assert_eq!(map.colors.len(), 256);
    assert_eq!(map.colors[0], stops[0]);
    assert_eq!(map.colors[255], stops[2]);
    // The middle stop lies between entries 127 and 128.
    assert!((map.colors[127][1] - 1.0).abs() < 0.01 && map.colors[127][0] < 1.0);
    // vtkLookupTable: index = (v - lo) * n / (hi - lo), truncated, clamped to the table.
    for (v, i) in [
        (2.0, 0),
        (1.0, 0),
        (f64::NEG_INFINITY, 0),
        (2.0 + 4.0 / 256.0 * 10.5, 10),
        (4.0, 128),
        (5.999, 255),
        (6.0, 255),
        (60.0, 255),
        (f64::INFINITY, 255),
    ] {
        assert_eq!(map.color(v), map.colors[i], "value {v}");
    }
    assert_eq!(map.color(f64::NAN), map.nan_color);
    // A one-entry map is one colour everywhere.
    let one = ColorMap::from_stops(&stops, 1, [0.0, 1.0]).unwrap();
    assert_eq!(one.color(0.7), stops[0]);

    for (bad, what) in [
        (ColorMap::from_stops(&stops, 8, [1.0, 1.0]), "empty range"),
        (
            ColorMap::from_stops(&stops, 8, [f64::NAN, 1.0]),
            "NaN range",
        ),
        (ColorMap::from_stops(&stops, 0, [0.0, 1.0]), "no entries"),
        (ColorMap::from_stops(&stops[..1], 8, [0.0, 1.0]), "one stop"),
        (
            ColorMap::from_stops(&[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]], 8, [0.0, 1.0]),
            "colour above 1",
        ),
    ] {
        assert!(
            matches!(bad, Err(Error::InvalidArgument(_))),
            "{what}: {bad:?}"
        );
    }
}

#[test]
fn each_pixel_is_the_map_of_the_scalar_at_its_hit() {
    let bt = ml_bt();
    let iso = 0.5;
    let levels = [IsoLevel::opaque(iso, [0.8, 0.8, 0.8])];
    let opts = RenderOptions {
        background: [0.1, 0.2, 0.3, 1.0],
        ..Default::default()
    };
    let map = ColorMap::from_stops(
        &[[0.2, 0.3, 0.9], [0.95, 0.9, 0.3], [0.8, 0.1, 0.1]],
        128,
        [0.0, 23.0],
    )
    .unwrap();
    let asked = Mutex::new(Vec::new());
    let scalar = |p: &[[f64; 3]], out: &mut [f64]| {
        for (o, q) in out.iter_mut().zip(p) {
            *o = q[2];
        }
        asked.lock().unwrap().extend_from_slice(p);
        true
    };
    let coloring = HitColoring {
        map: &map,
        scalar: &scalar,
    };
    for perspective in [false, true] {
        asked.lock().unwrap().clear();
        let cam = camera(&bt, perspective, 120, 90);
        let img =
            render_cpu_colored(&bt, &cam, &levels, &opts, &coloring, &Progress::none()).unwrap();
        let (mut hits, mut colours) = (0, std::collections::HashSet::new());
        for y in 0..cam.height {
            for x in 0..cam.width {
                let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                let mut first = None;
                trace(&bt, &ray, &[iso], 0.0, f64::INFINITY, |h| {
                    first = Some(*h);
                    false
                })
                .unwrap();
                let i = (y * cam.width + x) as usize;
                let want: [f64; 3] = match first {
                    Some(h) => {
                        hits += 1;
                        let g = bt.shading_gradient(h.position, h.gradient, opts.normals);
                        let c = map.color(h.position[2]);
                        colours.insert(c.map(f32::to_bits));
                        shade(g, ray.dir, c, &opts.shading)
                    }
                    None => [0, 1, 2].map(|k| opts.background[k] as f64),
                };
                let got = &img.rgba[4 * i..4 * i + 3];
                let want = want.map(|c| (c * 255.0).round() as u8);
                assert_eq!(got, want, "pixel ({x},{y}), perspective {perspective}");
            }
        }
        let asked = asked.lock().unwrap();
        assert_eq!(asked.len(), hits, "one scalar per hit pixel");
        assert!(hits > 1000, "{hits} hits");
        assert!(colours.len() >= 12, "{} colours used", colours.len());
        for p in asked.iter() {
            assert!(
                (bt.value(*p) - iso).abs() < 1e-6,
                "{p:?} is off the surface"
            );
        }
    }
}

#[test]
fn colouring_in_the_level_colours_reproduces_the_plain_render() {
    // Nested spheres of levels 9, 25, 49 (translucent): a scalar that gives the level
    // value at each hit and a map whose entries there are the level colours.
    let bt = sphere_bt();
    let levels = nested_sphere_levels();
    let mut colors = vec![[1.0, 0.0, 1.0]; 6];
    for l in &levels {
        colors[(l.value / 10.0) as usize] = l.color;
    }
    let map = ColorMap {
        colors,
        range: [0.0, 60.0],
        nan_color: [0.0; 3],
    };
    let scalar = |p: &[[f64; 3]], out: &mut [f64]| {
        for (o, q) in out.iter_mut().zip(p) {
            *o = sphere_field(*q);
        }
        true
    };
    let coloring = HitColoring {
        map: &map,
        scalar: &scalar,
    };
    for (perspective, supersample) in [(false, 1), (true, 2)] {
        let opts = RenderOptions {
            background: [0.1, 0.1, 0.1, 1.0],
            supersample,
            ..Default::default()
        };
        let cam = camera(&bt, perspective, 96, 80);
        let plain = render_cpu(&bt, &cam, &levels, &opts).unwrap();
        let colored =
            render_cpu_colored(&bt, &cam, &levels, &opts, &coloring, &Progress::none()).unwrap();
        assert!(
            plain == colored,
            "perspective {perspective}, supersample {supersample}: the images differ"
        );
    }
    // With reconstruction normals too (one level, one colour).
    let ml = ml_bt();
    let levels = [IsoLevel::opaque(0.5, [0.85, 0.72, 0.45])];
    let one = ColorMap {
        colors: vec![levels[0].color],
        range: [0.0, 1.0],
        nan_color: [0.0; 3],
    };
    let any = |_: &[[f64; 3]], out: &mut [f64]| {
        out.fill(0.5);
        true
    };
    let coloring = HitColoring {
        map: &one,
        scalar: &any,
    };
    let cam = camera(&ml, true, 100, 100);
    let opts = RenderOptions::default();
    let plain = render_cpu(&ml, &cam, &levels, &opts).unwrap();
    let mut rgba = vec![0; 4 * 100 * 100];
    let mut depth = vec![0.0; 100 * 100];
    render_cpu_colored_into(
        &ml,
        &cam,
        &levels,
        &opts,
        &coloring,
        &mut rgba,
        Some(&mut depth),
        &Progress::none(),
    )
    .unwrap();
    assert!(plain.rgba == rgba, "the colours differ");
    assert!(plain.depth == depth, "the depths differ");
}

#[test]
fn a_scalar_that_returns_false_cancels_and_bad_maps_are_refused() {
    let bt = sphere_bt();
    let levels = [IsoLevel::opaque(49.0, [0.8, 0.8, 0.8])];
    let cam = camera(&bt, false, 64, 64);
    let map = ColorMap::from_stops(&[[0.0; 3], [1.0; 3]], 4, [0.0, 1.0]).unwrap();
    let stop = |_: &[[f64; 3]], _: &mut [f64]| false;
    let coloring = HitColoring {
        map: &map,
        scalar: &stop,
    };
    let r = render_cpu_colored(
        &bt,
        &cam,
        &levels,
        &RenderOptions::default(),
        &coloring,
        &Progress::none(),
    );
    assert!(matches!(r, Err(Error::Cancelled)), "{r:?}");

    let bad = ColorMap {
        colors: vec![],
        range: [0.0, 1.0],
        nan_color: [0.0; 3],
    };
    let ok = |_: &[[f64; 3]], _: &mut [f64]| true;
    let r = render_cpu_colored(
        &bt,
        &cam,
        &levels,
        &RenderOptions::default(),
        &HitColoring {
            map: &bad,
            scalar: &ok,
        },
        &Progress::none(),
    );
    assert!(matches!(r, Err(Error::InvalidArgument(_))), "{r:?}");
}

#[test]
fn colored_renders_do_not_depend_on_the_thread_count() {
    let bt = ml_bt();
    let levels = [IsoLevel::opaque(0.5, [0.8, 0.8, 0.8])];
    let map = ColorMap::from_stops(&[[0.1, 0.1, 0.9], [0.9, 0.1, 0.1]], 64, [0.0, 23.0]).unwrap();
    let scalar = |p: &[[f64; 3]], out: &mut [f64]| {
        for (o, q) in out.iter_mut().zip(p) {
            *o = q[0] * q[1] / 23.0;
        }
        true
    };
    let coloring = HitColoring {
        map: &map,
        scalar: &scalar,
    };
    let cam = camera(&bt, true, 90, 70);
    let images: Vec<_> = pools()
        .iter()
        .map(|pool| {
            pool.install(|| {
                render_cpu_colored(
                    &bt,
                    &cam,
                    &levels,
                    &RenderOptions::default(),
                    &coloring,
                    &Progress::none(),
                )
                .unwrap()
            })
        })
        .collect();
    assert!(images[0] == images[1] && images[0] == images[2]);
}
