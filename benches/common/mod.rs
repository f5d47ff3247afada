//! What the render benchmarks share: the image size from the environment, the scenes
//! (the paper's 64^3 volumes with one and three iso levels, one camera) and timing.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use btvol::io::{self, WriteOptions};

use btvol::render::{Camera, IsoLevel};
use btvol::*;

/// `WxH` from the environment variable `var`.
pub fn size_from_env(var: &str) -> Option<(u32, u32)> {
    let s = std::env::var(var).ok()?;
    let (a, b) = s.split_once('x')?;
    Some((a.parse().ok()?, b.parse().ok()?))
}

/// Timed frames per figure: BTVOL_BENCH_RUNS, default `default`.
pub fn runs(default: usize) -> usize {
    std::env::var("BTVOL_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(default)
}

/// The value of `f` and the seconds it took.
pub fn secs<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

/// One benchmark scene: a BT Volume, a roughly screen-filling camera (as in the paper's
/// table), one opaque level, three translucent ones and a level to change to.
pub struct Scene {
    pub name: &'static str,
    pub bt: BtVolume,
    pub camera: Camera,
    pub one: Vec<IsoLevel>,
    pub three: Vec<IsoLevel>,
    pub changed: Vec<IsoLevel>,
}

/// Bucky and Marschner-Lobb, 64^3, Catmull-Rom, at `w` x `h`.
pub fn scenes(w: u32, h: u32) -> Vec<Scene> {
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let colors = [[0.9, 0.5, 0.3], [0.3, 0.8, 0.4], [0.3, 0.5, 0.9]];
    [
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
    ]
    .into_iter()
    .map(|(name, vol, isos)| {
        let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
        let (lo, hi) = bt.world_bounds();
        let mut camera = Camera::framing(lo, hi, [0.4, 0.5, -0.75], [0.0, 0.0, 1.0], false, w, h);
        if let btvol::Projection::Orthographic { height } = &mut camera.projection {
            *height *= 0.75;
        }
        Scene {
            name,
            bt,
            camera,
            one: vec![IsoLevel::opaque(isos[1], colors[0])],
            three: (0..3)
                .map(|i| IsoLevel {
                    value: isos[i],
                    color: colors[i],
                    opacity: [0.3, 0.5, 1.0][i],
                })
                .collect(),
            changed: vec![IsoLevel::opaque(isos[0], colors[0])],
        }
    })
    .collect()
}

/// The load average (1, 5, 15 minutes), printed with every figure.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// vtkFlyingEdges3D's (triangles, turning rate, seconds), or None without VTK.
pub fn flying_edges(vol: &SampledVolume, iso: f64, dir: &Path) -> Option<(usize, f64, f64)> {
    let mhd = dir.join("volume.mhd");
    io::write_volume(
        &mhd,
        vol,
        &WriteOptions {
            dtype: io::DType::F32,
            ..WriteOptions::default()
        },
    )
    .ok()?;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/vtk_turning_rate.py");
    let out = Command::new("/usr/bin/python3")
        .args([script, mhd.to_str()?, &iso.to_string()])
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!("vtkFlyingEdges3D: {}", String::from_utf8_lossy(&out.stderr));
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text
        .split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect();
    (v.len() == 3).then(|| (v[0] as usize, v[1], v[2]))
}
