//! Progress reports and cancellation of the long calls through the Rust API: fractions
//! grow to 1 and change nothing in the result; a callback that says stop, or
//! `Progress::cancel` from another thread part way, ends the call with
//! `Error::Cancelled`, and nothing half-made is kept (an on-demand volume's cache
//! holds only whole bricks, and the next call gives the uncancelled result).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use btvol::fit::fit_with_progress;
use btvol::mesh::{extract_mesh, extract_mesh_box_with_progress, MeshOptions};
use btvol::render::{render_cpu_with_progress, Camera, IsoLevel, RenderOptions};
use btvol::{
    convolve, BtFilter, ConvolveOptions, Error, FilterOptions, FitMode, FitOptions, Grid, Kernel,
    Progress, SampledVolume, Storage, WorldTransform,
};

fn bucky(n: usize) -> SampledVolume {
    btvol::synthetic::bucky(n).unwrap()
}

fn filter() -> BtFilter {
    BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap()
}

fn camera(bt: &btvol::BtVolume, w: u32, h: u32) -> Camera {
    let (lo, hi) = bt.world_bounds();
    Camera::framing(lo, hi, [0.4, 0.7, -0.6], [0.0, 0.0, 1.0], true, w, h)
}

fn unit_grid(n: usize) -> Grid {
    Grid {
        transform: WorldTransform {
            origin: [0.0; 3],
            spacing: [1.0; 3],
            ..Default::default()
        },
        voxels: [n; 3],
    }
}

fn lattice() -> ConvolveOptions {
    ConvolveOptions::default()
}

fn on_demand() -> ConvolveOptions {
    ConvolveOptions {
        storage: Storage::on_demand(),
        ..ConvolveOptions::default()
    }
}

/// Records every fraction; answers `go_on`.
struct Recorder {
    seen: Mutex<Vec<f64>>,
    go_on: AtomicBool,
}

impl Recorder {
    fn new() -> Self {
        Self {
            seen: Mutex::new(Vec::new()),
            go_on: AtomicBool::new(true),
        }
    }
    fn call(&self, f: f64) -> bool {
        self.seen.lock().unwrap().push(f);
        self.go_on.load(Ordering::Relaxed)
    }
    fn seen(&self) -> Vec<f64> {
        self.seen.lock().unwrap().clone()
    }
}

fn assert_grows_to_one(seen: &[f64], what: &str) {
    assert!(
        seen.len() >= 3,
        "{what}: only {} reports: {seen:?}",
        seen.len()
    );
    assert_eq!(
        seen[0], 0.0,
        "{what}: the first report is 0 (before any work)"
    );
    assert!(
        seen.windows(2).all(|w| w[0] <= w[1]),
        "{what}: fractions go backwards: {seen:?}"
    );
    assert!(
        seen.iter().all(|f| (0.0..=1.0).contains(f)),
        "{what}: {seen:?}"
    );
    assert_eq!(*seen.last().unwrap(), 1.0, "{what}");
}

/// Runs `call` with a progress that another thread cancels once a report above
/// `after` has come; returns the call's result and the fraction reached.
fn cancelled_part_way<T: Send>(
    after: f64,
    call: impl FnOnce(&Progress) -> btvol::Result<T> + Send,
) -> (btvol::Result<T>, f64) {
    let reached = Mutex::new(0.0f64);
    let note = |f: f64| {
        let mut r = reached.lock().unwrap();
        *r = r.max(f);
        true
    };
    let progress = Progress::new(&note);
    let result = std::thread::scope(|s| {
        let p = &progress;
        let reached = &reached;
        s.spawn(move || {
            while *reached.lock().unwrap() <= after {
                std::thread::sleep(Duration::from_millis(1));
            }
            p.cancel();
        });
        call(p)
    });
    let f = *reached.lock().unwrap();
    (result, f)
}

#[test]
fn convolution_reports_growing_fractions_and_the_same_result() {
    let vol = bucky(40);
    let f = filter();
    for opts in [lattice(), on_demand()] {
        let rec = Recorder::new();
        let cb = |x| rec.call(x);
        let bt =
            btvol::convolve::convolve_with_progress(&vol, &f, &opts, &Progress::new(&cb)).unwrap();
        assert_grows_to_one(&rec.seen(), "convolve");
        let plain = convolve(&vol, &f, &opts).unwrap();
        assert_eq!(
            bt.to_lattice().unwrap().ordinates(),
            plain.to_lattice().unwrap().ordinates()
        );
    }
}

