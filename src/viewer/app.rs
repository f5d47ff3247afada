//! The window: the winit event loop, the App's state, and the surface view with its
//! mouse input. Submodules: `gfx` (wgpu surface, egui renderer, redraw), `panels`
//! (side panel, keys), `worker` (render, load and export threads), `actions`
//! (colouring, export, open), `overlays` (scalar bar, axes).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::event::{StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, OwnedDisplayHandle};
use winit::window::WindowId;

use super::view::ViewState;
use super::{
    first_iso, first_levels, FrameInfo, KernelChoice, Loaded, RenderPath, ViewerOptions,
    ViewerSource, BACKGROUND,
};
use crate::error::{Error, Result};
use crate::render::{Image, IsoLevel};

mod actions;
mod gfx;
mod overlays;
mod panels;
mod worker;

use actions::{Actions, Colors};
use gfx::Gfx;
use panels::{color32, fonts};
use worker::{spawn_load, Job, Key, Waker, Worker};

/// Width of the side panel in points.
const PANEL_WIDTH: f32 = 270.0;

/// The view counts as moving for this long after the last change (coarse images on slow paths).
const STILL: Duration = Duration::from_millis(150);

/// Full frames slower than this make the path progressive (the CPU path always is).
const SLOW_FRAME_MS: f64 = 60.0;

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
    /// The status is an error (shown in red).
    status_error: bool,

    // Colouring, overlays, export, open.
    colors: Colors,
    axes: bool,
    /// Where the scalar bar and the axes were last drawn (window pixels).
    overlays: [Option<[u32; 4]>; 2],
    actions: Actions,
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
        let colors = Colors::new(opts.color_by, opts.colormap, opts.color_file.as_deref());
        let actions = Actions::new(opts.export_path.as_deref());
        let axes = opts.axes;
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
            status_error: false,
            colors,
            axes,
            overlays: [None, None],
            actions,
        }
    }

    /// Shows `msg` in the side panel (in red for an error).
    fn set_status(&mut self, msg: String, error: bool) {
        self.status = msg;
        self.status_error = error;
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
                    if let Some(src) = self.actions.opening.take() {
                        // An opened file replaces the shown volume, its view and levels.
                        self.source = src;
                        self.opts.iso = None;
                        self.loaded = None;
                        self.view = None;
                        self.levels.clear();
                        self.selected = 0;
                        if let Some(g) = &self.gfx {
                            g.window
                                .set_title(&format!("btvol view - {}", self.source.name()));
                        }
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
                    self.set_status(format!("{} in {:.0} ms", l.kernel, l.ms), false);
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
                    // A file that fails to open leaves the viewer as it was (with nothing
                    // shown when the first load was replaced before it finished).
                    if let Some(src) = self.actions.opening.take() {
                        eprintln!("btvol view: cannot open {}: {e}", src.name());
                        self.set_status(format!("cannot open {}: {e}", src.name()), true);
                    } else if self.loaded.is_none() {
                        self.error = Some(e);
                        self.quit = true;
                    } else {
                        self.set_status(format!("convolution failed: {e}"), true);
                    }
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => {
                    self.load_rx = None;
                    self.loading = None;
                    self.actions.opening = None;
                }
            }
        }
        self.poll_actions();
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
                Ok(frame) => {
                    let (img, tets) = (frame.image, frame.tets);
                    self.colors.range = frame.color_range;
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
                        color: d
                            .key
                            .color
                            .zip(frame.color_range)
                            .map(|((k, m, _), r)| (k, m, r)),
                        overlays: self.overlays,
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
                Err(e) => self.set_status(format!("render failed: {e}"), true),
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
            coloring: self.colors.coloring(),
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
            // Overlays, in window pixels for the frame lines.
            let px_rect = |r: egui::Rect| {
                let (a, b) = ((r.min * ppp).round(), (r.max * ppp).round());
                [
                    a.x as u32,
                    a.y as u32,
                    (b.x - a.x) as u32,
                    (b.y - a.y) as u32,
                ]
            };
            let coloured = self.shown.as_ref().and_then(|s| s.key.color);
            self.overlays[0] = match (coloured, self.colors.range) {
                (Some((_, map, _)), Some(range)) => {
                    let name = self.colors.quantity();
                    let r = overlays::scalar_bar(ui.painter(), rect, map, range, &name);
                    Some(px_rect(r.intersect(rect)))
                }
                _ => None,
            };
            self.overlays[1] = match (&self.view, self.axes) {
                (Some(v), true) => {
                    let r = overlays::axes(ui.painter(), rect, &v.camera);
                    Some(px_rect(r.intersect(rect)))
                }
                _ => None,
            };
            if self.loaded.is_none() && self.loading.is_none() {
                ui.put(
                    egui::Rect::from_center_size(rect.center(), egui::vec2(360.0, 40.0)),
                    egui::Label::new(format!("{} (O opens a file)", self.status)),
                );
            } else if self.loaded.is_none() {
                let p = f64::from_bits(self.progress.load(Ordering::Relaxed));
                ui.put(
                    egui::Rect::from_center_size(rect.center(), egui::vec2(300.0, 20.0)),
                    egui::ProgressBar::new(p as f32)
                        .text(format!(
                            "convolving {}",
                            self.actions.opening.as_ref().unwrap_or(&self.source).name()
                        ))
                        .show_percentage(),
                );
            }
        });
        self.keys(ui);
        self.browser_window(&ui.ctx().clone());
        self.read_array_if_needed();
        if self.actions.export_auto && !self.levels.is_empty() {
            self.actions.export_path =
                super::export_path(&self.source, &self.levels, &self.opts.screenshot_dir)
                    .display()
                    .to_string();
        }
        // The image the view needs now.
        if let (Some(view), true) = (&self.view, self.loaded.is_some()) {
            let c = &self.colors;
            let color = c.coloring().map(|k| (c.kind, k.map, c.generation));
            let key = Key {
                generation: self.generation,
                camera: view.camera,
                levels: self.levels.clone(),
                color,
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
        if self.loading.is_some() || self.actions.exporting() {
            ui.ctx().request_repaint_after(Duration::from_millis(100));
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
            WindowEvent::DroppedFile(path) => {
                self.open_file(path);
                if let Some(g) = &self.gfx {
                    g.window.request_redraw();
                }
            }
            _ => {
                if resp.repaint {
                    gfx.window.request_redraw();
                }
            }
        }
    }
}
