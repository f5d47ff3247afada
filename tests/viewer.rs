//! The viewer, end to end: `btvol view` under a private Xvfb (lavapipe or GL for
//! the window), driven by xdotool, its window captured with xwd, the captures compared
//! with `render_cpu` for the camera and levels the viewer prints after each image.
//! Skipped, with a message, only when Xvfb, xdotool or xwd are missing
//! (`scripts/install-deps.sh` installs them).
//!
//! Tolerance of a capture against `render_cpu` (the image travels as an sRGB egui
//! texture, drawn 1:1 with nearest filtering, then read back through X):
//! mean |difference| <= [`MEAN_TOL`] per RGB channel over the view, and at least
//! [`WITHIN_FRAC`] of the pixels within [`PIXEL_TOL`] on every channel. The headless
//! image (no texture, no X) gets the GPU parity bound of tests/gpu.rs, mean <= 1/255.
//! Each comparison is checked to be discriminating: the image of a wrong camera (the
//! opposite rotation) or of the previous iso value must fail the same bound by far.

#![cfg(feature = "viewer")]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use btvol::render::colorize::{scalar_range, white_levels};
use btvol::render::{
    colorize, read_png, render_cpu, Camera, ColorSource, Image, IsoLevel, NamedColorMap,
};
use btvol::viewer::{self, FrameInfo, KernelChoice, ViewState, ViewerSource};
use btvol::BtVolume;

/// Mean |difference| per RGB channel of a capture, in 1/255.
const MEAN_TOL: f64 = 1.5;
/// Per-pixel tolerance of a capture, in 1/255.
const PIXEL_TOL: u8 = 6;
/// Fraction of the pixels of a capture that must be within PIXEL_TOL.
const WITHIN_FRAC: f64 = 0.99;
/// The size of the surface view in the tests.
const SIZE: [u32; 2] = [400, 300];

const BIN: &str = env!("CARGO_BIN_EXE_btvol");

/// One display test at a time: they share 2 cores with lavapipe.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The embedded default, as the viewer convolves it.
fn default_bt() -> &'static BtVolume {
    static BT: OnceLock<BtVolume> = OnceLock::new();
    BT.get_or_init(|| {
        let l = viewer::load(
            &ViewerSource::Default,
            KernelChoice::default(),
            &btvol::Progress::none(),
        )
        .unwrap();
        (*l.bt).clone()
    })
}

fn have(tool: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

fn tools_or_skip() -> bool {
    let missing: Vec<&str> = ["Xvfb", "xdotool", "xwd"]
        .into_iter()
        .filter(|t| !have(t))
        .collect();
    if missing.is_empty() {
        return true;
    }
    eprintln!(
        "skipped: {} not installed (apt-get install xvfb xdotool x11-apps, or bash scripts/install-deps.sh)",
        missing.join(", ")
    );
    false
}

fn runtime_dir() -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(d.path(), std::fs::Permissions::from_mode(0o700)).unwrap();
        d
    })
    .path()
    .to_path_buf()
}