#[test]
fn a_callback_that_says_stop_cancels_each_long_call() {
    let vol = bucky(24);
    let f = filter();
    let stop = |_: f64| false;
    let p = || Progress::new(&stop);
    let cancelled = |r: Result<(), Error>, what: &str| {
        assert!(matches!(r, Err(Error::Cancelled)), "{what}: {r:?}");
    };
    for opts in [lattice(), on_demand()] {
        cancelled(
            btvol::convolve::convolve_with_progress(&vol, &f, &opts, &p()).map(|_| ()),
            "convolve",
        );
    }
    cancelled(
        BtFilter::new_with_progress(Kernel::CubicBSpline, FilterOptions::LEAST_SQUARES, &p())
            .map(|_| ()),
        "filter",
    );
    let grid = unit_grid(6);
    cancelled(
        fit_with_progress(&|q| q[0] * q[1], &grid, &FitOptions::default(), &p()).map(|_| ()),
        "fit",
    );
    let bt = convolve(&vol, &f, &on_demand()).unwrap();
    let opts = MeshOptions::default();
    cancelled(
        extract_mesh_box_with_progress(&bt, 100.0, &opts, [0; 3], bt.dims().cubes, &p())
            .map(|_| ()),
        "mesh",
    );
    let cam = camera(&bt, 64, 48);
    let levels = [IsoLevel::opaque(100.0, [0.8, 0.6, 0.4])];
    cancelled(
        render_cpu_with_progress(&bt, &cam, &levels, &RenderOptions::default(), &p()).map(|_| ()),
        "render",
    );
    // Stopped at the first report, before any work: nothing was made.
    assert_eq!(bt.cache_stats().unwrap().made, 0);
}

#[test]
fn another_thread_cancels_a_convolution_part_way() {
    let vol = bucky(96);
    let f = filter();
    let (r, reached) = cancelled_part_way(0.3, |p| {
        btvol::convolve::convolve_with_progress(&vol, &f, &lattice(), p)
    });
    assert!(matches!(r, Err(Error::Cancelled)), "{:?}", r.map(|_| ()));
    assert!(reached > 0.3 && reached < 1.0, "reached {reached}");
}

#[test]
fn a_cancelled_mesh_keeps_only_whole_bricks_and_the_next_mesh_is_unchanged() {
    let vol = bucky(96);
    let bt = convolve(&vol, &filter(), &on_demand()).unwrap();
    let opts = MeshOptions {
        subdivisions: 3,
        ..MeshOptions::default()
    };
    let cubes = bt.dims().cubes;
    // Part way through the bricks (the first 30%), then part way through the cubes.
    for after in [0.05, 0.5] {
        let (r, reached) = cancelled_part_way(after, |p| {
            extract_mesh_box_with_progress(&bt, 100.0, &opts, [0; 3], cubes, p)
        });
        assert!(matches!(r, Err(Error::Cancelled)), "{:?}", r.map(|_| ()));
        assert!(reached < 1.0, "reached {reached}");
    }
    let after_cancel = extract_mesh(&bt, 100.0, &opts).unwrap();
    let fresh = convolve(&vol, &filter(), &on_demand()).unwrap();
    assert_eq!(after_cancel, extract_mesh(&fresh, 100.0, &opts).unwrap());
}

#[test]
fn a_render_is_cancelled_band_by_band() {
    let vol = bucky(48);
    let bt = convolve(&vol, &filter(), &lattice()).unwrap();
    let cam = camera(&bt, 640, 480);
    let levels = [IsoLevel::opaque(100.0, [0.8, 0.6, 0.4])];
    let opts = RenderOptions::default();
    let bands = AtomicUsize::new(0);
    let cb = |f: f64| {
        bands.fetch_add(1, Ordering::Relaxed);
        f < 0.25
    };
    let r = render_cpu_with_progress(&bt, &cam, &levels, &opts, &Progress::new(&cb));
    assert!(matches!(r, Err(Error::Cancelled)));
    // 30 bands of 16 rows: stopped after about a quarter of them.
    let n = bands.load(Ordering::Relaxed);
    assert!((7..=12).contains(&n), "{n} reports");
    let rec = Recorder::new();
    let cb = |x| rec.call(x);
    let img = render_cpu_with_progress(&bt, &cam, &levels, &opts, &Progress::new(&cb)).unwrap();
    assert_grows_to_one(&rec.seen(), "render");
    assert_eq!(img, btvol::render_cpu(&bt, &cam, &levels, &opts).unwrap());
}

#[test]
fn fits_and_filters_report_and_stop_part_way() {
    let rec = Recorder::new();
    let cb = |x| rec.call(x);
    let f = BtFilter::new_with_progress(
        Kernel::CubicBSpline,
        FilterOptions {
            fit: FitMode::LeastSquares,
            refinement: 2,
        },
        &Progress::new(&cb),
    )
    .unwrap();
    assert_grows_to_one(&rec.seen(), "least-squares filter");
    assert_eq!(
        f.bt().ordinates(),
        BtFilter::new(
            Kernel::CubicBSpline,
            FilterOptions {
                fit: FitMode::LeastSquares,
                refinement: 2
            }
        )
        .unwrap()
        .bt()
        .ordinates()
    );
    // A slow least-squares fit stopped in its conjugate-gradient iterations.
    let grid = unit_grid(1);
    let opts = FitOptions {
        refinement: 12,
        ..FitOptions::default()
    };
    let (r, reached) = cancelled_part_way(0.2, |p| {
        fit_with_progress(&|q| (q[0] * 7.0).sin() * q[1], &grid, &opts, p)
    });
    assert!(matches!(r, Err(Error::Cancelled)), "{:?}", r.map(|_| ()));
    assert!(reached < 1.0, "reached {reached}");
}
