//! The viewer's renderer (the wgpu one with the CPU fallback) and its frames,
//! colour-mapped by [`crate::render::colorize`] when asked.

use std::sync::Arc;

use super::render_options;
use crate::btvolume::BtVolume;
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::render::colorize::white_levels;
use crate::render::gpu::{GpuContext, GpuRenderer};
use crate::render::{
    colorize, render_cpu_with_progress, Camera, ColorSource, Image, IsoLevel, NamedColorMap,
};
use crate::volume::SampledVolume;

/// What the surface is coloured by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColorKind {
    /// The levels' own colours.
    #[default]
    Levels,
    /// Distance to the camera (the image's depth), the map over the visible hits.
    Depth,
    /// A second volume's value at each hit ([`ViewerOptions::color_file`]), the map
    /// over its value range.
    Array,
}

impl ColorKind {
    /// `levels`, `depth` or `array` (the `color_by` field of a frame line).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ColorKind::Levels => "levels",
            ColorKind::Depth => "depth",
            ColorKind::Array => "array",
        }
    }
}

/// A colour-mapped frame: the map, and the second volume for [`ColorKind::Array`]
/// (None: coloured by depth).
#[derive(Clone, Debug)]
pub struct Coloring {
    /// The colour map.
    pub map: NamedColorMap,
    /// The second volume, with its value range.
    pub array: Option<(Arc<SampledVolume>, [f64; 2])>,
}

/// One rendered frame of the viewer.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The image shown.
    pub image: Image,
    /// Tetrahedra drawn (GPU) or active (CPU).
    pub tets: usize,
    /// The value range of the colour map, when coloured.
    pub color_range: Option<[f64; 2]>,
}

/// Renders a frame: with a [`Coloring`], the levels are drawn white and the image is
/// coloured by [`colorize`] (the map over the visible depths, or over the array's range).
pub fn render_frame(
    renderer: &mut Renderer,
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    coloring: Option<&Coloring>,
    progress: &Progress,
) -> Result<Frame> {
    let Some(c) = coloring else {
        let (image, tets) = renderer.render(bt, camera, levels, progress)?;
        return Ok(Frame {
            image,
            tets,
            color_range: None,
        });
    };
    let (mut image, tets) = renderer.render(bt, camera, &white_levels(levels), progress)?;
    let (source, range) = match &c.array {
        Some((v, r)) => (ColorSource::Array(v), Some(*r)),
        None => (ColorSource::Depth, None),
    };
    let out = colorize(&image, camera, &source, c.map, range)?;
    image.rgba = out.rgba;
    Ok(Frame {
        image,
        tets,
        color_range: Some(out.range),
    })
}

/// Reads the second volume of [`ColorKind::Array`], with its value range.
pub fn read_color_array(path: &std::path::Path) -> Result<(Arc<SampledVolume>, [f64; 2])> {
    let v = crate::io::read_volume(path, &crate::io::ReadOptions::default())?;
    let [lo, hi] = v.range();
    Ok((Arc::new(v), [lo as f64, hi as f64]))
}

/// Which renderer made an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RenderPath {
    /// The wgpu renderer.
    Gpu,
    /// The CPU ray tracer.
    Cpu,
}

impl RenderPath {
    /// `gpu` or `cpu`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            RenderPath::Gpu => "gpu",
            RenderPath::Cpu => "cpu",
        }
    }
}

/// The renderer of a worker: the wgpu one, or the CPU one.
pub enum Renderer {
    /// The wgpu renderer with its BT Volume uploaded.
    Gpu(Box<GpuRenderer>),
    /// The CPU renderer, with the last iso values and their active tetrahedra.
    Cpu(Option<(Vec<f64>, usize)>),
}

impl Renderer {
    /// The GPU renderer on `ctx` when given and it works for `bt`, else the CPU one
    /// (the reason printed on stderr). A GPU renderer that the adapter cannot run (a GL
    /// adapter without float render targets, say) is detected by an error scope around
    /// its creation, and by a panic guard where wgpu panics instead.
    #[must_use]
    pub fn new(ctx: Option<&GpuContext>, bt: &BtVolume) -> Self {
        if let Some(ctx) = ctx {
            match guarded(ctx, || GpuRenderer::new(ctx, bt)) {
                Ok(r) => return Renderer::Gpu(Box::new(r)),
                Err(e) => eprintln!(
                    "btvol view: GPU renderer unavailable on {} ({e}); using the CPU renderer",
                    ctx.adapter_name()
                ),
            }
        }
        Renderer::Cpu(None)
    }

    /// Which path this is.
    #[must_use]
    pub fn path(&self) -> RenderPath {
        match self {
            Renderer::Gpu(_) => RenderPath::Gpu,
            Renderer::Cpu(_) => RenderPath::Cpu,
        }
    }

    /// Renders; a failing GPU render switches to the CPU renderer for good. Returns the
    /// image and the number of tetrahedra drawn (GPU) or active (CPU).
    /// The CPU renderer stops when `progress` is cancelled (a GPU frame is short).
    pub fn render(
        &mut self,
        bt: &BtVolume,
        camera: &Camera,
        levels: &[IsoLevel],
        progress: &Progress,
    ) -> Result<(Image, usize)> {
        let opts = render_options();
        if let Renderer::Gpu(r) = self {
            let ctx = r.context().clone();
            match guarded(&ctx, || r.render(camera, levels, &opts)) {
                Ok(img) => return Ok((img, r.drawn_tets() as usize)),
                Err(e @ Error::InvalidArgument(_)) => return Err(e),
                Err(e) => {
                    eprintln!("btvol view: GPU render failed ({e}); using the CPU renderer");
                    *self = Renderer::Cpu(None);
                }
            }
        }
        let Renderer::Cpu(cache) = self else {
            unreachable!("GPU handled above")
        };
        let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
        let tets = match cache {
            Some((v, n)) if *v == isos => *n,
            _ => {
                let n = bt.count_active_tets(&isos)?;
                *cache = Some((isos, n));
                n
            }
        };
        Ok((
            render_cpu_with_progress(bt, camera, levels, &opts, progress)?,
            tets,
        ))
    }
}

/// Runs `f` inside a validation error scope of `ctx`'s device and a panic guard: a
/// captured validation error or a panic becomes an error.
fn guarded<T>(ctx: &GpuContext, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let scope = ctx.device().push_error_scope(wgpu::ErrorFilter::Validation);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    let captured = pollster::block_on(scope.pop());
    match (r, captured) {
        (Ok(Ok(v)), None) => Ok(v),
        (Ok(Err(e)), _) => Err(e),
        (Ok(Ok(_)), Some(e)) => {
            // wgpu's message spans lines ("Validation Error / Caused by: ..."): one line.
            let msg = e
                .to_string()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ");
            Err(Error::Unsupported(format!("wgpu: {msg}")))
        }
        (Err(_), _) => Err(Error::Unsupported("the GPU renderer panicked".into())),
    }
}
