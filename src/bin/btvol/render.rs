//! `btvol render`: isosurfaces to a PNG, on the CPU (exact ray tracing) or the GPU.

use std::path::PathBuf;
use std::time::Instant;

use btvol::render::{Camera, Image, IsoLevel, RenderOptions, MAX_LEVELS};
use btvol::{render::render_cpu_with_progress, BtVolume};

use btvol::IsoChoice;

use crate::common::{
    mb, parse_color, parse_finite, parse_iso_choice, parse_vec3, resolve_isos, secs, with_bar,
    InputArgs, KernelArgs, Res,
};

/// One `--iso` argument: a level (value, percentile or Otsu), optionally a colour and
/// an opacity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsoSpec {
    value: IsoChoice,
    color: Option<[f32; 3]>,
    opacity: Option<f32>,
}

/// Parses `V[:#rrggbb[:opacity]]`, `V` a value, a percentile (`p95`) or `otsu`.
pub fn parse_iso(s: &str) -> std::result::Result<IsoSpec, String> {
    let mut it = s.split(':');
    let value = parse_iso_choice(it.next().unwrap_or(""))?;
    let color = it.next().map(parse_color).transpose()?;
    let opacity = it
        .next()
        .map(|o| {
            parse_finite(o)
                .ok()
                .filter(|v| (0.0..=1.0).contains(v))
                .map(|v| v as f32)
                .ok_or_else(|| format!("opacity '{o}' must be a number in [0, 1]"))
        })
        .transpose()?;
    if it.next().is_some() {
        return Err(format!(
            "'{s}' has more than 3 fields (V[:#rrggbb[:opacity]])"
        ));
    }
    Ok(IsoSpec {
        value,
        color,
        opacity,
    })
}

/// Parses `WxH`.
pub fn parse_size(s: &str) -> std::result::Result<[u32; 2], String> {
    let bad = || format!("'{s}' is not an image size of the form WIDTHxHEIGHT");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let p = |t: &str| t.trim().parse::<u32>().ok().filter(|&v| v >= 1);
    Ok([p(w).ok_or_else(bad)?, p(h).ok_or_else(bad)?])
}

use btvol::defaults::{LEVEL_COLORS as PALETTE, SEE_THROUGH};

/// Camera and image options.
#[derive(clap::Args, Clone, Debug)]
pub struct ViewArgs {
    /// Image size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1600x1200", value_parser = parse_size, help_heading = "View")]
    pub size: [u32; 2],
    /// Viewing direction (from the eye towards the volume's centre).
    #[arg(long, value_name = "X,Y,Z", default_value = "-1,-0.8,-0.6", value_parser = parse_vec3, allow_hyphen_values = true, help_heading = "View")]
    pub view: [f64; 3],
    /// Up direction [default: 0,0,1, or 0,1,0 when the view is along z].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, help_heading = "View")]
    pub up: Option<[f64; 3]>,
    /// Perspective projection (30 degree field of view) instead of orthographic.
    #[arg(long, help_heading = "View")]
    pub perspective: bool,
    /// Magnification (> 0): 1 frames the box of the cubes the surfaces pass through.
    #[arg(long, default_value_t = 1.0, value_parser = parse_finite, help_heading = "View")]
    pub zoom: f64,
    /// Rays per pixel edge, 1..=8 (S^2 rays per pixel, averaged).
    #[arg(long, default_value_t = 1, help_heading = "View")]
    pub supersample: u32,
    /// Background colour.
    #[arg(long, value_name = "#RRGGBB", default_value = btvol::defaults::BACKGROUND_HEX, value_parser = parse_color, help_heading = "View")]
    pub background: [f32; 3],
}

impl ViewArgs {
    /// The camera framing the part of `bt` where the surfaces of `isos` can be (the
    /// whole volume when there are none).
    pub fn camera(&self, bt: &BtVolume, isos: &[f64]) -> Res<Camera> {
        if self.zoom <= 0.0 {
            return Err(format!("--zoom {} must be > 0", self.zoom).into());
        }
        if self.view.iter().all(|&v| v == 0.0) {
            return Err("--view must not be zero".into());
        }
        let up = self.up.unwrap_or_else(|| {
            let n = self.view.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (self.view[2] / n).abs() > 0.99 {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            }
        });
        let (lo, hi) = bt.active_bounds(isos)?.unwrap_or_else(|| bt.world_bounds());
        let [w, h] = self.size;
        let mut cam = Camera::framing(lo, hi, self.view, up, self.perspective, w, h);
        cam.zoom(self.zoom);
        cam.validate()?;
        Ok(cam)
    }

    /// Render options.
    #[must_use]
    pub fn options(&self) -> RenderOptions {
        let [r, g, b] = self.background;
        RenderOptions {
            background: [r, g, b, 1.0],
            supersample: self.supersample,
            ..RenderOptions::default()
        }
    }
}

/// Render isosurfaces of a BT Volume (or of a volume, convolved on the fly) to a PNG.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    /// Output PNG file.
    #[arg(short, long, value_name = "OUT.png")]
    output: PathBuf,
    /// An isosurface: level (a value, a percentile of the data such as p95, or otsu),
    /// colour and opacity (repeat for up to 4). Default: 50 for the bucky default, else
    /// otsu (Otsu's threshold of the data).
    #[arg(long, value_name = "V[:#RRGGBB[:OPACITY]]", value_parser = parse_iso, allow_hyphen_values = true)]
    iso: Vec<IsoSpec>,
    #[command(flatten)]
    view: ViewArgs,
    /// Render on the GPU (wgpu: Vulkan, else GL; a software adapter such as lavapipe counts).
    #[arg(long)]
    gpu: bool,
    #[command(flatten)]
    kernel: KernelArgs,
}

