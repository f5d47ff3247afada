//! `btvol-view`: the interactive BT isosurface viewer (feature `viewer`).
//!
//!     btvol-view [FILE] [--headless OUT.png] [--size WxH] [--cpu] [--iso V]
//!                [--kernel NAME] [--perspective] [--bench [FRAMES]]
//!
//! FILE is a volume (any format `btvol::io::read_volume` reads) or a `.btv` file; without
//! it the embedded synthetic C60 density (64^3, Catmull-Rom) is shown. The `btvol view`
//! subcommand of the CLI calls the same library functions.

use std::path::PathBuf;
use std::process::ExitCode;

use btvol::viewer::{self, KernelChoice, ViewerOptions, ViewerSource};

const USAGE: &str = "usage: btvol-view [FILE] [--headless OUT.png] [--size WxH] [--cpu] [--iso V]
                  [--kernel catmull-rom|cubic-bspline|prefiltered-bspline|mitchell|gaussian|tent]
                  [--perspective] [--screenshot-dir DIR] [--quiet] [--bench [FRAMES]]

FILE: a volume (.nrrd .nhdr .mha .mhd .nii .nii.gz .npy .npz .dx .inv3) or a .btv file;
      none: the embedded synthetic bucky 64^3 convolved with Catmull-Rom.
--headless OUT.png  render the first frame to a PNG without a display
--size WxH          size of the surface view in pixels (default 640x480)
--cpu               use the CPU ray tracer even where the GPU renderer works
--iso V             first iso level (default 50 for the embedded volume, else 40% up the range)
--bench [FRAMES]    time the render paths on the embedded default (no window)
--quiet             do not print a `frame` line after each new image

controls: left drag orbit, right/middle drag pan, wheel zoom, R reset view,
          P orthographic/perspective, S save PNG (path printed), +/= and - move the
          selected iso level by 1% of the range (Page Up/Down: 10%), 1-4 select a
          level, Q/Escape quit";

struct Args {
    source: ViewerSource,
    headless: Option<PathBuf>,
    bench: Option<usize>,
    opts: ViewerOptions,
}

fn parse_size(s: &str) -> Option<[u32; 2]> {
    let (w, h) = s.split_once(['x', 'X'])?;
    let (w, h) = (w.parse().ok()?, h.parse().ok()?);
    (w > 0 && h > 0 && w <= 16384 && h <= 16384).then_some([w, h])
}

fn parse_kernel(s: &str) -> Option<KernelChoice> {
    Some(match s {
        "catmull-rom" => KernelChoice::CatmullRom,
        "cubic-bspline" | "bspline" => KernelChoice::CubicBSpline,
        "prefiltered-bspline" => KernelChoice::PrefilteredBSpline,
        "mitchell" | "mitchell-netravali" => KernelChoice::MitchellNetravali,
        "gaussian" => KernelChoice::Gaussian,
        "tent" | "trilinear" => KernelChoice::Tent,
        _ => return None,
    })
}

fn parse(args: Vec<String>) -> Result<Args, String> {
    let mut a = Args {
        source: ViewerSource::Default,
        headless: None,
        bench: None,
        opts: ViewerOptions::default(),
    };
    let mut it = args.into_iter().peekable();
    let mut file = None;
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "-h" | "--help" => return Err(String::new()),
            "--headless" => a.headless = Some(PathBuf::from(value("--headless")?)),
            "--size" => {
                let v = value("--size")?;
                a.opts.size = parse_size(&v).ok_or(format!("bad --size {v} (want WxH)"))?;
            }
            "--cpu" => a.opts.force_cpu = true,
            "--perspective" => a.opts.perspective = true,
            "--quiet" => a.opts.print_frames = false,
            "--iso" => {
                let v = value("--iso")?;
                let iso: f64 = v.parse().map_err(|_| format!("bad --iso {v}"))?;
                if !iso.is_finite() {
                    return Err(format!("bad --iso {v}"));
                }
                a.opts.iso = Some(iso);
            }
            "--kernel" => {
                let v = value("--kernel")?;
                a.opts.kernel = parse_kernel(&v).ok_or(format!("unknown kernel {v}"))?;
            }
            "--screenshot-dir" => a.opts.screenshot_dir = PathBuf::from(value("--screenshot-dir")?),
            "--bench" => {
                let n = match it.peek().and_then(|s| s.parse::<usize>().ok()) {
                    Some(n) => {
                        it.next();
                        n.max(1)
                    }
                    None => 20,
                };
                a.bench = Some(n);
            }
            s if s.starts_with('-') => return Err(format!("unknown option {s}")),
            s => {
                if file.is_some() {
                    return Err("only one FILE".into());
                }
                file = Some(PathBuf::from(s));
            }
        }
    }
    if let Some(f) = file {
        a.source = ViewerSource::File(f);
    }
    Ok(a)
}

fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1).collect()) {
        Ok(a) => a,
        Err(e) if e.is_empty() => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("btvol-view: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let result = if let Some(frames) = args.bench {
        viewer::bench(&args.opts, frames).map(|lines| {
            for l in lines {
                println!("{l}");
            }
        })
    } else if let Some(out) = &args.headless {
        viewer::render_headless(args.source, args.opts).and_then(|img| {
            img.write_png(out)?;
            println!("wrote {}", out.display());
            Ok(())
        })
    } else {
        viewer::run(args.source, args.opts)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("btvol-view: {e}");
            ExitCode::FAILURE
        }
    }
}