/// A private X server on a free display number, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        let ready = |display: &str| {
            Command::new("xdotool")
                .arg("getdisplaygeometry")
                .env("DISPLAY", display)
                .stderr(Stdio::null())
                .output()
                .is_ok_and(|o| o.status.success())
        };
        let base = 40 + std::process::id() % 200;
        for n in base..base + 100 {
            if Path::new(&format!("/tmp/.X{n}-lock")).exists()
                || Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
            {
                continue;
            }
            let display = format!(":{n}");
            let mut child = Command::new("Xvfb")
                // -noreset: no server reset when the readiness probe, its only client, leaves.
                .args([
                    &display,
                    "-screen",
                    "0",
                    "1280x1024x24",
                    "-nolisten",
                    "tcp",
                    "-noreset",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start Xvfb");
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(10) {
                if let Ok(Some(_)) = child.try_wait() {
                    break; // display taken meanwhile: next number
                }
                // Ready when a client gets an answer.
                if ready(&display) {
                    return Xvfb { child, display };
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            stop(&mut child);
        }
        panic!("no free X display found for Xvfb");
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("DISPLAY", &self.display);
        c
    }

    fn xdotool(&self, args: &[&str]) -> String {
        let out = self
            .cmd("xdotool")
            .args(args)
            .output()
            .expect("run xdotool");
        assert!(
            out.status.success(),
            "xdotool {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }
}

/// SIGTERM (Xvfb then removes its lock file and socket), SIGKILL after 5 s.
fn stop(child: &mut Child) {
    let _ = Command::new("kill").arg(child.id().to_string()).status();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(5) {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        stop(&mut self.child);
    }
}

/// A running `btvol view` with its stdout lines.
struct Viewer {
    child: Child,
    lines: Receiver<String>,
    window: String,
    last_frame: u64,
}

impl Viewer {
    /// The viewer without the orientation axes (the view shows the image alone).
    fn start(x: &Xvfb, args: &[&str]) -> Viewer {
        Self::start_with_env(x, args, &[])
    }

    fn start_with_env(x: &Xvfb, args: &[&str], env: &[(&str, &str)]) -> Viewer {
        let args: Vec<&str> = ["--no-axes"].iter().chain(args).copied().collect();
        Self::start_with_overlays(x, &args, env)
    }

    /// The viewer with its overlays (axes on unless `args` say otherwise).
    fn start_with_overlays(x: &Xvfb, args: &[&str], env: &[(&str, &str)]) -> Viewer {
        let size = format!("{}x{}", SIZE[0], SIZE[1]);
        let mut child = x
            .cmd(BIN)
            .envs(env.iter().copied())
            .args(["view", "--size", &size])
            .args(args)
            .env("WINIT_X11_SCALE_FACTOR", "1")
            .env("XDG_RUNTIME_DIR", runtime_dir())
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::piped())
            .spawn()
            .expect("start btvol view");
        let out = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(|l| l.ok()) {
                println!("viewer: {l}");
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let t0 = Instant::now();
        let window = loop {
            let out = x
                .cmd("xdotool")
                .args(["search", "--name", "btvol view"])
                .output()
                .expect("run xdotool");
            let s = String::from_utf8_lossy(&out.stdout);
            if let Some(w) = s.lines().next() {
                break w.trim().to_string();
            }
            if let Ok(Some(st)) = child.try_wait() {
                panic!("btvol view exited before showing a window: {st}");
            }
            assert!(t0.elapsed() < Duration::from_secs(60), "no viewer window");
            std::thread::sleep(Duration::from_millis(100));
        };
        Viewer {
            child,
            lines,
            window,
            last_frame: 0,
        }
    }

    /// The next full-resolution `frame` line after the last one seen; also returns
    /// whether coarse frames came before it.
    fn next_full_frame(&mut self) -> (String, bool) {
        let deadline = Instant::now() + Duration::from_secs(120);
        let mut coarse = false;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .lines
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no new full frame within 120 s"));
            let Some(n) = FrameInfo::field(&line, "frame").and_then(|v| v.parse::<u64>().ok())
            else {
                continue;
            };
            if n <= self.last_frame {
                continue;
            }
            self.last_frame = n;
            if FrameInfo::field(&line, "res") == Some("full") {
                return (line, coarse);
            }
            coarse = true;
        }
    }

    /// The first full-resolution frame line that satisfies `want` (within 120 s).
    fn wait_full_frame(&mut self, what: &str, want: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .lines
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no frame with {what} within 120 s"));
            let Some(n) = FrameInfo::field(&line, "frame").and_then(|v| v.parse::<u64>().ok())
            else {
                continue;
            };
            self.last_frame = self.last_frame.max(n);
            if FrameInfo::field(&line, "res") == Some("full") && want(&line) {
                return line;
            }
        }
    }

    /// Waits until the viewer has been idle (no new line) for `quiet`, returns the last
    /// full frame line seen, if any.
    fn settle(&mut self, quiet: Duration) -> Option<String> {
        let mut last = None;
        while let Ok(line) = self.lines.recv_timeout(quiet) {
            if let Some(n) = FrameInfo::field(&line, "frame").and_then(|v| v.parse::<u64>().ok()) {
                self.last_frame = self.last_frame.max(n);
                if FrameInfo::field(&line, "res") == Some("full") {
                    last = Some(line);
                }
            }
        }
        last
    }

    fn focus(&self, x: &Xvfb) {
        x.xdotool(&["windowfocus", "--sync", &self.window]);
    }

    fn key(&self, x: &Xvfb, key: &str) {
        self.focus(x);
        x.xdotool(&["key", key]);
    }

    /// A left-button drag from `(x0, y0)` by `(dx, dy)` pixels of the window, in steps.
    fn drag(&self, x: &Xvfb, from: [i32; 2], by: [i32; 2], button: &str) {
        self.focus(x);
        let mv = |p: [i32; 2]| {
            x.xdotool(&[
                "mousemove",
                "--window",
                &self.window,
                &p[0].to_string(),
                &p[1].to_string(),
            ]);
        };
        mv(from);
        std::thread::sleep(Duration::from_millis(100));
        x.xdotool(&["mousedown", button]);
        let steps = 12;
        for i in 1..=steps {
            std::thread::sleep(Duration::from_millis(40));
            mv([from[0] + by[0] * i / steps, from[1] + by[1] * i / steps]);
        }
        std::thread::sleep(Duration::from_millis(100));
        x.xdotool(&["mouseup", button]);
    }

    /// Presses `key` and requires the viewer to exit with status 0.
    fn quit_with(self, x: &Xvfb, key: &str) {
        self.key(x, key);
        let st = self.wait_exit();
        assert!(st.success(), "btvol view exited with {st} after {key}");
    }

    fn wait_exit(mut self) -> std::process::ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st;
            }
            if t0.elapsed() > Duration::from_secs(20) {
                let _ = self.child.kill();
                panic!("btvol view did not exit on the quit key");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The window's pixels as RGB rows (`xwd`, ZPixmap of 24 or 32 bits per pixel).
fn capture(x: &Xvfb, window: &str) -> (u32, u32, Vec<[u8; 3]>) {
    let out = x
        .cmd("xwd")
        .args(["-silent", "-id", window])
        .output()
        .expect("run xwd");
    assert!(
        out.status.success(),
        "xwd: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    parse_xwd(&out.stdout)
}

fn parse_xwd(b: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    let be = |i: usize| u32::from_be_bytes(b[4 * i..4 * i + 4].try_into().unwrap());
    let (header, format, w, h) = (be(0) as usize, be(2), be(4), be(5));
    let (lsb_first, bpp, bpl) = (be(7) == 0, be(11) as usize, be(12) as usize);
    let masks = [be(14), be(15), be(16)];
    let ncolors = be(19) as usize;
    assert_eq!(format, 2, "xwd: ZPixmap expected");
    assert!(bpp == 24 || bpp == 32, "xwd: {bpp} bits per pixel");
    let data = &b[header + 12 * ncolors..];
    let mut px = Vec::with_capacity((w * h) as usize);
    for y in 0..h as usize {
        for xx in 0..w as usize {
            let o = y * bpl + xx * bpp / 8;
            let bytes = &data[o..o + bpp / 8];
            let mut v = 0u32;
            for (i, &byte) in bytes.iter().enumerate() {
                let shift = if lsb_first {
                    8 * i
                } else {
                    8 * (bytes.len() - 1 - i)
                };
                v |= (byte as u32) << shift;
            }
            px.push(masks.map(|m| ((v & m) >> m.trailing_zeros()) as u8));
        }
    }
    (w, h, px)
}

/// The view's rectangle `rect=x,y,w,h` of a frame line, cut out of a capture.
fn view_region(cap: &(u32, u32, Vec<[u8; 3]>), line: &str) -> Vec<[u8; 3]> {
    let r: Vec<u32> = FrameInfo::field(line, "rect")
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let (w, h, px) = cap;
    assert!(
        r[0] + r[2] <= *w && r[1] + r[3] <= *h,
        "rect {r:?} outside {w}x{h}"
    );
    let mut out = Vec::new();
    for y in r[1]..r[1] + r[3] {
        for x in r[0]..r[0] + r[2] {
            out.push(px[(y * w + x) as usize]);
        }
    }
    out
}

struct Diff {
    mean: f64,
    within: f64,
    coverage: f64,
}

/// Mean |difference| (1/255, RGB), fraction within PIXEL_TOL, and agreement on which
/// pixels show the surface (the CPU image's depth) versus the background.
fn diff(shot: &[[u8; 3]], cpu: &Image) -> Diff {
    assert_eq!(shot.len(), cpu.depth.len());
    let bg = viewer::BACKGROUND.map(|c| (c * 255.0).round() as u8);
    let (mut sum, mut within, mut agree) = (0u64, 0usize, 0usize);
    for (i, s) in shot.iter().enumerate() {
        let c = &cpu.rgba[4 * i..4 * i + 3];
        let d: Vec<u8> = (0..3).map(|k| s[k].abs_diff(c[k])).collect();
        sum += d.iter().map(|&v| v as u64).sum::<u64>();
        within += usize::from(d.iter().all(|&v| v <= PIXEL_TOL));
        let shows = (0..3).any(|k| s[k].abs_diff(bg[k]) > 3);
        agree += usize::from(shows == cpu.depth[i].is_finite());
    }
    let n = shot.len() as f64;
    Diff {
        mean: sum as f64 / (3.0 * n),
        within: within as f64 / n,
        coverage: agree as f64 / n,
    }
}

fn passes(d: &Diff) -> bool {
    d.mean <= MEAN_TOL && d.within >= WITHIN_FRAC
}

/// A wrong image misses the bound by far: more than 5x the pixels out of tolerance,
/// or a mean difference over 2x the bound (the surface covers a small part of the view,
/// so the mean alone is diluted by the background).
fn fails_by_far(d: &Diff) -> bool {
    1.0 - d.within > 5.0 * (1.0 - WITHIN_FRAC) || d.mean > 2.0 * MEAN_TOL
}

/// Discrimination: `render_cpu`'s image for `camera` and the levels of `line` (a wrong
/// camera or wrong levels) must fail the capture bound by far.
fn assert_wrong_image_fails(shot: &[[u8; 3]], camera: &Camera, line: &str, what: &str) {
    let d = diff(
        shot,
        &cpu_image(camera, &FrameInfo::parse_levels(line).unwrap()),
    );
    eprintln!(
        "{what}: mean diff {:.3}/255, {:.2}% within",
        d.mean,
        100.0 * d.within
    );
    assert!(fails_by_far(&d), "{what} would pass");
}

fn cpu_image(camera: &Camera, levels: &[IsoLevel]) -> Image {
    render_cpu(default_bt(), camera, levels, &viewer::render_options()).unwrap()
}

/// Compares the view in the window with render_cpu of the frame line's camera and
/// levels, retrying a few times while the presentation may lag behind the line.
fn assert_window_matches(x: &Xvfb, v: &Viewer, line: &str, what: &str) -> Vec<[u8; 3]> {
    assert_window_shows(x, v, default_bt(), line, what)
}

/// [`assert_window_matches`] for the volume `bt`.
fn assert_window_shows(
    x: &Xvfb,
    v: &Viewer,
    bt: &BtVolume,
    line: &str,
    what: &str,
) -> Vec<[u8; 3]> {
    let cam = FrameInfo::parse_camera(line).unwrap();
    let levels = FrameInfo::parse_levels(line).unwrap();
    let cpu = render_cpu(bt, &cam, &levels, &viewer::render_options()).unwrap();
    assert!(
        cpu.hit_count() > cpu.depth.len() / 20,
        "{what}: surface too small"
    );
    let mut last = None;
    for _ in 0..10 {
        let shot = view_region(&capture(x, &v.window), line);
        let d = diff(&shot, &cpu);
        eprintln!(
            "{what}: mean diff {:.3}/255, {:.2}% within {PIXEL_TOL}/255, surface/background agree on {:.2}%",
            d.mean,
            100.0 * d.within,
            100.0 * d.coverage
        );
        if passes(&d) && d.coverage >= 0.99 {
            return shot;
        }
        last = Some(d);
        std::thread::sleep(Duration::from_millis(300));
    }
    let d = last.unwrap();
    panic!(
        "{what}: the window does not show render_cpu's image: mean {:.3}/255 (<= {MEAN_TOL}), \
         {:.2}% within {PIXEL_TOL}/255 (>= {}%), coverage {:.2}%",
        d.mean,
        100.0 * d.within,
        100.0 * WITHIN_FRAC,
        100.0 * d.coverage
    );
}

/// With BTVOL_REQUIRE_GPU set (CI, lavapipe installed) the wgpu renderer must draw.
fn require_gpu_path(line: &str) {
    let path = FrameInfo::field(line, "path").unwrap();
    eprintln!("render path: {path}");
    if std::env::var_os("BTVOL_REQUIRE_GPU").is_some() {
        assert_eq!(
            path, "gpu",
            "BTVOL_REQUIRE_GPU is set but the viewer used the CPU renderer"
        );
    }
}

fn iso_of(line: &str) -> f64 {
    FrameInfo::parse_levels(line).unwrap()[0].value
}

#[test]
fn viewer_shows_the_default_surface_rotates_moves_the_iso_and_quits() {
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let mut v = Viewer::start(&x, &["--renderer", "gpu"]);

    // 1. The first image: the embedded default at iso 50, the initial camera.
    let (first, _) = v.next_full_frame();
    let first_cam = FrameInfo::parse_camera(&first).unwrap();
    assert_eq!(
        first_cam,
        ViewState::new(default_bt(), SIZE, false).camera,
        "the first frame's camera is the initial view of a {SIZE:?} view"
    );
    assert_eq!(iso_of(&first), viewer::DEFAULT_ISO);
    require_gpu_path(&first);
    assert_window_matches(&x, &v, &first, "first frame");
    v.settle(Duration::from_millis(500));

    // 2. A left drag of 120 pixels to the right orbits 120 x 0.5 degrees about the
    //    camera's up axis, the eye going left; the window shows that camera.
    let drag = 120;
    v.drag(&x, [270 + 100, 150], [drag, 0], "1");
    let expected = first_cam.orbit(-(drag as f64) * viewer::view::ORBIT_PER_PIXEL, 0.0);
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6 * 200.0);
    let rot = v.wait_full_frame("the camera of the whole drag", |l| {
        let c = FrameInfo::parse_camera(l).unwrap();
        close(c.eye, expected.eye) && close(c.up, expected.up)
    });
    let cam = FrameInfo::parse_camera(&rot).unwrap();
    let (right, _, _) = first_cam.basis();
    let moved: f64 = (0..3)
        .map(|k| (cam.eye[k] - first_cam.eye[k]) * right[k])
        .sum();
    assert!(
        moved < 0.0,
        "dragging right moves the eye left (moved {moved})"
    );
    let shot = assert_window_matches(&x, &v, &rot, "after the drag");
    // Discrimination: the opposite rotation does not pass.
    let wrong = first_cam.orbit(drag as f64 * viewer::view::ORBIT_PER_PIXEL, 0.0);
    assert_wrong_image_fails(&shot, &wrong, &rot, "the opposite rotation");

    // 3. Page Up and '=' twice raise the selected iso level by 10% + 2 x 1% of the range.
    v.key(&x, "Prior");
    for _ in 0..2 {
        std::thread::sleep(Duration::from_millis(60));
        v.key(&x, "equal");
    }
    let [lo, hi] = default_bt().value_range();
    let step = 0.01 * (hi as f64 - lo as f64);
    let want = viewer::DEFAULT_ISO + 12.0 * step;
    let after = v.wait_full_frame("iso +12%", |l| (iso_of(l) - want).abs() < 1e-6 * want);
    assert_eq!(FrameInfo::parse_camera(&after), Some(cam));
    let shot = assert_window_matches(&x, &v, &after, "after the iso change");
    assert_wrong_image_fails(&shot, &cam, &rot, "the previous iso");
    // '-' moves it back by one step.
    v.key(&x, "minus");
    v.wait_full_frame("iso -1%", |l| {
        (iso_of(l) - (want - step)).abs() < 1e-6 * want
    });

    // 4. Q quits with status 0.
    v.settle(Duration::from_millis(300));
    v.quit_with(&x, "q");
}

#[test]
fn cpu_fallback_is_progressive_and_exact_when_still() {
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let shots = tempfile::tempdir().unwrap();
    let mut v = Viewer::start(
        &x,
        &[
            "--renderer",
            "cpu",
            "--screenshot-dir",
            shots.path().to_str().unwrap(),
        ],
    );
    let (first, _) = v.next_full_frame();
    assert_eq!(FrameInfo::field(&first, "path"), Some("cpu"));
    assert_window_matches(&x, &v, &first, "cpu first frame");
    v.settle(Duration::from_millis(500));
    v.drag(&x, [270 + 200, 100], [-40, 60], "1");
    let (line, coarse) = v.next_full_frame();
    assert!(coarse, "coarse frames while dragging on the CPU path");
    let line = v.settle(Duration::from_millis(2000)).unwrap_or(line);
    assert_ne!(
        FrameInfo::parse_camera(&line),
        FrameInfo::parse_camera(&first)
    );
    assert_window_matches(&x, &v, &line, "cpu after the drag");
    // Tets figure: the active tetrahedra of the level.
    let tets: usize = FrameInfo::field(&line, "tets").unwrap().parse().unwrap();
    assert_eq!(
        tets,
        default_bt().count_active_tets(&[iso_of(&line)]).unwrap()
    );
    // S writes the image as PNG and prints the path.
    v.key(&x, "s");
    let t0 = Instant::now();
    let path = loop {
        let l = v
            .lines
            .recv_timeout(Duration::from_secs(30))
            .expect("screenshot line");
        if let Some(p) = l.strip_prefix("screenshot: ") {
            break PathBuf::from(p);
        }
        assert!(t0.elapsed() < Duration::from_secs(30));
    };
    let (w, h, rgba) = read_png(&path).unwrap();
    let cam = FrameInfo::parse_camera(&line).unwrap();
    let cpu = cpu_image(&cam, &FrameInfo::parse_levels(&line).unwrap());
    assert_eq!((w, h), (cpu.width, cpu.height));
    assert_eq!(rgba, cpu.rgba, "the CPU path's PNG is render_cpu's image");
    v.quit_with(&x, "Escape");
}

#[test]
fn gl_window_falls_back_to_the_cpu_renderer() {
    // wgpu's GL backend (Mesa llvmpipe) presents the window but cannot run the BT
    // renderer (no float render targets): the viewer must notice and use the CPU one.
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let mut v = Viewer::start_with_env(&x, &["--renderer", "gpu"], &[("WGPU_BACKEND", "gl")]);
    let (first, _) = v.next_full_frame();
    assert_eq!(FrameInfo::field(&first, "path"), Some("cpu"));
    assert_window_matches(&x, &v, &first, "GL window, CPU fallback");
    v.settle(Duration::from_millis(300));
    v.quit_with(&x, "q");
}

#[test]
fn headless_renders_the_first_frame_without_a_display() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("first.png");
    let size = format!("{}x{}", SIZE[0], SIZE[1]);
    let res = Command::new(BIN)
        .args([
            "view",
            "--renderer",
            "gpu",
            "--headless",
            out.to_str().unwrap(),
        ])
        .args(["--size", &size])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", runtime_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&res.stderr));
    assert!(res.status.success());
    let line = stdout
        .lines()
        .find(|l| l.starts_with("frame="))
        .expect("a frame line");
    let cam = FrameInfo::parse_camera(line).unwrap();
    assert_eq!(cam, ViewState::new(default_bt(), SIZE, false).camera);
    let levels = FrameInfo::parse_levels(line).unwrap();
    assert_eq!(levels, viewer::first_levels(viewer::DEFAULT_ISO));
    require_gpu_path(line);
    let (w, h, rgba) = read_png(&out).unwrap();
    assert_eq!([w, h], SIZE);
    let cpu = cpu_image(&cam, &levels);
    let mean = rgba
        .iter()
        .zip(&cpu.rgba)
        .map(|(a, b)| a.abs_diff(*b) as f64)
        .sum::<f64>()
        / rgba.len() as f64;
    eprintln!(
        "headless ({}): mean diff {mean:.4}/255",
        FrameInfo::field(line, "path").unwrap()
    );
    assert!(mean <= 1.0, "headless image vs render_cpu: mean {mean}/255");
    assert!(cpu.hit_count() > cpu.depth.len() / 20);
}

#[test]
fn auto_renderer_draws_a_synthetic_input_on_the_cpu_where_the_adapter_is_software() {
    // `btvol view`'s input options (here --synthetic) and the default renderer choice:
    // on a software adapter (lavapipe in CI) or none the CPU ray tracer draws, and the
    // viewer says why; on a hardware GPU the wgpu renderer does.
    let hardware = btvol::render::gpu::GpuContext::new().is_ok_and(|c| !c.is_software());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ml.png");
    let res = Command::new(BIN)
        .args([
            "view",
            "--synthetic",
            "ml:24",
            "--iso",
            "0.5",
            "--size",
            "160x120",
        ])
        .args(["--headless", out.to_str().unwrap()])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", runtime_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    let stderr = String::from_utf8_lossy(&res.stderr);
    eprintln!("{stdout}{stderr}");
    assert!(res.status.success());
    let line = stdout
        .lines()
        .find(|l| l.starts_with("frame="))
        .expect("a frame line");
    let path = if hardware { "gpu" } else { "cpu" };
    assert_eq!(FrameInfo::field(line, "path"), Some(path));
    if std::env::var_os("BTVOL_REQUIRE_GPU").is_some() && !hardware {
        assert!(stderr.contains("software adapter"), "{stderr}");
    }
    let levels = FrameInfo::parse_levels(line).unwrap();
    assert_eq!(levels.len(), 1);
    assert_eq!(levels[0].value, 0.5);
    // The same image as render_cpu of the same input, camera and level.
    let vol = btvol::synthetic::marschner_lobb_volume(24).unwrap();
    let bt =
        viewer::convolve_volume(&vol, KernelChoice::default(), &btvol::Progress::none()).unwrap();
    let cam = FrameInfo::parse_camera(line).unwrap();
    let cpu = render_cpu(&bt, &cam, &levels, &viewer::render_options()).unwrap();
    assert!(cpu.hit_count() > cpu.depth.len() / 20);
    let (w, h, rgba) = read_png(&out).unwrap();
    assert_eq!((w, h), (160, 120));
    if hardware {
        let mean = rgba
            .iter()
            .zip(&cpu.rgba)
            .map(|(a, b)| a.abs_diff(*b) as f64)
            .sum::<f64>()
            / rgba.len() as f64;
        assert!(mean <= 1.0, "GPU image vs render_cpu: mean {mean}/255");
    } else {
        assert_eq!(rgba, cpu.rgba, "the CPU path's PNG is render_cpu's image");
    }
}

#[test]
fn view_rejects_bad_arguments_in_one_line() {
    for args in [
        &["view", "--size", "0x10", "--headless", "x.png"][..],
        &["view", "--kernel", "nope"][..],
        &["view", "/nonexistent/volume.nrrd", "--headless", "x.png"][..],
        &[
            "view",
            "--color-by",
            "/nonexistent/x.nrrd",
            "--headless",
            "x.png",
        ][..],
        &["view", "--colormap", "jet"][..],
    ] {
        let res = Command::new(BIN).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&res.stderr);
        assert!(!res.status.success(), "{args:?} succeeded");
        let first = err.lines().next().unwrap_or("");
        assert!(first.starts_with("btvol: error: "), "{args:?}: {err}");
    }
}

/// `shot` with the pixels inside the window rectangles `masks` (overlays drawn over
/// the view) taken from `expected`, so that the rest can be compared.
fn masked(shot: &[[u8; 3]], expected: &Image, line: &str, masks: &[[u32; 4]]) -> Vec<[u8; 3]> {
    let r: [u32; 4] = FrameInfo::parse_numbers(line, "rect").unwrap();
    let w = r[2] as usize;
    let mut out = shot.to_vec();
    for (i, p) in out.iter_mut().enumerate() {
        let (x, y) = ((i % w) as u32 + r[0], (i / w) as u32 + r[1]);
        if masks
            .iter()
            .any(|m| x >= m[0] && x < m[0] + m[2] && y >= m[1] && y < m[1] + m[3])
        {
            p.copy_from_slice(&expected.rgba[4 * i..4 * i + 3]);
        }
    }
    out
}

/// True when some pixel of `shot` inside the window rectangle `m` is within `tol` of `c`.
fn has_color(shot: &[[u8; 3]], line: &str, m: [u32; 4], c: [u8; 3], tol: u8) -> bool {
    let r: [u32; 4] = FrameInfo::parse_numbers(line, "rect").unwrap();
    (m[1]..m[1] + m[3]).any(|y| {
        (m[0]..m[0] + m[2]).any(|x| {
            let i = ((y - r[1]) * r[2] + (x - r[0])) as usize;
            (0..3).all(|k| shot[i][k].abs_diff(c[k]) <= tol)
        })
    })
}

/// The depth-coloured image of a frame line: render_cpu with white levels, coloured by
/// the library's post-pass over the line's colour range.
fn depth_colored(line: &str, map: NamedColorMap) -> Image {
    let cam = FrameInfo::parse_camera(line).unwrap();
    let levels = white_levels(&FrameInfo::parse_levels(line).unwrap());
    let mut img = cpu_image(&cam, &levels);
    let range: [f64; 2] = FrameInfo::parse_numbers(line, "color_range").unwrap();
    let depths: Vec<f64> = img.depth.iter().map(|&d| d as f64).collect();
    let visible = scalar_range(&depths).unwrap();
    assert!(
        (0..2).all(|k| (range[k] - visible[k]).abs() <= 1e-4 * visible[1]),
        "colour range {range:?}, visible depths {visible:?}"
    );
    img.rgba = colorize(&img, &cam, &ColorSource::Depth, map, Some(range))
        .unwrap()
        .rgba;
    img
}

#[test]
fn depth_colouring_matches_the_post_pass_with_a_scalar_bar_and_axes() {
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let args = [
        "--renderer",
        "cpu",
        "--color-by",
        "depth",
        "--colormap",
        "cool-warm",
    ];
    let mut v = Viewer::start_with_overlays(&x, &args, &[]);
    let (line, _) = v.next_full_frame();
    assert_eq!(FrameInfo::field(&line, "color_by"), Some("depth"));
    assert_eq!(FrameInfo::field(&line, "colormap"), Some("cool-warm"));
    let expected = depth_colored(&line, NamedColorMap::CoolWarm);
    let cam = FrameInfo::parse_camera(&line).unwrap();
    let plain = cpu_image(&cam, &FrameInfo::parse_levels(&line).unwrap());
    // The bar and the axes are drawn over the view, where the frame line says.
    let mut found = None;
    for _ in 0..10 {
        v.settle(Duration::from_millis(300));
        let shot = view_region(&capture(&x, &v.window), &line);
        let bar: [u32; 4] = FrameInfo::parse_numbers(&line, "bar").expect("a scalar bar");
        let axes: [u32; 4] = FrameInfo::parse_numbers(&line, "axes").expect("axes");
        let d = diff(&masked(&shot, &expected, &line, &[bar, axes]), &expected);
        eprintln!(
            "depth colouring: mean diff {:.3}/255, {:.2}% within",
            d.mean,
            100.0 * d.within
        );
        if passes(&d) {
            found = Some((shot, bar, axes));
            break;
        }
    }
    let (shot, bar, axes) = found.expect("the window shows the depth-coloured image");
    // Discrimination: the levels' own colours do not pass.
    let d = diff(&masked(&shot, &plain, &line, &[bar, axes]), &plain);
    assert!(fails_by_far(&d), "the uncoloured image would pass");
    // The bar shows both ends of the map; the axes are red, green and blue.
    let ends = NamedColorMap::CoolWarm.stops();
    for c in [ends[0], ends[ends.len() - 1]] {
        let c8 = viewer::color_to_srgb8(c);
        assert!(has_color(&shot, &line, bar, c8, 12), "bar lacks {c8:?}");
    }
    for c in [[235, 70, 70], [70, 205, 70], [90, 130, 255]] {
        assert!(has_color(&shot, &line, axes, c, 40), "axes lack {c:?}");
    }
    // C (no second array): back to the levels' colours, no bar; A hides the axes.
    v.key(&x, "c");
    let back = v.wait_full_frame("no colouring", |l| {
        FrameInfo::field(l, "color_by").is_none()
    });
    assert_eq!(FrameInfo::field(&back, "bar"), None);
    v.key(&x, "a");
    std::thread::sleep(Duration::from_millis(300));
    assert_window_matches(&x, &v, &back, "levels' colours after C and A");
    v.quit_with(&x, "q");
}

/// Triangle and vertex counts of a binary PLY of one surface, checking its layout.
fn ply_counts(path: &Path) -> (usize, usize) {
    let b = std::fs::read(path).unwrap();
    let end = b"end_header\n";
    let h = b.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&b[..h]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |el: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {el} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    assert_eq!(b.len(), h + 24 * nv + 13 * nf, "PLY size");
    (nv, nf)
}

#[test]
fn export_key_writes_the_mesh_of_the_shown_level() {
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ml.ply");
    let args = [
        "--synthetic",
        "ml:24",
        "--iso",
        "0.5",
        "--renderer",
        "cpu",
        "--export-mesh",
        out.to_str().unwrap(),
    ];
    let mut v = Viewer::start(&x, &args);
    v.next_full_frame();
    v.key(&x, "e");
    let t0 = Instant::now();
    let (path, tris) = loop {
        let l = v
            .lines
            .recv_timeout(Duration::from_secs(60))
            .expect("an exported line");
        if let Some(rest) = l.strip_prefix("exported: ") {
            let (p, n) = rest.rsplit_once(" triangles=").unwrap();
            break (PathBuf::from(p), n.parse::<usize>().unwrap());
        }
        assert!(t0.elapsed() < Duration::from_secs(60));
    };
    assert_eq!(path, out);
    let vol = btvol::synthetic::marschner_lobb_volume(24).unwrap();
    let bt =
        viewer::convolve_volume(&vol, KernelChoice::default(), &btvol::Progress::none()).unwrap();
    let mesh = btvol::mesh::extract_mesh(&bt, 0.5, &btvol::mesh::MeshOptions::default()).unwrap();
    assert!(mesh.triangles.len() > 1000);
    assert_eq!(tris, mesh.triangles.len());
    assert_eq!(
        ply_counts(&out),
        (mesh.positions.len(), mesh.triangles.len())
    );
    v.quit_with(&x, "q");
}

#[test]
fn headless_colours_by_a_second_array() {
    // `--color-by FILE`: the value of a second volume (here x on the same grid) at
    // each hit, through the CLI, equal to the library's post-pass of render_cpu.
    let hardware = btvol::render::gpu::GpuContext::new().is_ok_and(|c| !c.is_software());
    let dir = tempfile::tempdir().unwrap();
    let vol = btvol::synthetic::marschner_lobb_volume(24).unwrap();
    let ramp = btvol::SampledVolume::from_fn(vol.dims(), vol.transform(), |p| p[0]).unwrap();
    let array = dir.path().join("x.nrrd");
    btvol::io::write_volume(&array, &ramp, &btvol::io::WriteOptions::default()).unwrap();
    // What the viewer reads back (the file's own transform and samples).
    let ramp = btvol::io::read_volume(&array, &btvol::io::ReadOptions::default()).unwrap();
    let out = dir.path().join("ml.png");
    let res = Command::new(BIN)
        .args([
            "view",
            "--synthetic",
            "ml:24",
            "--iso",
            "0.5",
            "--size",
            "160x120",
        ])
        .args([
            "--color-by",
            array.to_str().unwrap(),
            "--colormap",
            "viridis",
        ])
        .args(["--headless", out.to_str().unwrap()])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", runtime_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&res.stderr));
    assert!(res.status.success());
    let line = stdout.lines().find(|l| l.starts_with("frame=")).unwrap();
    assert_eq!(FrameInfo::field(line, "color_by"), Some("array"));
    let [lo, hi] = ramp.range();
    let range: [f64; 2] = FrameInfo::parse_numbers(line, "color_range").unwrap();
    assert_eq!(range, [lo as f64, hi as f64]);
    let bt =
        viewer::convolve_volume(&vol, KernelChoice::default(), &btvol::Progress::none()).unwrap();
    let cam = FrameInfo::parse_camera(line).unwrap();
    let levels = white_levels(&FrameInfo::parse_levels(line).unwrap());
    let cpu = render_cpu(&bt, &cam, &levels, &viewer::render_options()).unwrap();
    let want = colorize(
        &cpu,
        &cam,
        &ColorSource::Array(&ramp),
        NamedColorMap::Viridis,
        Some(range),
    )
    .unwrap();
    let (_, _, rgba) = read_png(&out).unwrap();
    if hardware {
        let mean = rgba
            .iter()
            .zip(&want.rgba)
            .map(|(a, b)| a.abs_diff(*b) as f64)
            .sum::<f64>()
            / rgba.len() as f64;
        assert!(mean <= 1.0, "GPU image vs the post-pass: mean {mean}/255");
    } else {
        assert_eq!(
            rgba, want.rgba,
            "the CPU path's PNG is the post-pass of render_cpu"
        );
    }
    // Not the plain render, and not depth colouring.
    assert_ne!(
        want.rgba,
        render_cpu(
            &bt,
            &cam,
            &FrameInfo::parse_levels(line).unwrap(),
            &viewer::render_options()
        )
        .unwrap()
        .rgba
    );
    let by_depth = colorize(
        &cpu,
        &cam,
        &ColorSource::Depth,
        NamedColorMap::Viridis,
        None,
    )
    .unwrap();
    assert_ne!(want.rgba, by_depth.rgba);
}

/// Types `path` into the file browser (O) and presses Return.
fn open_in_browser(x: &Xvfb, v: &Viewer, path: &Path) {
    v.key(x, "o");
    std::thread::sleep(Duration::from_millis(500));
    // The path field of the browser window, which opens at the window's top left.
    x.xdotool(&[
        "mousemove",
        "--window",
        &v.window,
        "190",
        "50",
        "click",
        "1",
    ]);
    std::thread::sleep(Duration::from_millis(200));
    x.xdotool(&["key", "ctrl+a"]);
    x.xdotool(&["type", "--delay", "10", path.to_str().unwrap()]);
    x.xdotool(&["key", "Return"]);
}

#[test]
fn open_in_the_file_browser_loads_a_file_and_survives_a_bad_one() {
    if !tools_or_skip() {
        return;
    }
    let _g = serial();
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.nrrd");
    std::fs::write(&bad, "not a volume\n").unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.nrrd");
    let mut v = Viewer::start(&x, &["--renderer", "cpu"]);
    let (first, _) = v.next_full_frame();
    let window = v.window.clone();
    let title = || x.xdotool(&["getwindowname", &window]);
    assert!(title().ends_with("synthetic bucky 64^3"), "{}", title());
    // A file that fails to read: the viewer goes on showing the old volume.
    open_in_browser(&x, &v, &bad);
    std::thread::sleep(Duration::from_millis(1500));
    assert!(v.child.try_wait().unwrap().is_none(), "the viewer exited");
    assert!(title().ends_with("synthetic bucky 64^3"));
    assert_window_matches(&x, &v, &first, "after a bad file");
    // A good one replaces it, with its own initial view and Otsu level.
    open_in_browser(&x, &v, &good);
    let tiny = viewer::load(
        &ViewerSource::File(good.clone()),
        KernelChoice::default(),
        &btvol::Progress::none(),
    )
    .unwrap();
    let want = ViewState::new(&tiny.bt, SIZE, false).camera;
    let line = v.wait_full_frame("the opened file's view", |l| {
        FrameInfo::parse_camera(l) == Some(want)
    });
    assert_eq!(
        iso_of(&line),
        btvol::iso::default_iso(&tiny.bt),
        "Otsu's level of the new volume"
    );
    assert!(title().ends_with("tiny.nrrd"), "{}", title());
    assert_window_shows(&x, &v, &tiny.bt, &line, "the opened file");
    v.quit_with(&x, "q");
}
