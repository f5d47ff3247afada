//! `btvol view`: the interactive viewer (feature `viewer`; src/viewer/ in the library).

use std::path::PathBuf;

use clap::ValueEnum;

use btvol::IsoChoice;

use crate::common::{parse_iso_choice, InputArgs, Res};
use crate::render::parse_size;

/// Open a window on the exact isosurface: orbit, pan, zoom, iso sliders.
///
/// Controls: left drag orbit, right/middle drag pan, wheel zoom, R reset view,
/// P orthographic/perspective, S save PNG (path printed), + / = and - move the selected
/// iso level by 1% of the range (Page Up / Page Down: 10%), 1-4 select a level,
/// C colouring (levels, depth, array), M colour map, A axes, E export the mesh (path
/// printed), O open a file (or drop one on the window), Q / Escape quit.
#[derive(clap::Args, Debug)]
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    /// Size of the surface view in pixels (the window adds the side panel).
    #[arg(long, value_name = "WxH", default_value = "640x480", value_parser = parse_size)]
    size: [u32; 2],
    /// First iso level: a value, a percentile of the data (p95) or otsu. Default: 50 for
    /// the embedded default, else otsu (Otsu's threshold of the data).
    #[arg(long, value_parser = parse_iso_choice, allow_hyphen_values = true)]
    iso: Option<IsoChoice>,
    /// Reconstruction kernel of a sampled volume (changeable in the side panel).
    #[arg(long, value_enum, default_value = btvol::defaults::KERNEL_NAME)]
    kernel: ViewKernel,
    /// Which renderer draws the surface: auto = the GPU one on a hardware adapter, the
    /// CPU ray tracer on a software one (lavapipe, llvmpipe) or where wgpu cannot run.
    #[arg(long, value_enum, default_value = "auto")]
    renderer: RendererName,
    /// Start with a perspective camera (P toggles).
    #[arg(long)]
    perspective: bool,
    /// Folder of the S screenshots (btvol-view-NNN.png).
    #[arg(long, value_name = "DIR", default_value = ".")]
    screenshot_dir: PathBuf,
    /// Colour the surface by `depth` (distance to the camera) or by the values of a
    /// second volume FILE at each hit (same world space; sampled trilinearly); `levels`:
    /// the levels' colours. C cycles in the window.
    #[arg(long, value_name = "depth|FILE")]
    color_by: Option<String>,
    /// Colour map of --color-by (M cycles in the window).
    #[arg(long, value_enum, default_value = "viridis")]
    colormap: ColormapName,
    /// Hide the orientation axes (A toggles).
    #[arg(long)]
    no_axes: bool,
    /// Path of the mesh export (E, or the side panel): .vtp, .ply, .obj or .stl.
    /// Default: next to the input, NAME_isoVALUE.vtp.
    #[arg(long, value_name = "OUT.{vtp,ply,obj,stl}")]
    export_mesh: Option<PathBuf>,
    /// Do not print a `frame` line (camera, levels, timings) after each new image.
    #[arg(long)]
    quiet: bool,
    /// Render the first frame to this PNG without opening a window (no display needed).
    #[arg(long, value_name = "OUT.png", conflicts_with = "bench")]
    headless: Option<PathBuf>,
    /// Time the render paths on the embedded default over FRAMES frames (no window; the
    /// input options and --iso do not apply).
    #[arg(long, value_name = "FRAMES", num_args = 0..=1, default_missing_value = "20",
          value_parser = clap::value_parser!(u64).range(1..=100_000),
          conflicts_with_all = ["input", "synthetic", "raw_dims", "spacing", "crop", "iso"])]
    bench: Option<u64>,
}

/// The kernels the viewer's side panel offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
enum ViewKernel {
    /// Catmull-Rom spline (interpolating cubic).
    CatmullRom,
    /// Uniform cubic B-spline.
    #[value(name = "cubic-bspline", alias = "bspline")]
    Bspline,
    /// Cubic B-spline after the interpolating prefilter (the default).
    PrefilteredBspline,
    /// Mitchell-Netravali B = C = 1/3.
    #[value(name = "mitchell-netravali", alias = "mitchell")]
    Mitchell,
    /// Gaussian, sigma 1, radius 3.
    Gaussian,
    /// Trilinear.
    Tent,
}

