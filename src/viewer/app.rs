//! The window: winit event loop, wgpu surface, egui side panel, the surface view, and the
//! worker threads that render images and convolve volumes.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, OwnedDisplayHandle};
use winit::window::{Window, WindowId};

use super::view::{self, ViewState};
use super::{
    first_iso, first_levels, load, FrameInfo, KernelChoice, Loaded, RenderPath, Renderer,
    RendererChoice, ViewerOptions, ViewerSource, BACKGROUND,
};
use crate::btvolume::BtVolume;
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::render::gpu::GpuContext;
use crate::render::{Camera, Image, IsoLevel, MAX_LEVELS};

/// Width of the side panel in points.
const PANEL_WIDTH: f32 = 270.0;

/// Room the opacity slider leaves for its value and label, in points.
const OPACITY_LABEL: f32 = 100.0;

/// The view counts as moving for this long after the last change (coarse images on slow paths).
const STILL: Duration = Duration::from_millis(150);

/// Full frames slower than this make the path progressive (the CPU path always is).
const SLOW_FRAME_MS: f64 = 60.0;

/// Wakes the event loop from another thread.
type Waker = Arc<dyn Fn() + Send + Sync>;

/// The one user event: "something finished, have a look".
#[derive(Debug, Clone, Copy)]
struct Wake;

pub(super) fn run(source: ViewerSource, opts: ViewerOptions) -> Result<()> {
    let event_loop = EventLoop::<Wake>::with_user_event()
        .build()
        .map_err(|e| Error::Unsupported(format!("cannot open the display: {e}")))?;
    event_loop.set_control_flow(ControlFlow::Wait);
    let proxy = Mutex::new(event_loop.create_proxy());
    let waker: Waker = Arc::new(move || {
        if let Ok(p) = proxy.lock() {
            let _ = p.send_event(Wake);
        }
    });
    let mut app = App::new(source, opts, waker, event_loop.owned_display_handle());
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::Unsupported(format!("event loop: {e}")))?;
    match app.error.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// What an image shows: the BT Volume generation, the full-resolution camera, the levels.
#[derive(Clone, Debug, PartialEq)]
struct Key {
    generation: u64,
    camera: Camera,
    levels: Vec<IsoLevel>,
}

struct Job {
    key: Key,
    full: bool,
    bt: Arc<BtVolume>,
    /// When this key was first wanted (for the latency figure).
    since: Instant,
}

struct Done {
    key: Key,
    full: bool,
    since: Instant,
    path: RenderPath,
    result: Result<(Image, usize)>,
    ms: f64,
}

/// The render worker: renders the jobs it is sent, newest first, wakes the loop after
/// each. A CPU render stops early once `stale` is set (the view moved on).
fn spawn_renderer(ctx: Option<GpuContext>, waker: Waker) -> Worker {
    let (job_tx, job_rx) = mpsc::channel::<Job>();
    let (done_tx, done_rx) = mpsc::channel();
    let stale = Arc::new(AtomicBool::new(false));
    let stale_flag = stale.clone();
    let thread = std::thread::Builder::new()
        .name("btvol view render".into())
        .spawn(move || {
            let mut current: Option<(u64, Renderer)> = None;
            while let Ok(mut job) = job_rx.recv() {
                while let Ok(newer) = job_rx.try_recv() {
                    job = newer;
                }
                if current
                    .as_ref()
                    .is_none_or(|(g, _)| *g != job.key.generation)
                {
                    drop(current.take()); // free the old upload first
                    current = Some((job.key.generation, Renderer::new(ctx.as_ref(), &job.bt)));
                }
                let (_, r) = current.as_mut().expect("set above");
                let camera = if job.full {
                    job.key.camera
                } else {
                    view::scaled(&job.key.camera, view::COARSE)
                };
                let t0 = Instant::now();
                stale_flag.store(false, Ordering::Relaxed);
                let go_on = |_: f64| !stale_flag.load(Ordering::Relaxed);
                let result = r.render(&job.bt, &camera, &job.key.levels, &Progress::new(&go_on));
                let done = Done {
                    path: r.path(),
                    ms: t0.elapsed().as_secs_f64() * 1e3,
                    key: job.key,
                    full: job.full,
                    since: job.since,
                    result,
                };
                if done_tx.send(done).is_err() {
                    break;
                }
                waker();
            }
        })
        .expect("spawn the render thread");
    Worker {
        jobs: Some(job_tx),
        done: done_rx,
        stale,
        thread: Some(thread),
    }
}

