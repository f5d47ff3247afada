//! Scale and latency, side by side in one run: for each volume, the time from the file
//! to the first exact 800x600 image, the time of an iso change to a new image, and the
//! peak memory, for btvol on demand (the CLI's default), btvol with the whole lattice,
//! and VTK's vtkFlyingEdges3D + a render of its mesh (`scripts/vtk_first_image.py`,
//! python3-vtk9 under Xvfb). Each measurement runs in a child process (this program
//! again, or python), so its peak RSS is its own.
//!
//! Volumes: the CT head (Cranium.inv3, 256x256x108 int16, iso 300 then 1200), a 512^3
//! int16 bucky (iso 5000 then 10000; `BTVOL_SCALE_512=0` skips it) and, with
//! `BTVOL_SCALE_1024=1`, a 1024^3 uint8 bucky.
//!
//! `cargo bench --profile test --bench scale [-- NAME...]` (NAME: ct, bucky512, bucky1024;
//! `BTVOL_SCALE_DIR=dir` keeps the volumes there)

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use btvol::convolve::convolve_owned;
use btvol::io::{self, DType, ReadOptions, WriteOptions};
use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
use btvol::*;

mod common;
use common::load_average;

const SIZE: (u32, u32) = (800, 600);

/// Peak resident memory of this process, bytes.
fn peak_rss() -> usize {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<usize>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// One measurement in this process: `path`, storage, two levels. Prints
/// `first_image_s iso_change_s peak_rss_bytes bricks_held bricks cubes_made cubes
/// cubes_kept`.
fn child(path: &str, storage: &str, iso: f64, iso2: f64) {
    let t0 = Instant::now();
    let vol = io::read_volume(path, &ReadOptions::default()).expect("read");
    let t_read = t0.elapsed().as_secs_f64();
    let filter = BtFilter::new(
        defaults::KERNEL,
        FilterOptions {
            fit: defaults::FIT,
            refinement: defaults::REFINEMENT,
        },
    )
    .expect("filter");
    let opts = ConvolveOptions {
        storage: if storage == "on-demand" {
            Storage::on_demand()
        } else {
            Storage::Lattice
        },
        ..ConvolveOptions::default()
    };
    // As the CLI does: the volume is given up to the convolution.
    let bt = convolve_owned(vol, &filter, &opts, &Progress::none()).unwrap_or_else(|e| {
        eprintln!("refused: {e}");
        std::process::exit(2)
    });
    let t_convolve = t0.elapsed().as_secs_f64();
    let (lo, hi) = bt
        .active_bounds(&[iso])
        .expect("bricks")
        .unwrap_or_else(|| bt.world_bounds());
    let cam = Camera::framing(
        lo,
        hi,
        [-1.0, -0.8, -0.6],
        [0.0, 0.0, 1.0],
        false,
        SIZE.0,
        SIZE.1,
    );
    let t_bounds = t0.elapsed().as_secs_f64();
    let level = |v| [IsoLevel::opaque(v, defaults::SURFACE_COLOR)];
    let img = render_cpu(&bt, &cam, &level(iso), &RenderOptions::default()).expect("render");
    let first = t0.elapsed().as_secs_f64();
    assert!(img.hit_count() > 0, "no surface at iso {iso}");
    let t1 = Instant::now();
    render_cpu(&bt, &cam, &level(iso2), &RenderOptions::default()).expect("render");
    let change = t1.elapsed().as_secs_f64();
    let (held, bricks, cubes, kept) = bt.cache_stats().map_or((0, 0, 0, 0), |c| {
        (c.cached, c.bricks, c.cubes_made, c.cubes_kept)
    });
    // Where the first image's time went, for the next step (stderr: not parsed).
    eprintln!(
        "    {storage}: read {t_read:.2} s, convolve {:.2} s, bounds {:.2} s, render {:.2} s",
        t_convolve - t_read,
        t_bounds - t_convolve,
        first - t_bounds
    );
    let all = bt.dims().cube_count();
    println!(
        "{first} {change} {} {held} {bricks} {cubes} {all} {kept}",
        peak_rss()
    );
}

/// Runs `cmd` and parses its last line as numbers.
fn numbers(cmd: &mut Command) -> Option<Vec<f64>> {
    let out = cmd.output().ok()?;
    let err = String::from_utf8_lossy(&out.stderr);
    if !err.trim().is_empty() {
        eprintln!("  {}", err.trim());
    }
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    Some(
        text.lines()
            .last()?
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect(),
    )
}

struct Case {
    what: String,
    path: PathBuf,
    iso: f64,
    iso2: f64,
}

/// A bucky volume of `n^3` samples written as `dtype` (values scaled by `scale`).
fn bucky_file(dir: &Path, n: usize, dtype: DType, scale: f64) -> PathBuf {
    let path = dir.join(format!("bucky{n}.mhd"));
    let vol = synthetic::bucky(n).expect("bucky");
    let vol = if scale != 1.0 {
        SampledVolume::from_rows(vol.dims(), vol.transform(), |y, z, row| {
            for (x, o) in row.iter_mut().enumerate() {
                *o = (vol.data()[[z, y, x]] as f64 * scale).round();
            }
        })
        .expect("scaled")
    } else {
        vol
    };
    let opts = WriteOptions {
        dtype,
        ..WriteOptions::default()
    };
    io::write_volume(&path, &vol, &opts).expect("write");
    path
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--child") {
        let iso: f64 = args[4].parse().expect("iso");
        let iso2: f64 = args[5].parse().expect("iso2");
        child(&args[2], &args[3], iso, iso2);
        return;
    }
    let wanted: Vec<&String> = args
        .iter()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let want = |n: &str| wanted.is_empty() || wanted.iter().any(|w| *w == n);
    // BTVOL_SCALE_DIR keeps the volumes (for profiling a child run), else a temp dir.
    let temp = tempfile::tempdir().expect("temp dir");
    let keep = std::env::var_os("BTVOL_SCALE_DIR").map(PathBuf::from);
    let dir = keep.as_deref().unwrap_or(temp.path());
    let mut cases = Vec::new();
    let ct = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3";
    if want("ct") && Path::new(ct).exists() {
        // VTK reads MetaImage: the CT as int16 MetaImage for both.
        let vol = io::read_volume(ct, &ReadOptions::default()).expect("read CT");
        let path = dir.join("ct.mhd");
        let opts = WriteOptions {
            dtype: DType::I16,
            ..WriteOptions::default()
        };
        io::write_volume(&path, &vol, &opts).expect("write CT");
        cases.push(Case {
            what: "CT head 256x256x108 int16".into(),
            path,
            iso: 300.0,
            iso2: 1200.0,
        });
    }
    if want("bucky512") && std::env::var("BTVOL_SCALE_512").as_deref() != Ok("0") {
        let t = Instant::now();
        let path = bucky_file(dir, 512, DType::I16, 100.0);
        println!(
            "(made the 512^3 bucky in {:.1} s)",
            t.elapsed().as_secs_f64()
        );
        cases.push(Case {
            what: "bucky 512^3 int16".into(),
            path,
            iso: 5000.0,
            iso2: 10000.0,
        });
    }
    if want("bucky1024") && std::env::var("BTVOL_SCALE_1024").as_deref() == Ok("1") {
        let path = bucky_file(dir, 1024, DType::U8, 1.0);
        cases.push(Case {
            what: "bucky 1024^3 uint8".into(),
            path,
            iso: 50.0,
            iso2: 100.0,
        });
    }
    let me = std::env::current_exe().expect("own path");
    let vtk = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/vtk_first_image.py");
    let xvfb = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/with-xvfb.sh");
    println!(
        "scale: first {}x{} image from the file, an iso change, peak RSS; {} threads",
        SIZE.0,
        SIZE.1,
        rayon::current_num_threads()
    );
    for c in &cases {
        let p = c.path.to_str().expect("utf-8 path");
        let (iso, iso2) = (c.iso.to_string(), c.iso2.to_string());
        println!(
            "\n{} (iso {} then {}); load {}",
            c.what,
            c.iso,
            c.iso2,
            load_average()
        );
        let vtk_fig = numbers(Command::new("bash").args([
            xvfb,
            "/usr/bin/python3",
            vtk,
            p,
            &iso,
            &iso2,
            "800",
            "600",
        ]));
        let mut rows = Vec::new();
        for storage in ["on-demand", "lattice"] {
            let fig = numbers(Command::new(&me).args(["--child", p, storage, &iso, &iso2]));
            rows.push((storage, fig));
        }
        let ratio = |a: f64, k: usize| {
            vtk_fig
                .as_ref()
                .and_then(|v| v.get(k))
                .map_or(String::new(), |b| format!("({:.2}x VTK)", a / b))
        };
        if let Some(v) = &vtk_fig {
            println!(
                "  {:<32} first image {:>7.2} s   iso change {:>6.2} s   peak RSS {:>7.0} MB   {} triangles",
                "VTK FlyingEdges3D + render",
                v[0],
                v[1],
                v[2] / 1048576.0,
                v.get(3).copied().unwrap_or(0.0)
            );
        } else {
            println!("  VTK: not available (python3-vtk9 and Xvfb)");
        }
        for (storage, fig) in rows {
            match fig {
                Some(f) if f.len() >= 8 => println!(
                    "  {:<32} first image {:>7.2} s {:<12} iso change {:>6.2} s {:<12} peak RSS {:>7.0} MB {:<12}{}",
                    format!("btvol {storage}"),
                    f[0],
                    ratio(f[0], 0),
                    f[1],
                    ratio(f[1], 1),
                    f[2] / 1048576.0,
                    ratio(f[2], 2),
                    if f[4] > 0.0 {
                        format!(
                            "  {} of {} bricks; {:.1}% of the cubes made, {:.1}% kept",
                            f[3],
                            f[4],
                            100.0 * f[5] / f[6],
                            100.0 * f[7] / f[6]
                        )
                    } else {
                        String::new()
                    }
                ),
                _ => println!("  btvol {storage}: no image (above)"),
            }
        }
    }
}