/// Colour maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
enum ColormapName {
    /// Perceptually uniform, dark blue to yellow (matplotlib's viridis).
    Viridis,
    /// Diverging blue - grey - red (ParaView's default "Cool to Warm").
    CoolWarm,
}

/// Renderer choices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
enum RendererName {
    /// GPU on hardware adapters, CPU on software ones.
    Auto,
    /// The wgpu renderer on any adapter (CPU only where it cannot run).
    Gpu,
    /// The CPU ray tracer.
    Cpu,
}

#[cfg(feature = "viewer")]
pub fn run(a: &Args) -> Res<()> {
    use std::sync::Arc;

    use btvol::render::NamedColorMap;
    use btvol::viewer::{
        self, ColorKind, KernelChoice, RendererChoice, ViewerOptions, ViewerSource,
    };

    use crate::common::{Input, Synthetic, DEFAULT_SIZE};

    let opts = ViewerOptions {
        size: a.size,
        renderer: match a.renderer {
            RendererName::Auto => RendererChoice::Auto,
            RendererName::Gpu => RendererChoice::Gpu,
            RendererName::Cpu => RendererChoice::Cpu,
        },
        iso: a.iso,
        kernel: match a.kernel {
            ViewKernel::CatmullRom => KernelChoice::CatmullRom,
            ViewKernel::Bspline => KernelChoice::CubicBSpline,
            ViewKernel::PrefilteredBspline => KernelChoice::PrefilteredBSpline,
            ViewKernel::Mitchell => KernelChoice::MitchellNetravali,
            ViewKernel::Gaussian => KernelChoice::Gaussian,
            ViewKernel::Tent => KernelChoice::Tent,
        },
        perspective: a.perspective,
        print_frames: !a.quiet,
        screenshot_dir: a.screenshot_dir.clone(),
        color_by: match a.color_by.as_deref() {
            None | Some("levels") => ColorKind::Levels,
            Some("depth") => ColorKind::Depth,
            Some(_) => ColorKind::Array,
        },
        color_file: a
            .color_by
            .as_deref()
            .filter(|v| !matches!(*v, "levels" | "depth"))
            .map(PathBuf::from),
        colormap: match a.colormap {
            ColormapName::Viridis => NamedColorMap::Viridis,
            ColormapName::CoolWarm => NamedColorMap::CoolWarm,
        },
        axes: !a.no_axes,
        export_path: a.export_mesh.clone(),
    };
    if let Some(f) = &opts.color_file {
        if !f.exists() {
            return Err(format!(
                "--color-by {}: no such file (give depth, levels or a volume file)",
                f.display()
            )
            .into());
        }
    }
    if let Some(frames) = a.bench {
        for line in viewer::bench(&opts, frames as usize)? {
            outln!("{line}");
        }
        return Ok(());
    }
    let i = &a.input;
    // `--synthetic bucky` (64^3) is the embedded default, with its iso level.
    let default_bucky = matches!(
        i.synthetic,
        None | Some((Synthetic::Bucky, None)) | Some((Synthetic::Bucky, Some(DEFAULT_SIZE)))
    );
    let plain = i.raw_dims.is_none() && i.spacing.is_none() && i.crop.is_none();
    let source = match &i.input {
        None if plain && default_bucky => ViewerSource::Default,
        Some(path) if plain && i.synthetic.is_none() => ViewerSource::File(path.clone()),
        _ => match i.load()? {
            Input::Bt { bt, path, .. } => {
                ViewerSource::Bt(Arc::new(*bt), path.display().to_string())
            }
            Input::Volume(vol, name) => ViewerSource::Volume(Arc::new(vol), name),
        },
    };
    match &a.headless {
        Some(out) => {
            let img = viewer::render_headless(source, opts)?;
            img.write_png(out)?;
            outln!("wrote {}", out.display());
            Ok(())
        }
        None => Ok(viewer::run(source, opts)?),
    }
}

#[cfg(not(feature = "viewer"))]
pub fn run(_: &Args) -> Res<()> {
    Err("this btvol was built without the viewer: build it with `cargo install --path . --features viewer`".into())
}