/// The render thread and its channels.
struct Worker {
    jobs: Option<Sender<Job>>,
    done: Receiver<Done>,
    /// Set to stop the CPU render in flight (reset by the worker per job).
    stale: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Worker {
    /// Stops the thread (after the job it is on) and waits for it, so that no GPU work
    /// outlives the window and the display connection.
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Reads and convolves on a thread, with progress in `progress` (f64 bits); stops
/// once `cancel` is set (a newer request replaced it).
fn spawn_load(
    source: ViewerSource,
    kernel: KernelChoice,
    progress: Arc<AtomicU64>,
    cancel: Arc<AtomicBool>,
    waker: Waker,
) -> Receiver<Result<Loaded>> {
    let (tx, rx) = mpsc::channel();
    progress.store(0f64.to_bits(), Ordering::Relaxed);
    std::thread::Builder::new()
        .name("btvol view convolve".into())
        .spawn(move || {
            let last = Mutex::new(Instant::now());
            let report = |f: f64| {
                progress.store(f.to_bits(), Ordering::Relaxed);
                if let Ok(mut t) = last.lock() {
                    if t.elapsed() > Duration::from_millis(50) {
                        *t = Instant::now();
                        waker();
                    }
                }
                !cancel.load(Ordering::Relaxed)
            };
            let r = load(&source, kernel, &Progress::new(&report));
            let _ = tx.send(r);
            waker();
        })
        .expect("spawn the convolution thread");
    rx
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: GpuContext,
    egui_renderer: egui_wgpu::Renderer,
    egui_state: egui_winit::State,
}

/// The image on screen.
struct Shown {
    key: Key,
    full: bool,
}

struct App {
    source: ViewerSource,
    opts: ViewerOptions,
    waker: Waker,
    display: OwnedDisplayHandle,
    gfx: Option<Gfx>,
    egui: egui::Context,
    error: Option<Error>,
    quit: bool,

    // Data.
    loaded: Option<Loaded>,
    generation: u64,
    load_rx: Option<Receiver<Result<Loaded>>>,
    loading: Option<KernelChoice>,
    progress: Arc<AtomicU64>,
    /// Cancels the load or convolution in flight.
    load_cancel: Arc<AtomicBool>,
    kernel: KernelChoice,
    levels: Vec<IsoLevel>,
    selected: usize,
    view: Option<ViewState>,

    // Rendering.
    adapter: String,
    worker: Option<Worker>,
    /// The key of the render in flight, if any.
    in_flight: Option<Key>,
    shown: Option<Shown>,
    texture: Option<egui::TextureHandle>,
    last_full: Option<(Key, Image)>,
    last_full_ms: f64,
    path: Option<RenderPath>,
    wanted: Option<Key>,
    wanted_since: Instant,
    last_change: Instant,
    view_rect: [u32; 4],
    /// The button held since a press in the view, and the pointer's last position.
    drag: Option<(egui::PointerButton, egui::Pos2)>,
    frame: u64,
    to_print: Option<(FrameInfo, Instant)>,
    figures: Option<FrameInfo>,
    coarse_ms: f64,
    screenshot: bool,
    shots: u32,
    status: String,
}

impl App {
    fn new(
        source: ViewerSource,
        opts: ViewerOptions,
        waker: Waker,
        display: OwnedDisplayHandle,
    ) -> Self {
        let egui = egui::Context::default();
        egui.set_fonts(fonts());
        egui.set_visuals(egui::Visuals::dark());
        let kernel = opts.kernel;
        let progress = Arc::new(AtomicU64::new(0));
        let load_cancel = Arc::new(AtomicBool::new(false));
        let load_rx = spawn_load(
            source.clone(),
            kernel,
            progress.clone(),
            load_cancel.clone(),
            waker.clone(),
        );
        Self {
            source,
            opts,
            waker,
            display,
            gfx: None,
            egui,
            error: None,
            quit: false,
            loaded: None,
            generation: 0,
            load_rx: Some(load_rx),
            loading: Some(kernel),
            progress,
            load_cancel,
            kernel,
            levels: Vec::new(),
            selected: 0,
            view: None,
            adapter: String::new(),
            worker: None,
            in_flight: None,
            shown: None,
            texture: None,
            last_full: None,
            last_full_ms: 0.0,
            path: None,
            wanted: None,
            wanted_since: Instant::now(),
            last_change: Instant::now(),
            view_rect: [0; 4],
            drag: None,
            frame: 0,
            to_print: None,
            figures: None,
            coarse_ms: 0.0,
            screenshot: false,
            shots: 0,
            status: String::new(),
        }
    }

    fn init_graphics(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let [w, h] = self.opts.size;
        let attrs = Window::default_attributes()
            .with_title(format!("btvol view - {}", self.source.name()))
            .with_inner_size(PhysicalSize::new(w + PANEL_WIDTH as u32, h));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .map_err(|e| Error::Unsupported(format!("cannot create the window: {e}")))?,
        );
        let sf = window.scale_factor();
        if sf != 1.0 {
            let _ = window.request_inner_size(PhysicalSize::new(
                w + (PANEL_WIDTH as f64 * sf).round() as u32,
                h,
            ));
        }
        let backends =
            wgpu::Backends::from_env().unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::GL);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
                self.display.clone(),
            ))
        });
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| Error::NoAdapter(format!("cannot create a wgpu surface: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| Error::NoAdapter(format!("no GPU adapter can present to the window: {e}")))?;
        let ctx = GpuContext::from_adapter(&adapter)?;
        self.adapter = ctx.adapter_name();
        let needs =
            wgpu::DownlevelFlags::COMPUTE_SHADERS | wgpu::DownlevelFlags::INDIRECT_EXECUTION;
        eprintln!("btvol view: window on {}", self.adapter);
        let bt_ctx = if self.opts.renderer == RendererChoice::Cpu {
            None
        } else if !adapter.get_downlevel_capabilities().flags.contains(needs) {
            eprintln!(
                "btvol view: {} has no compute shaders or indirect draws; using the CPU renderer",
                self.adapter
            );
            None
        } else {
            Some(ctx.clone()).filter(|c| self.opts.renderer.wants_gpu(c))
        };
        self.path = Some(if bt_ctx.is_some() {
            RenderPath::Gpu
        } else {
            RenderPath::Cpu
        });
        self.worker = Some(spawn_renderer(bt_ctx, self.waker.clone()));

        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| Error::NoAdapter("the surface offers no format".into()))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(ctx.device(), &config);
        let egui_renderer = egui_wgpu::Renderer::new(
            ctx.device(),
            format,
            egui_wgpu::RendererOptions {
                dithering: false,
                ..Default::default()
            },
        );
        let egui_state = egui_winit::State::new(
            self.egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(sf as f32),
            window.theme(),
            Some(ctx.device().limits().max_texture_dimension_2d as usize),
        );
        window.request_redraw();
        self.gfx = Some(Gfx {
            window,
            surface,
            config,
            ctx,
            egui_renderer,
            egui_state,
        });
        Ok(())
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: Error) {
        self.error = Some(e);
        event_loop.exit();
    }

    /// Takes finished work from the threads.
    fn poll(&mut self) {
        if let Some(rx) = &self.load_rx {
            match rx.try_recv() {
                Ok(Ok(l)) => {
                    self.load_rx = None;
                    if let Some(k) = self.loading.take() {
                        self.kernel = k;
                    }
                    self.generation += 1;
                    let bt = l.bt.clone();
                    if self.view.is_none() {
                        self.view =
                            Some(ViewState::new(&bt, self.opts.size, self.opts.perspective));
                    }
                    if self.levels.is_empty() {
                        self.levels = first_levels(first_iso(&self.source, &bt, self.opts.iso));
                    }
                    eprintln!(
                        "btvol view: {} loaded, {:?} voxels, kernel {}, {:.0} ms",
                        self.source.name(),
                        bt.extent_voxels(),
                        l.kernel,
                        l.ms
                    );
                    self.status = format!("{} in {:.0} ms", l.kernel, l.ms);
                    // Keep the samples of the first load for re-convolution.
                    let volume = l
                        .volume
                        .clone()
                        .or_else(|| self.loaded.as_ref().and_then(|o| o.volume.clone()));
                    self.loaded = Some(Loaded { volume, ..l });
                }
                Ok(Err(e)) => {
                    self.load_rx = None;
                    self.loading = None;
                    if self.loaded.is_none() {
                        self.error = Some(e);
                        self.quit = true;
                    } else {
                        self.status = format!("convolution failed: {e}");
                    }
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => {
                    self.load_rx = None;
                    self.loading = None;
                }
            }
        }
        let mut done = Vec::new();
        if let Some(w) = &self.worker {
            while let Ok(d) = w.done.try_recv() {
                done.push(d);
            }
        }
        for d in done {
            self.in_flight = None;
            self.path = Some(d.path);
            match d.result {
                Ok((img, tets)) => {
                    let options = if d.full {
                        egui::TextureOptions::NEAREST
                    } else {
                        egui::TextureOptions::LINEAR
                    };
                    let ci = egui::ColorImage::from_rgba_premultiplied(
                        [img.width as usize, img.height as usize],
                        &img.rgba,
                    );
                    match &mut self.texture {
                        Some(t) => t.set(ci, options),
                        None => self.texture = Some(self.egui.load_texture("surface", ci, options)),
                    }
                    self.frame += 1;
                    let total_tets = self
                        .loaded
                        .as_ref()
                        .map_or(0, |l| 6 * l.bt.dims().cube_count());
                    let info = FrameInfo {
                        frame: self.frame,
                        full: d.full,
                        path: d.path,
                        rect: [
                            self.view_rect[0],
                            self.view_rect[1],
                            d.key.camera.width,
                            d.key.camera.height,
                        ],
                        camera: d.key.camera,
                        levels: d.key.levels.clone(),
                        render_ms: d.ms,
                        latency_ms: 0.0,
                        tets,
                        total_tets,
                    };
                    if d.full {
                        self.last_full_ms = d.ms;
                        self.last_full = Some((d.key.clone(), img));
                    } else {
                        self.coarse_ms = d.ms;
                    }
                    self.to_print = Some((info.clone(), d.since));
                    self.figures = Some(info);
                    self.shown = Some(Shown {
                        key: d.key,
                        full: d.full,
                    });
                }
                // The view moved on while this render ran.
                Err(Error::Cancelled) => {}
                Err(e) => self.status = format!("render failed: {e}"),
            }
        }
    }

    /// Writes the current full image when it is there.
    fn take_screenshot(&mut self) {
        let Some((key, img)) = &self.last_full else {
            return;
        };
        if Some(key) != self.wanted.as_ref() {
            return;
        }
        self.screenshot = false;
        let path = loop {
            self.shots += 1;
            let p: PathBuf = self
                .opts
                .screenshot_dir
                .join(format!("btvol-view-{:03}.png", self.shots));
            if !p.exists() {
                break p;
            }
        };
        match img.write_png(&path) {
            Ok(()) => {
                println!("screenshot: {}", path.display());
                self.status = format!("saved {}", path.display());
            }
            Err(e) => {
                eprintln!("btvol view: screenshot failed: {e}");
                self.status = format!("screenshot failed: {e}");
            }
        }
    }

    /// Asks the worker for the image the view needs, if it is not shown or on its way.
    fn schedule(&mut self, moving: bool) {
        let (Some(key), Some(l)) = (&self.wanted, &self.loaded) else {
            return;
        };
        if let Some(k) = &self.in_flight {
            // A CPU render of a view that is no longer wanted stops early.
            if k != key {
                if let Some(w) = &self.worker {
                    w.stale.store(true, Ordering::Relaxed);
                }
            }
            return;
        }
        let slow = self.path == Some(RenderPath::Cpu) || self.last_full_ms > SLOW_FRAME_MS;
        let full = !(slow && moving);
        let shown = self.shown.as_ref();
        let have = shown.is_some_and(|s| &s.key == key && (s.full || !full));
        if have {
            return;
        }
        let job = Job {
            key: key.clone(),
            full,
            bt: l.bt.clone(),
            since: self.wanted_since,
        };
        if let Some(tx) = self.worker.as_ref().and_then(|w| w.jobs.as_ref()) {
            if tx.send(job).is_ok() {
                self.in_flight = Some(key.clone());
            }
        }
    }

    fn start_convolution(&mut self, k: KernelChoice) {
        let Some(vol) = self.loaded.as_ref().and_then(|l| l.volume.clone()) else {
            return;
        };
        let src = ViewerSource::Volume(vol, self.source.name());
        self.loading = Some(k);
        // A newer kernel choice replaces the convolution in flight.
        self.load_cancel.store(true, Ordering::Relaxed);
        self.load_cancel = Arc::new(AtomicBool::new(false));
        self.load_rx = Some(spawn_load(
            src,
            k,
            self.progress.clone(),
            self.load_cancel.clone(),
            self.waker.clone(),
        ));
    }

    /// The whole user interface of one frame.
    fn ui(&mut self, ui: &mut egui::Ui) {
        self.poll();
        let ppp = ui.ctx().pixels_per_point();
        egui::Panel::left("controls")
            .exact_size(PANEL_WIDTH)
            .resizable(false)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        let mut moving = false;
        egui::CentralPanel::no_frame().show(ui, |ui| {
            let r = ui.max_rect();
            let px = |v: f32| (v * ppp).round().max(0.0);
            let (x0, y0, x1, y1) = (px(r.min.x), px(r.min.y), px(r.max.x), px(r.max.y));
            let rect = egui::Rect::from_min_max(
                egui::pos2(x0 / ppp, y0 / ppp),
                egui::pos2(x1 / ppp, y1 / ppp),
            );
            let size = [(x1 - x0).max(1.0) as u32, (y1 - y0).max(1.0) as u32];
            self.view_rect = [x0 as u32, y0 as u32, size[0], size[1]];
            ui.painter().rect_filled(rect, 0.0, color32(BACKGROUND));
            let resp = ui.interact(
                rect,
                ui.scope_id().with("surface"),
                egui::Sense::click_and_drag(),
            );
            let events = ui.input(|i| i.events.clone());
            if let Some(view) = &mut self.view {
                view.resize(size);
                // Drags from the pointer events in order, not from per-frame deltas: when
                // a frame is late (a software GPU busy rendering), a whole drag may arrive
                // in one batch, press to release, and must still count in full.
                for e in &events {
                    match *e {
                        egui::Event::PointerButton {
                            pos,
                            button,
                            pressed: true,
                            ..
                        } if rect.contains(pos) && self.drag.is_none() => {
                            self.drag = Some((button, pos));
                        }
                        egui::Event::PointerMoved(pos)
                        | egui::Event::PointerButton {
                            pos,
                            pressed: false,
                            ..
                        } => {
                            if let Some((button, last)) = self.drag {
                                let d = (pos - last) * ppp;
                                let (dx, dy) = (d.x as f64, d.y as f64);
                                match button {
                                    egui::PointerButton::Primary => view.orbit_pixels(dx, dy),
                                    egui::PointerButton::Secondary
                                    | egui::PointerButton::Middle => view.pan_pixels(dx, dy),
                                    _ => {}
                                }
                                self.drag = Some((button, pos));
                            }
                            if let egui::Event::PointerButton { button, .. } = *e {
                                if self.drag.is_some_and(|(b, _)| b == button) {
                                    self.drag = None;
                                }
                            }
                        }
                        egui::Event::PointerGone => self.drag = None,
                        _ => {}
                    }
                }
                moving |= self.drag.is_some();
                if resp.hovered() {
                    let lines: f32 = events
                        .iter()
                        .map(|e| match e {
                            egui::Event::MouseWheel { unit, delta, .. } => match unit {
                                egui::MouseWheelUnit::Line => delta.y,
                                egui::MouseWheelUnit::Point => delta.y / 40.0,
                                egui::MouseWheelUnit::Page => delta.y * 10.0,
                            },
                            _ => 0.0,
                        })
                        .sum();
                    if lines != 0.0 {
                        view.zoom_lines(lines as f64);
                    }
                }
            }
            if let (Some(t), Some(s)) = (&self.texture, &self.shown) {
                // The image covers the rectangle it was rendered for (its camera's size).
                let (w, h) = (s.key.camera.width as f32, s.key.camera.height as f32);
                let img_rect = egui::Rect::from_min_size(rect.min, egui::vec2(w / ppp, h / ppp));
                let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
                ui.painter()
                    .image(t.id(), img_rect, uv, egui::Color32::WHITE);
            }
            if self.loaded.is_none() {
                let p = f64::from_bits(self.progress.load(Ordering::Relaxed));
                ui.put(
                    egui::Rect::from_center_size(rect.center(), egui::vec2(300.0, 20.0)),
                    egui::ProgressBar::new(p as f32)
                        .text(format!("convolving {}", self.source.name()))
                        .show_percentage(),
                );
            }
        });
        self.keys(ui);
        // The image the view needs now.
        if let (Some(view), true) = (&self.view, self.loaded.is_some()) {
            let key = Key {
                generation: self.generation,
                camera: view.camera,
                levels: self.levels.clone(),
            };
            if self.wanted.as_ref() != Some(&key) {
                self.wanted = Some(key);
                self.wanted_since = Instant::now();
                self.last_change = Instant::now();
            }
        }
        let dragging = ui.ctx().dragged_id().is_some();
        let recent = self.last_change.elapsed() < STILL;
        self.schedule(moving || dragging || recent);
        if recent || dragging {
            // Come back when the view is still, for the full-resolution image.
            ui.ctx().request_repaint_after(STILL);
        }
        if self.screenshot {
            self.take_screenshot();
        }
        if self.loading.is_some() {
            ui.ctx().request_repaint_after(Duration::from_millis(100));
        }
    }

    fn keys(&mut self, ui: &mut egui::Ui) {
        if ui.ctx().text_edit_focused() {
            return;
        }
        use egui::Key as K;
        // Every press in order (several may come in one late frame; key repeats count).
        let pressed: Vec<K> = ui.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match *e {
                    egui::Event::Key {
                        key, pressed: true, ..
                    } => Some(key),
                    _ => None,
                })
                .collect()
        });
        let range = self.value_range();
        for k in pressed {
            match k {
                K::Q | K::Escape => self.quit = true,
                K::R => {
                    if let Some(v) = &mut self.view {
                        v.reset();
                    }
                }
                K::P => {
                    if let Some(v) = &mut self.view {
                        v.toggle_projection();
                    }
                }
                K::S => self.screenshot = true,
                K::Plus | K::Equals | K::Minus | K::PageUp | K::PageDown => {
                    // 1% of the value range, 10% with Page Up / Page Down.
                    let big = matches!(k, K::PageUp | K::PageDown);
                    let step = (range[1] - range[0]) * if big { 0.1 } else { 0.01 };
                    let sign = if matches!(k, K::Minus | K::PageDown) {
                        -1.0
                    } else {
                        1.0
                    };
                    if let Some(l) = self.levels.get_mut(self.selected) {
                        l.value = (l.value + sign * step).clamp(range[0], range[1]);
                    }
                }
                K::Num1 | K::Num2 | K::Num3 | K::Num4 => {
                    let i = match k {
                        K::Num1 => 0,
                        K::Num2 => 1,
                        K::Num3 => 2,
                        _ => 3,
                    };
                    if i < self.levels.len() {
                        self.selected = i;
                    }
                }
                _ => {}
            }
        }
    }

    fn value_range(&self) -> [f64; 2] {
        self.loaded.as_ref().map_or([0.0, 1.0], |l| {
            let [lo, hi] = l.bt.value_range();
            if hi > lo {
                [lo as f64, hi as f64]
            } else {
                [lo as f64, lo as f64 + 1.0]
            }
        })
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("btvol view");
        ui.label(self.source.name());
        if let Some(l) = &self.loaded {
            let d = l.bt.dims().cubes;
            ui.label(format!(
                "{} x {} x {} cubes (refinement {}), {:.1} MB",
                d[0],
                d[1],
                d[2],
                l.bt.refinement(),
                l.bt.memory_bytes() as f64 / 1e6
            ));
        }
        ui.separator();

        // Kernel and re-convolution.
        let can_convolve = self.loaded.as_ref().is_some_and(|l| l.volume.is_some());
        let mut choice = self.loading.unwrap_or(self.kernel);
        ui.add_enabled_ui(can_convolve && self.loading.is_none(), |ui| {
            egui::ComboBox::from_label("kernel")
                .selected_text(if can_convolve || self.loaded.is_none() {
                    choice.label().to_string()
                } else {
                    self.loaded
                        .as_ref()
                        .map_or(String::new(), |l| l.kernel.clone())
                })
                .show_ui(ui, |ui| {
                    for k in KernelChoice::all() {
                        ui.selectable_value(&mut choice, k, k.label());
                    }
                });
        });
        if choice != self.kernel && self.loading.is_none() {
            self.start_convolution(choice);
        }
        if let Some(k) = self.loading {
            let p = f64::from_bits(self.progress.load(Ordering::Relaxed));
            ui.add(
                egui::ProgressBar::new(p as f32)
                    .text(format!("convolving ({})", k.label()))
                    .show_percentage(),
            );
        }
        ui.separator();

        // Iso levels.
        let range = self.value_range();
        ui.label("iso levels (+/- and PgUp/PgDn move the selected one, 1-4 select)");
        let mut remove = None;
        let n = self.levels.len();
        for (i, l) in self.levels.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                ui.radio_value(&mut self.selected, i, format!("{}", i + 1));
                ui.add(egui::Slider::new(&mut l.value, range[0]..=range[1]));
            });
            ui.horizontal(|ui| {
                // The renderer writes colours as sRGB bytes: the swatch shows those bytes
                // (egui's `rgb` picker would take them as linear). Written back only
                // when edited.
                let mut c = super::color_to_srgb8(l.color);
                if ui.color_edit_button_srgb(&mut c).changed() {
                    l.color = super::srgb8_to_color(c);
                }
                // Before the slider, which takes the width left: never clipped by the
                // panel's edge.
                if n > 1 && ui.small_button("x").on_hover_text("remove").clicked() {
                    remove = Some(i);
                }
                ui.spacing_mut().slider_width = (ui.available_width() - OPACITY_LABEL).max(40.0);
                ui.add(egui::Slider::new(&mut l.opacity, 0.0..=1.0).text("opacity"));
            });
        }
        if let Some(i) = remove {
            self.levels.remove(i);
            self.selected = self.selected.min(self.levels.len().saturating_sub(1));
        }
        if !self.levels.is_empty()
            && self.levels.len() < MAX_LEVELS
            && ui
                .button("add level")
                .on_hover_text("a see-through surface outside the others")
                .clicked()
        {
            if let Some(l) = &self.loaded {
                self.levels
                    .push(super::added_level(&l.bt, &self.levels, range));
                self.selected = self.levels.len() - 1;
            }
        }
        ui.separator();

        // View.
        ui.horizontal(|ui| {
            if let Some(v) = &mut self.view {
                let mut persp = v.is_perspective();
                if ui.checkbox(&mut persp, "perspective (P)").changed() {
                    v.toggle_projection();
                }
                if ui.button("reset (R)").clicked() {
                    v.reset();
                }
            }
            if ui.button("PNG (S)").clicked() {
                self.screenshot = true;
            }
        });
        ui.separator();

        // Figures.
        let path = match self.path {
            Some(RenderPath::Gpu) => format!("GPU: {}", self.adapter),
            Some(RenderPath::Cpu) => "CPU ray tracer".to_string(),
            None => "-".to_string(),
        };
        ui.label(path);
        if let Some(f) = &self.figures {
            ui.label(format!(
                "frame {:.1} ms ({}), coarse {:.1} ms",
                self.last_full_ms,
                if f.full { "full" } else { "1/4 res" },
                self.coarse_ms
            ));
            ui.label(format!("input to image {:.1} ms", f.latency_ms));
            ui.label(format!(
                "tets drawn {} of {} ({:.1}% culled)",
                f.tets,
                f.total_tets,
                100.0 * f.culled()
            ));
        }
        if !self.status.is_empty() {
            ui.label(&self.status);
        }
        ui.separator();
        ui.small("left drag orbit, right/middle drag pan, wheel zoom; R reset, P projection, S PNG, Q/Esc quit");
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let Some(gfx) = &mut self.gfx else { return };
        let raw = gfx.egui_state.take_egui_input(&gfx.window);
        let ctx = self.egui.clone();
        let out = ctx.run_ui(raw, |ui| self.ui(ui));
        let Some(gfx) = &mut self.gfx else { return };
        gfx.egui_state
            .handle_platform_output(&gfx.window, out.platform_output);
        let ppp = out.pixels_per_point;
        let prims = ctx.tessellate(out.shapes, ppp);
        let mut deltas = out.textures_delta;
        let (device, queue) = (gfx.ctx.device(), gfx.ctx.queue());
        for (id, list) in deltas.set.drain() {
            for d in list {
                gfx.egui_renderer.update_texture(device, queue, id, &d);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [gfx.config.width, gfx.config.height],
            pixels_per_point: ppp,
        };
        let mut enc = device.create_command_encoder(&Default::default());
        let mut cmds = gfx
            .egui_renderer
            .update_buffers(device, queue, &mut enc, &prims, &screen);
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) => Some(f),
            wgpu::CurrentSurfaceTexture::Suboptimal(f) => {
                gfx.surface.configure(device, &gfx.config);
                Some(f)
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                gfx.surface.configure(device, &gfx.config);
                gfx.window.request_redraw();
                None
            }
            _ => None,
        };
        if let Some(frame) = &frame {
            let view = frame.texture.create_view(&Default::default());
            let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            gfx.egui_renderer
                .render(&mut pass.forget_lifetime(), &prims, &screen);
        }
        cmds.push(enc.finish());
        queue.submit(cmds);
        let presented = frame.is_some();
        if let Some(frame) = frame {
            queue.present(frame);
        }
        for id in deltas.free.drain() {
            gfx.egui_renderer.free_texture(&id);
        }
        if presented {
            if let Some((mut info, since)) = self.to_print.take() {
                // From the input that asked for this image to its presentation.
                info.latency_ms = since.elapsed().as_secs_f64() * 1e3;
                if let Some(f) = &mut self.figures {
                    // Known only now: one more redraw shows it in the panel.
                    f.latency_ms = info.latency_ms;
                    gfx.window.request_redraw();
                }
                if self.opts.print_frames {
                    println!("{}", info.line());
                }
            }
        }
        // egui's own repaint wishes (animations, tooltips).
        if let Some(vo) = out.viewport_output.get(&egui::ViewportId::ROOT) {
            let d = vo.repaint_delay;
            if d.is_zero() {
                gfx.window.request_redraw();
            } else if d < Duration::from_secs(3600) {
                let at = Instant::now() + d;
                event_loop.set_control_flow(ControlFlow::WaitUntil(at));
            }
        }
        if self.quit {
            event_loop.exit();
        }
    }
}

