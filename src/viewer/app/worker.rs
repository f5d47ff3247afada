//! The viewer's background threads: the render worker and its jobs, and the loader
//! that reads and convolves volumes.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::super::view;
use super::super::{
    load, render_frame, ColorKind, Coloring, Frame, KernelChoice, Loaded, RenderPath, Renderer,
    ViewerSource,
};
use crate::btvolume::BtVolume;
use crate::error::{Error, Result};
use crate::io::{write_mesh, MeshFormat, MESH_EXTENSIONS};
use crate::mesh::{extract_mesh_box_with_progress, MeshOptions};
use crate::progress::Progress;
use crate::render::gpu::GpuContext;
use crate::render::{Camera, IsoLevel, NamedColorMap};

/// Wakes the event loop from another thread.
pub(super) type Waker = Arc<dyn Fn() + Send + Sync>;

/// What an image shows: the BT Volume generation, the full-resolution camera, the levels.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Key {
    pub(super) generation: u64,
    pub(super) camera: Camera,
    pub(super) levels: Vec<IsoLevel>,
    /// The colouring (None: the levels' colours), with the generation of its array.
    pub(super) color: Option<(ColorKind, NamedColorMap, u64)>,
}

pub(super) struct Job {
    pub(super) key: Key,
    pub(super) full: bool,
    pub(super) bt: Arc<BtVolume>,
    pub(super) coloring: Option<Coloring>,
    /// When this key was first wanted (for the latency figure).
    pub(super) since: Instant,
}

pub(super) struct Done {
    pub(super) key: Key,
    pub(super) full: bool,
    pub(super) since: Instant,
    pub(super) path: RenderPath,
    pub(super) result: Result<Frame>,
    pub(super) ms: f64,
}

/// The render worker: renders the jobs it is sent, newest first, wakes the loop after
/// each. A CPU render stops early once `stale` is set (the view moved on).
pub(super) fn spawn_renderer(ctx: Option<GpuContext>, waker: Waker) -> Worker {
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
                let result = render_frame(
                    r,
                    &job.bt,
                    &camera,
                    &job.key.levels,
                    job.coloring.as_ref(),
                    &Progress::new(&go_on),
                );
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
pub(super) struct Worker {
    pub(super) jobs: Option<Sender<Job>>,
    pub(super) done: Receiver<Done>,
    /// Set to stop the CPU render in flight (reset by the worker per job).
    pub(super) stale: Arc<AtomicBool>,
    pub(super) thread: Option<std::thread::JoinHandle<()>>,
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
pub(super) fn spawn_load(
    source: ViewerSource,
    kernel: KernelChoice,
    progress: Arc<AtomicU64>,
    cancel: Arc<AtomicBool>,
    waker: Waker,
) -> Receiver<Result<Loaded>> {
    spawn_task("convolve", progress, cancel, waker, move |p| {
        load(&source, kernel, p)
    })
}

/// Runs `task` on a thread named `name`, with its progress in `progress` (f64 bits)
/// and the loop woken at most every 50 ms and at the end; stops once `cancel` is set.
pub(super) fn spawn_task<T: Send + 'static>(
    name: &str,
    progress: Arc<AtomicU64>,
    cancel: Arc<AtomicBool>,
    waker: Waker,
    task: impl FnOnce(&Progress) -> Result<T> + Send + 'static,
) -> Receiver<Result<T>> {
    let (tx, rx) = mpsc::channel();
    progress.store(0f64.to_bits(), Ordering::Relaxed);
    let spawned = std::thread::Builder::new()
        .name(format!("btvol view {name}"))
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
            let _ = tx.send(task(&Progress::new(&report)));
            waker();
        });
    if let Err(e) = spawned {
        // The receiver reports the disconnection; say why on stderr.
        eprintln!("btvol view: cannot start the {name} thread: {e}");
    }
    rx
}

/// Extracts the mesh of each of `isos` (default [`MeshOptions`]) and writes them to
/// `path` in the format its extension names; gives the path and the triangle count.
pub(super) fn export_mesh(
    bt: &BtVolume,
    isos: &[f64],
    path: &Path,
    progress: &Progress,
) -> Result<(PathBuf, usize)> {
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        Error::InvalidArgument(format!(
            "{}: unknown mesh file extension (known: {MESH_EXTENSIONS})",
            path.display()
        ))
    })?;
    let opts = MeshOptions::default();
    let mut parts = Vec::with_capacity(isos.len());
    let n = isos.len().max(1) as f64;
    for (k, &iso) in isos.iter().enumerate() {
        let part = |f: f64| {
            progress
                .stage()
                .sub(k as f64 / n, (k as f64 + 1.0) / n)
                .report(f)
                .is_ok()
        };
        let mesh = extract_mesh_box_with_progress(
            bt,
            iso,
            &opts,
            [0; 3],
            bt.dims().cubes,
            &Progress::new(&part),
        )?;
        parts.push((iso, mesh));
    }
    write_mesh(path, &parts, format)?;
    Ok((
        path.to_path_buf(),
        parts.iter().map(|(_, m)| m.triangles.len()).sum(),
    ))
}
