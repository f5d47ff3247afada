//! The interactive viewer (feature `viewer`): a winit window with an egui side panel
//! showing the exact BT isosurface.
//!
//! One mechanism for both renderers: every frame of the surface is an [`Image`], made by
//! the wgpu renderer ([`GpuRenderer`]) or by [`render_cpu`] (see [`RendererChoice`]: by
//! default the CPU one on software adapters and wherever the wgpu one cannot run), on a
//! worker thread; the image is
//! uploaded as an egui texture and drawn 1:1 in the central panel. While the view moves,
//! a renderer whose full frames are slow (always the CPU one) draws at a quarter of the
//! resolution, and at full resolution once the view is still.
//!
//! The window redraws only when something changes (`ControlFlow::Wait`; input, egui's
//! repaint requests and finished background work wake it). After each new image it
//! prints one `frame` line on stdout (see [`FrameInfo::line`]) with the camera, the iso
//! levels and the figures, so that scripts and tests can reproduce the image with
//! [`render_cpu`].
//!
//! Colouring by depth or by a second volume is a post-pass over the image, the same for
//! both renderers ([`crate::render::colorize`], see [`render_frame`]); the scalar bar
//! and the orientation axes are drawn over the view by egui.
//!
//! Controls: left drag orbits, right or middle drag pans, the wheel zooms; keys `R`
//! reset the view, `P` toggles orthographic / perspective, `S` writes the current image
//! as PNG (and prints its path), `+` / `=` and `-` move the selected iso level by 1% of
//! the value range (`Page Up` / `Page Down`: 10%), `1`..`4` select a level, `C` cycles
//! the colouring (levels, depth, the second array), `M` the colour map, `A` toggles
//! the axes, `E` exports the mesh of the levels (to the path of the side panel), `O`
//! opens the file browser (files can also be dropped onto the window), `Q` / `Escape`
//! quit.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use crate::btvolume::BtVolume;
use crate::convolve::{convolve_with_progress, ConvolveOptions};
use crate::error::Result;
use crate::kernel::{BtFilter, FilterOptions, Kernel};
use crate::progress::Progress;
use crate::render::gpu::GpuContext;
use crate::render::{Image, IsoLevel, NamedColorMap, RenderOptions, MAX_LEVELS};
use crate::volume::SampledVolume;

mod app;
mod frame;
mod renderer;
pub mod view;

pub use frame::FrameInfo;
pub use renderer::{
    read_color_array, render_frame, ColorKind, Coloring, Frame, RenderPath, Renderer,
};
pub use view::ViewState;

/// Edge of the embedded default volume (the synthetic C60 "bucky" density).
pub const DEFAULT_EDGE: usize = 64;

/// Iso value of the embedded default.
pub const DEFAULT_ISO: f64 = crate::synthetic::BUCKY_ISO;

/// What the viewer shows.
#[derive(Clone, Debug, Default)]
pub enum ViewerSource {
    /// The embedded synthetic C60 density, 64^3, convolved with the chosen kernel.
    #[default]
    Default,
    /// A volume file ([`crate::io::read_volume`]) or a `.btv` file ([`crate::io::load_btv`]).
    File(PathBuf),
    /// A sampled volume already in memory, with a name for the title.
    Volume(Arc<SampledVolume>, String),
    /// A BT Volume already in memory (no re-convolution), with a name for the title.
    Bt(Arc<BtVolume>, String),
}

impl ViewerSource {
    /// A short name for the title and messages.
    #[must_use]
    pub fn name(&self) -> String {
        match self {
            ViewerSource::Default => format!("synthetic bucky {DEFAULT_EDGE}^3"),
            ViewerSource::File(p) => p.display().to_string(),
            ViewerSource::Volume(_, n) | ViewerSource::Bt(_, n) => n.clone(),
        }
    }
}