impl ApplicationHandler<Wake> for App {
    /// Tears down in order while the display connection is still open: the render
    /// thread, then the surface and the window (the event loop closes the connection).
    fn exiting(&mut self, _event_loop: &ActiveEventLoop) {
        self.worker = None;
        self.texture = None;
        self.gfx = None;
    }

    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_none() {
            if let Err(e) = self.init_graphics(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn new_events(&mut self, event_loop: &ActiveEventLoop, cause: StartCause) {
        if let StartCause::ResumeTimeReached { .. } = cause {
            event_loop.set_control_flow(ControlFlow::Wait);
            if let Some(g) = &self.gfx {
                g.window.request_redraw();
            }
        }
    }

    fn user_event(&mut self, _event_loop: &ActiveEventLoop, _event: Wake) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(gfx) = &mut self.gfx else { return };
        let resp = gfx.egui_state.on_window_event(&gfx.window, &event);
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(s) => {
                gfx.config.width = s.width.max(1);
                gfx.config.height = s.height.max(1);
                gfx.surface.configure(gfx.ctx.device(), &gfx.config);
                gfx.window.request_redraw();
            }
            WindowEvent::RedrawRequested => self.redraw(event_loop),
            _ => {
                if resp.repaint {
                    gfx.window.request_redraw();
                }
            }
        }
    }
}