/// The iso levels of `specs` (their values `values`, resolved against the data) with
/// their colours and opacities filled in; one default level when `specs` is empty.
pub fn levels(specs: &[IsoSpec], values: &[f64]) -> Res<Vec<IsoLevel>> {
    if specs.len() > MAX_LEVELS {
        return Err(format!(
            "{} --iso levels given, at most {MAX_LEVELS} are supported",
            specs.len()
        )
        .into());
    }
    let top = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok(values
        .iter()
        .enumerate()
        .map(|(i, &value)| {
            let s = specs.get(i);
            IsoLevel {
                value,
                color: s.and_then(|s| s.color).unwrap_or(PALETTE[i]),
                opacity: s.and_then(|s| s.opacity).unwrap_or(if value == top {
                    1.0
                } else {
                    SEE_THROUGH
                }),
            }
        })
        .collect())
}

/// Runs the subcommand.
pub fn run(a: &Args) -> Res<()> {
    let (bt, meta) = a.input.load_bt(&a.kernel)?;
    let choices: Vec<IsoChoice> = a.iso.iter().map(|s| s.value).collect();
    let levels = levels(&a.iso, &resolve_isos(&bt, &meta, &choices))?;
    let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
    // On demand, framing the surface makes its bricks (the render then reuses them).
    let t = Instant::now();
    let camera = a.view.camera(&bt, &isos)?;
    let bricks_took = t.elapsed();
    let framing_made = bt.cache_stats().map_or(0, |c| c.made);
    let opts = RenderOptions {
        normals: a.kernel.normals(),
        ..a.view.options()
    };
    let (img, how, took) = if a.gpu {
        render_gpu(&bt, &camera, &levels, &opts)?
    } else {
        let t = Instant::now();
        let img = with_bar(
            format!("rendering {}x{}", camera.width, camera.height),
            |p| render_cpu_with_progress(&bt, &camera, &levels, &opts, p),
        )?;
        let threads = rayon::current_num_threads();
        (img, format!("CPU, {threads} threads"), t.elapsed())
    };
    img.write_png(&a.output)
        .map_err(|e| format!("{}: {e}", a.output.display()))?;
    if img.hit_count() == 0 {
        let [lo, hi] = bt.value_range();
        eprintln!(
            "btvol: warning: no surface in the image at iso {} (values span [{lo}, {hi}]; \
             try --iso otsu or a percentile such as --iso p90)",
            isos.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(c) = bt.cache_stats() {
        outln!(
            "on demand: {} of {} bricks hold ordinates ({} cubes kept of {} made, {:.1} MB), \
             {} made to frame the surface in {}",
            c.cached,
            c.bricks,
            c.cubes_kept,
            c.cubes_made,
            mb(c.cached_bytes),
            framing_made,
            secs(bricks_took)
        );
    }
    let isos: Vec<String> = isos.iter().map(|v| v.to_string()).collect();
    outln!(
        "rendered {}x{} (iso {}) in {} ({how}); {:.1}% of pixels hit; wrote {}",
        img.width,
        img.height,
        isos.join(", "),
        secs(took),
        100.0 * img.hit_count() as f64 / (img.width as f64 * img.height as f64),
        a.output.display()
    );
    Ok(())
}

#[cfg(feature = "gpu")]
fn render_gpu(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
) -> Res<(Image, String, std::time::Duration)> {
    use btvol::render::gpu::{GpuContext, GpuRenderer};
    let t = Instant::now();
    let ctx = GpuContext::new().map_err(|e| format!("--gpu: {e}"))?;
    let mut r = GpuRenderer::new(&ctx, bt)?;
    let setup = t.elapsed();
    let t = Instant::now();
    let img = r.render(camera, levels, opts)?;
    let took = t.elapsed();
    let how = format!(
        "GPU {}, device setup {}; the frame includes uploading the {} cubes that can hold the levels ({:.1} MB), {} tetrahedra drawn",
        ctx.adapter_name(),
        secs(setup),
        r.pool_cubes().0,
        r.pool_bytes() as f64 / 1e6,
        r.drawn_tets(),
    );
    Ok((img, how, took))
}

#[cfg(not(feature = "gpu"))]
fn render_gpu(
    _: &BtVolume,
    _: &Camera,
    _: &[IsoLevel],
    _: &RenderOptions,
) -> Res<(Image, String, std::time::Duration)> {
    Err("--gpu: this btvol was built without the `gpu` feature".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_and_size_parsers() {
        let s = parse_iso("-500:#ff0000:0.5").unwrap();
        assert_eq!(s.value, IsoChoice::Value(-500.0));
        assert_eq!(parse_iso("p95").unwrap().value, IsoChoice::Percentile(95.0));
        assert_eq!(parse_iso("otsu:#00ff00").unwrap().value, IsoChoice::Otsu);
        assert_eq!(s.color, Some([1.0, 0.0, 0.0]));
        assert_eq!(s.opacity, Some(0.5));
        assert_eq!(parse_iso("3").unwrap().color, None);
        assert!(parse_iso("3:#ff0000:2").is_err());
        assert!(parse_iso("x").is_err());
        assert!(parse_iso("1:#ffffff:1:9").is_err());
        assert_eq!(parse_size("640x480"), Ok([640, 480]));
        assert!(parse_size("640").is_err());
        assert!(parse_size("0x480").is_err());
        let l = levels(
            &[parse_iso("1").unwrap(), parse_iso("2").unwrap()],
            &[1.0, 2.0],
        )
        .unwrap();
        assert_eq!((l[0].opacity, l[1].opacity), (SEE_THROUGH, 1.0));
    }
}