/// The reconstruction kernels offered in the side panel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum KernelChoice {
    /// Catmull-Rom (interpolating cubic).
    CatmullRom,
    /// Uniform cubic B-spline (smooths).
    CubicBSpline,
    /// Cubic B-spline after the interpolating prefilter (the default,
    /// [`crate::defaults::KERNEL`]).
    #[default]
    PrefilteredBSpline,
    /// Mitchell-Netravali, B = C = 1/3.
    MitchellNetravali,
    /// Gaussian, sigma 1 voxel, radius 3.
    Gaussian,
    /// Trilinear (tent).
    Tent,
}

impl KernelChoice {
    /// Every choice, in the order of the side panel. (A function, not an associated
    /// constant: cbindgen would export the type into the C header for one.)
    #[must_use]
    pub fn all() -> [KernelChoice; 6] {
        [
            KernelChoice::CatmullRom,
            KernelChoice::CubicBSpline,
            KernelChoice::PrefilteredBSpline,
            KernelChoice::MitchellNetravali,
            KernelChoice::Gaussian,
            KernelChoice::Tent,
        ]
    }

    /// The kernel.
    #[must_use]
    pub fn kernel(self) -> Kernel {
        match self {
            KernelChoice::CatmullRom => Kernel::CatmullRom,
            KernelChoice::CubicBSpline => Kernel::CubicBSpline,
            KernelChoice::PrefilteredBSpline => Kernel::PrefilteredBSpline,
            KernelChoice::MitchellNetravali => Kernel::MitchellNetravali {
                b: crate::defaults::MITCHELL_BC.0,
                c: crate::defaults::MITCHELL_BC.1,
            },
            KernelChoice::Gaussian => Kernel::Gaussian {
                sigma: crate::defaults::GAUSSIAN_SIGMA,
                radius: crate::defaults::GAUSSIAN_RADIUS,
            },
            KernelChoice::Tent => Kernel::Tent,
        }
    }

    /// The label of the side panel.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            KernelChoice::CatmullRom => "Catmull-Rom",
            KernelChoice::CubicBSpline => "cubic B-spline",
            KernelChoice::PrefilteredBSpline => "prefiltered B-spline",
            KernelChoice::MitchellNetravali => "Mitchell-Netravali 1/3",
            KernelChoice::Gaussian => "Gaussian sigma 1",
            KernelChoice::Tent => "trilinear (tent)",
        }
    }
}

/// Which renderer draws the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RendererChoice {
    /// The wgpu renderer on a hardware GPU; the CPU ray tracer on a software adapter
    /// (lavapipe runs the per-tetrahedron shaders on the CPU cores, 20-280x slower
    /// than the ray tracer there) and where the wgpu renderer cannot run.
    #[default]
    Auto,
    /// The wgpu renderer on any adapter, software ones included (still the CPU ray
    /// tracer where the wgpu renderer cannot run).
    Gpu,
    /// The CPU ray tracer.
    Cpu,
}

impl RendererChoice {
    /// Whether to use the wgpu renderer on `ctx`; prints the reason when not.
    #[must_use]
    pub fn wants_gpu(self, ctx: &GpuContext) -> bool {
        match self {
            RendererChoice::Cpu => false,
            RendererChoice::Gpu => true,
            RendererChoice::Auto if ctx.is_software() => {
                eprintln!(
                    "btvol view: {} is a software adapter: using the CPU renderer (faster there; --renderer gpu to use it anyway)",
                    ctx.adapter_name()
                );
                false
            }
            RendererChoice::Auto => true,
        }
    }
}