fn color32(c: [f32; 4]) -> egui::Color32 {
    let b = |v: f32| (v * 255.0).round().clamp(0.0, 255.0) as u8;
    egui::Color32::from_rgba_premultiplied(b(c[0]), b(c[1]), b(c[2]), b(c[3]))
}

/// egui's default fonts (Ubuntu Light, Hack, the egui icons) from epaint_default_fonts.
fn fonts() -> egui::FontDefinitions {
    use egui::{FontData, FontFamily, FontTweak};
    let mut f = egui::FontDefinitions::empty();
    let mut add = |name: &str, data: FontData| {
        f.font_data.insert(name.to_owned(), Arc::new(data));
    };
    add(
        "Hack",
        FontData::from_static(epaint_default_fonts::HACK_REGULAR),
    );
    add(
        "Ubuntu-Light",
        FontData::from_static(epaint_default_fonts::UBUNTU_LIGHT),
    );
    add(
        "egui-icons",
        FontData::from_static(epaint_default_fonts::EGUI_ICONS).tweak(FontTweak {
            scale: 0.9,
            ..Default::default()
        }),
    );
    let fam = |names: &[&str]| names.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
    f.families.insert(
        FontFamily::Monospace,
        fam(&["Hack", "Ubuntu-Light", "egui-icons"]),
    );
    f.families.insert(
        FontFamily::Proportional,
        fam(&["Ubuntu-Light", "egui-icons"]),
    );
    f
}