/// Options of [`run`] and [`render_headless`].
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    /// Size of the surface view in pixels (the window adds the side panel to its width).
    pub size: [u32; 2],
    /// Which renderer draws the surface.
    pub renderer: RendererChoice,
    /// First iso level; None: [`DEFAULT_ISO`] for the embedded default, else
    /// [`crate::iso::default_iso`] (Otsu's threshold of the data).
    pub iso: Option<crate::iso::IsoChoice>,
    /// Reconstruction kernel of sampled volumes.
    pub kernel: KernelChoice,
    /// Start with a perspective camera (else orthographic).
    pub perspective: bool,
    /// Print a `frame` line on stdout after each new image.
    pub print_frames: bool,
    /// Folder of the `S` screenshots.
    pub screenshot_dir: PathBuf,
    /// What the surface is coloured by first.
    pub color_by: ColorKind,
    /// The second volume of [`ColorKind::Array`] (same world space as the shown one).
    pub color_file: Option<PathBuf>,
    /// The colour map.
    pub colormap: NamedColorMap,
    /// Draw the orientation axes.
    pub axes: bool,
    /// The path the mesh export writes (None: next to the source, see [`export_path`]).
    pub export_path: Option<PathBuf>,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        Self {
            size: [640, 480],
            renderer: RendererChoice::Auto,
            iso: None,
            kernel: KernelChoice::default(),
            perspective: false,
            print_frames: true,
            screenshot_dir: PathBuf::from("."),
            color_by: ColorKind::Levels,
            color_file: None,
            colormap: NamedColorMap::default(),
            axes: true,
            export_path: None,
        }
    }
}

/// Background colour of the surface view.
pub const BACKGROUND: [f32; 4] = {
    let [r, g, b] = crate::defaults::BACKGROUND;
    [r, g, b, 1.0]
};

/// Default colours of iso levels 1..=4: the palette of `btvol render` and the Python
/// module ([`crate::defaults::LEVEL_COLORS`]).
pub const LEVEL_COLORS: [[f32; 3]; MAX_LEVELS] = crate::defaults::LEVEL_COLORS;

/// The render options of the viewer (the CPU renderer's defaults on [`BACKGROUND`]).
#[must_use]
pub fn render_options() -> RenderOptions {
    RenderOptions {
        background: BACKGROUND,
        ..RenderOptions::default()
    }
}

/// What was loaded: the BT Volume, and the samples when it can be re-convolved.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The BT Volume shown.
    pub bt: Arc<BtVolume>,
    /// The samples (None for a `.btv` or a BT Volume source).
    pub volume: Option<Arc<SampledVolume>>,
    /// The kernel's name (from the file for `.btv`).
    pub kernel: String,
    /// Milliseconds spent reading and convolving.
    pub ms: f64,
}

/// What a source holds: samples to convolve, or a BT Volume with its kernel's name.
#[derive(Clone, Debug)]
pub enum SourceData {
    /// Samples (re-convolvable with any kernel).
    Samples(Arc<SampledVolume>),
    /// A BT Volume (from a `.btv` file: the kernel recorded there).
    Bt(Arc<BtVolume>, String),
}

/// Reads the source's samples, or its BT Volume (with the kernel name of a `.btv` file).
pub fn read_source(source: &ViewerSource) -> Result<SourceData> {
    Ok(match source {
        ViewerSource::Default => {
            SourceData::Samples(Arc::new(crate::synthetic::bucky(DEFAULT_EDGE)?))
        }
        ViewerSource::File(p) if crate::io::is_btv_file(p) => {
            let (bt, meta) = crate::io::load_btv(p)?;
            let k = if meta.kernel.is_empty() {
                "from file".to_string()
            } else {
                meta.kernel
            };
            SourceData::Bt(Arc::new(bt), k)
        }
        ViewerSource::File(p) => SourceData::Samples(Arc::new(crate::io::read_volume(
            p,
            &crate::io::ReadOptions::default(),
        )?)),
        ViewerSource::Volume(v, _) => SourceData::Samples(v.clone()),
        ViewerSource::Bt(bt, _) => SourceData::Bt(bt.clone(), "given".to_string()),
    })
}

/// Convolves `volume` with `kernel` (default filter options) on demand (bricks made as
/// the renderer reaches them; the GPU renderer makes the cubes of its levels), reporting
/// progress in [0, 1].
pub fn convolve_volume(
    volume: &SampledVolume,
    kernel: KernelChoice,
    progress: &Progress,
) -> Result<BtVolume> {
    let filter = BtFilter::new(
        kernel.kernel(),
        FilterOptions {
            fit: crate::defaults::FIT,
            refinement: crate::defaults::REFINEMENT,
        },
    )?;
    let opts = ConvolveOptions {
        storage: crate::convolve::Storage::on_demand(),
        ..ConvolveOptions::default()
    };
    convolve_with_progress(volume, &filter, &opts, progress)
}

/// Reads and convolves the source (what the viewer does on a background thread).
pub fn load(source: &ViewerSource, kernel: KernelChoice, progress: &Progress) -> Result<Loaded> {
    let t0 = Instant::now();
    let (bt, volume, kernel_name) = match read_source(source)? {
        SourceData::Bt(bt, k) => (bt, None, k),
        SourceData::Samples(v) => (
            Arc::new(convolve_volume(&v, kernel, progress)?),
            Some(v),
            kernel.kernel().name(),
        ),
    };
    Ok(Loaded {
        bt,
        volume,
        kernel: kernel_name,
        ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}

/// The first iso level of a source: `iso` (resolved against the data), else
/// [`DEFAULT_ISO`] for the embedded default, else [`crate::iso::default_iso`].
#[must_use]
pub fn first_iso(source: &ViewerSource, bt: &BtVolume, iso: Option<crate::iso::IsoChoice>) -> f64 {
    match (iso, source) {
        (None, ViewerSource::Default) => DEFAULT_ISO,
        (None, _) => crate::iso::default_iso(bt),
        (Some(c), _) => crate::iso::resolve_isos(bt, &[c])[0],
    }
}

/// The sRGB bytes a fully lit surface of colour `c` gets in the image (the renderers
/// write `c * 255`, rounded): what the colour swatch shows.
#[must_use]
pub fn color_to_srgb8(c: [f32; 3]) -> [u8; 3] {
    // In f64, as the renderers shade.
    c.map(|v| (v.clamp(0.0, 1.0) as f64 * 255.0).round() as u8)
}

/// The level colour of picked sRGB bytes (inverse of [`color_to_srgb8`]).
#[must_use]
pub fn srgb8_to_color(c: [u8; 3]) -> [f32; 3] {
    c.map(|v| v as f32 / 255.0)
}

/// The default path of the mesh export: next to a file source (in `dir` for other
/// sources), `<name>_iso<value>[_<value>...].vtp`.
#[must_use]
pub fn export_path(source: &ViewerSource, levels: &[IsoLevel], dir: &std::path::Path) -> PathBuf {
    let (folder, stem) = match source {
        ViewerSource::File(p) => {
            let name = p
                .file_name()
                .map_or("volume".into(), |n| n.to_string_lossy());
            // Strip the volume extension (two parts for .nii.gz).
            let stem = name
                .strip_suffix(".gz")
                .unwrap_or(&name)
                .rsplit_once('.')
                .map_or(name.to_string(), |(s, _)| s.to_string());
            let folder = p.parent().map_or(PathBuf::from("."), |d| d.to_path_buf());
            (folder, stem)
        }
        ViewerSource::Default => (dir.to_path_buf(), "bucky".to_string()),
        ViewerSource::Volume(_, n) | ViewerSource::Bt(_, n) => {
            let n: String = n
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            (dir.to_path_buf(), n)
        }
    };
    let values: Vec<String> = levels
        .iter()
        .map(|l| {
            let v = format!("{:.4}", l.value);
            let v = v.trim_end_matches('0').trim_end_matches('.');
            v.to_string()
        })
        .collect();
    folder.join(format!("{stem}_iso{}.vtp", values.join("_")))
}

/// The iso levels the viewer starts with.
#[must_use]
pub fn first_levels(iso: f64) -> Vec<IsoLevel> {
    vec![IsoLevel::opaque(iso, LEVEL_COLORS[0])]
}

/// The level "add level" makes: a see-through surface outside the ones shown, so that
/// it is seen in front of them. Outside is where the volume's box corners are: towards
/// lower values when they lie below the existing levels (density-like data: CT, MRI,
/// the bucky), towards higher ones otherwise; 15% of `range` beyond the outermost level,
/// kept inside `range`.
#[must_use]
pub fn added_level(bt: &BtVolume, levels: &[IsoLevel], range: [f64; 2]) -> IsoLevel {
    let (lo, hi) = bt.world_bounds();
    let (tr, extent) = (bt.transform(), bt.extent_voxels());
    // Just inside the grid's corners (of a rotated grid: its own, not its world box's).
    let corners: f64 = (0..8)
        .map(|i| {
            let f = |a: usize| if i >> a & 1 == 1 { 0.999 } else { 0.001 };
            let p = if tr.is_axis_aligned() {
                std::array::from_fn(|a| lo[a] + f(a) * (hi[a] - lo[a]))
            } else {
                tr.to_world(std::array::from_fn(|a| f(a) * extent[a]))
            };
            bt.value(p)
        })
        .sum::<f64>()
        / 8.0;
    let values = levels.iter().map(|l| l.value);
    let (min, max) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let step = 0.15 * (range[1] - range[0]);
    let value = if levels.is_empty() {
        0.5 * (range[0] + range[1])
    } else if corners < min {
        // Outside lies below: the new surface encloses the others.
        (min - step).max(range[0] + 0.5 * (min - range[0]))
    } else {
        (max + step).min(range[1] - 0.5 * (range[1] - max))
    };
    IsoLevel {
        value,
        color: LEVEL_COLORS[levels.len().min(MAX_LEVELS - 1)],
        opacity: crate::defaults::SEE_THROUGH,
    }
}

/// Renders the viewer's first image without a display: the same source, kernel, iso,
/// camera (at [`ViewerOptions::size`]) and renderer choice as [`run`]'s first frame
/// (on the first adapter wgpu finds, following [`ViewerOptions::renderer`]). Prints its `frame` line
/// when [`ViewerOptions::print_frames`] is set.
pub fn render_headless(source: ViewerSource, opts: ViewerOptions) -> Result<Image> {
    let loaded = load(&source, opts.kernel, &Progress::none())?;
    let bt = &loaded.bt;
    let ctx = if opts.renderer == RendererChoice::Cpu {
        None
    } else {
        match GpuContext::new() {
            Ok(c) => Some(c).filter(|c| opts.renderer.wants_gpu(c)),
            Err(e) => {
                eprintln!("btvol view: {e}; using the CPU renderer");
                None
            }
        }
    };
    let mut renderer = Renderer::new(ctx.as_ref(), bt);
    let view = ViewState::new(bt, opts.size, opts.perspective);
    let levels = first_levels(first_iso(&source, bt, opts.iso));
    let coloring = headless_coloring(&opts)?;
    let t0 = Instant::now();
    let frame = render_frame(
        &mut renderer,
        bt,
        &view.camera,
        &levels,
        coloring.as_ref(),
        &Progress::none(),
    )?;
    let info = FrameInfo {
        frame: 1,
        full: true,
        path: renderer.path(),
        rect: [0, 0, opts.size[0], opts.size[1]],
        camera: view.camera,
        levels,
        render_ms: t0.elapsed().as_secs_f64() * 1e3,
        latency_ms: 0.0,
        tets: frame.tets,
        total_tets: 6 * bt.dims().cube_count(),
        color: coloring
            .as_ref()
            .zip(frame.color_range)
            .map(|(c, r)| (opts.color_by, c.map, r)),
        overlays: [None, None],
    };
    if opts.print_frames {
        println!("{}", info.line());
    }
    Ok(frame.image)
}

/// The colouring of [`ViewerOptions::color_by`] (the array read now).
fn headless_coloring(opts: &ViewerOptions) -> Result<Option<Coloring>> {
    Ok(match opts.color_by {
        ColorKind::Levels => None,
        ColorKind::Depth => Some(Coloring {
            map: opts.colormap,
            array: None,
        }),
        ColorKind::Array => {
            let path = opts
                .color_file
                .as_ref()
                .ok_or_else(|| crate::error::invalid("colouring by an array needs its file"))?;
            Some(Coloring {
                map: opts.colormap,
                array: Some(read_color_array(path)?),
            })
        }
    })
}

/// Opens the viewer window and runs until it is closed (`Q`, `Escape` or the window's
/// close button). Needs a display (X11, or Wayland through XWayland) and a wgpu adapter
/// that can present to it (Vulkan or GL; Mesa's lavapipe and llvmpipe count); the surface
/// itself falls back to the CPU renderer where the wgpu renderer is unavailable.
pub fn run(source: ViewerSource, opts: ViewerOptions) -> Result<()> {
    app::run(source, opts)
}

/// Timings of the render paths on the embedded default without a window (the figures
/// of the README): frames while orbiting and the time from an iso change to its image.
pub fn bench(opts: &ViewerOptions, frames: usize) -> Result<Vec<String>> {
    let loaded = load(&ViewerSource::Default, opts.kernel, &Progress::none())?;
    let bt = &loaded.bt;
    let mut out = vec![format!(
        "embedded default: bucky {DEFAULT_EDGE}^3, {} convolution {:.0} ms, view {}x{}",
        loaded.kernel, loaded.ms, opts.size[0], opts.size[1]
    )];
    let mut paths: Vec<(String, Renderer)> = Vec::new();
    if opts.renderer != RendererChoice::Cpu {
        match GpuContext::new() {
            Ok(ctx) => {
                let name = ctx.adapter_name();
                paths.push((format!("gpu {name}"), Renderer::new(Some(&ctx), bt)));
            }
            Err(e) => out.push(format!("gpu: {e}")),
        }
    }
    paths.push(("cpu".into(), Renderer::Cpu(None)));
    for (name, mut r) in paths {
        for coarse in [false, true] {
            if r.path() == RenderPath::Gpu && coarse {
                continue;
            }
            let mut view = ViewState::new(bt, opts.size, opts.perspective);
            let mut levels = first_levels(DEFAULT_ISO);
            let scale = if coarse { view::COARSE } else { 1 };
            let frame = |r: &mut Renderer, view: &ViewState, levels: &[IsoLevel]| {
                r.render(
                    bt,
                    &view::scaled(&view.camera, scale),
                    levels,
                    &Progress::none(),
                )
            };
            // Warm-up (pipelines, culling), then orbit.
            frame(&mut r, &view, &levels)?;
            let t0 = Instant::now();
            for _ in 0..frames {
                view.orbit_pixels(12.0, 4.0);
                frame(&mut r, &view, &levels)?;
            }
            let orbit = t0.elapsed().as_secs_f64() * 1e3 / frames as f64;
            let t0 = Instant::now();
            let steps = frames.max(2);
            for i in 0..steps {
                levels[0].value = DEFAULT_ISO + if i % 2 == 0 { 2.55 } else { -2.55 };
                frame(&mut r, &view, &levels)?;
            }
            let iso = t0.elapsed().as_secs_f64() * 1e3 / steps as f64;
            let res = if coarse { "1/4 res" } else { "full res" };
            out.push(format!(
                "{name} {res}: {orbit:.1} ms per frame while orbiting, {iso:.1} ms from iso change to image"
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ball: |p - c| on a 9^3 grid, so higher values lie outside (or, negated,
    /// inside, like density).
    fn ball(sign: f64) -> BtVolume {
        crate::fit::fit(
            &|p| sign * ((p[0] - 4.0).powi(2) + (p[1] - 4.2).powi(2) + (p[2] - 3.9).powi(2)).sqrt(),
            &crate::fit::Grid {
                transform: crate::WorldTransform::default(),
                voxels: [8, 8, 8],
            },
            &crate::fit::FitOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn an_added_level_lies_outside_the_shown_ones_and_is_see_through() {
        let range = [-10.0, 10.0];
        // Density-like (higher inside): the new surface has a lower value.
        let density = ball(-1.0);
        let shown = [IsoLevel::opaque(-2.0, LEVEL_COLORS[0])];
        let added = added_level(&density, &shown, range);
        assert!(added.value < -2.0 && added.value >= range[0], "{added:?}");
        assert_eq!(
            (added.opacity, added.color),
            (crate::defaults::SEE_THROUGH, LEVEL_COLORS[1])
        );
        // Distance-like (higher outside): a higher value, beyond the outermost level.
        let distance = ball(1.0);
        let shown = [
            IsoLevel::opaque(2.0, LEVEL_COLORS[0]),
            IsoLevel::opaque(3.0, LEVEL_COLORS[1]),
        ];
        let added = added_level(&distance, &shown, range);
        assert!((added.value - 6.0).abs() < 1e-12, "{added:?}");
        assert_eq!(added.color, LEVEL_COLORS[2]);
        // Near the end of the range it stays inside it (the corners lie at about -6.8).
        let shown = [IsoLevel::opaque(-6.5, LEVEL_COLORS[0])];
        let added = added_level(&density, &shown, [-7.5, 0.0]);
        assert!(added.value < -6.5 && added.value > -7.5, "{added:?}");
    }

    #[test]
    fn the_colour_swatch_shows_the_rendered_colour() {
        // Flat lighting (ambient 1, no diffuse or specular): every hit pixel is the
        // level's colour, which the swatch must show as the same bytes.
        let bt = crate::fit::fit(
            &|p| p[0] + p[1] + p[2],
            &crate::fit::Grid {
                transform: crate::WorldTransform::default(),
                voxels: [4, 4, 4],
            },
            &crate::fit::FitOptions::default(),
        )
        .unwrap();
        let (lo, hi) = bt.world_bounds();
        let cam = crate::Camera::framing(lo, hi, [1.0, 0.7, 0.4], [0.0, 0.0, 1.0], false, 32, 24);
        let opts = RenderOptions {
            shading: crate::render::Shading {
                ambient: 1.0,
                diffuse: 0.0,
                specular: 0.0,
                shininess: 1.0,
            },
            ..render_options()
        };
        for color in [LEVEL_COLORS[0], [0.96, 0.87, 0.63], [0.1, 0.5, 0.9]] {
            let img = crate::render_cpu(&bt, &cam, &[IsoLevel::opaque(6.0, color)], &opts).unwrap();
            let i = img.depth.iter().position(|d| d.is_finite()).unwrap();
            assert_eq!(
                img.rgba[4 * i..4 * i + 3],
                color_to_srgb8(color),
                "{color:?}"
            );
            // Picking the shown bytes gives back a colour that renders as them.
            let back = srgb8_to_color(color_to_srgb8(color));
            assert_eq!(color_to_srgb8(back), color_to_srgb8(color));
        }
    }

    #[test]
    fn the_export_path_lies_next_to_the_source() {
        let levels = [
            IsoLevel::opaque(50.0, LEVEL_COLORS[0]),
            IsoLevel::opaque(-0.125, LEVEL_COLORS[1]),
        ];
        let dir = std::path::Path::new("/shots");
        let f = ViewerSource::File(PathBuf::from("/data/ct/head.nii.gz"));
        assert_eq!(
            export_path(&f, &levels[..1], dir),
            PathBuf::from("/data/ct/head_iso50.vtp")
        );
        assert_eq!(
            export_path(&f, &levels, dir),
            PathBuf::from("/data/ct/head_iso50_-0.125.vtp")
        );
        assert_eq!(
            export_path(&ViewerSource::Default, &levels[..1], dir),
            PathBuf::from("/shots/bucky_iso50.vtp")
        );
    }
}
