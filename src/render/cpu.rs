//! The CPU renderer: one exact ray trace per pixel (or per sub-sample), rayon over
//! bands of rows, front-to-back compositing of every iso level.

use rayon::prelude::*;

use crate::btvolume::BtVolume;
use crate::error::{check_memory, invalid, try_filled, Result};
use crate::progress::Progress;
use crate::render::camera::RayGenerator;
use crate::render::trace::{Hit, PreparedTrace};
use crate::render::{shade, trace, validate_levels, Camera, Image, IsoLevel, Ray, RenderOptions};

/// Rows per parallel job. Every pixel is computed on its own, so the image does not
/// depend on how the jobs are shared among threads.
const BAND_ROWS: usize = 16;

/// Columns of the tiles a job walks through, left to right.
const TILE_COLS: usize = 16;

/// Accumulated opacity at which a ray stops.
const OPAQUE: f64 = 0.9999;

/// Colour, opacity and first-hit depth of one ray (on demand: after making the bricks
/// of the levels, see [`trace`]).
pub fn shade_ray(
    bt: &BtVolume,
    ray: &Ray,
    levels: &[IsoLevel],
    isos: &[f64],
    opts: &RenderOptions,
) -> Result<([f64; 3], f64, f64)> {
    let mut acc = Composite::new();
    trace(bt, ray, isos, 0.0, f64::INFINITY, |hit| {
        acc.add(bt, hit, ray, levels, opts)
    })?;
    Ok((acc.color, acc.alpha, acc.depth))
}

/// [`shade_ray`] with the volume and levels prepared once for many rays.
#[must_use]
#[inline(always)]
pub fn shade_ray_prepared(
    prepared: &PreparedTrace<'_>,
    ray: &Ray,
    levels: &[IsoLevel],
    opts: &RenderOptions,
) -> ([f64; 3], f64, f64) {
    let mut acc = Composite::new();
    let bt = prepared.bt();
    prepared.trace(ray, 0.0, f64::INFINITY, |hit| {
        acc.add(bt, hit, ray, levels, opts)
    });
    (acc.color, acc.alpha, acc.depth)
}

/// Front-to-back compositing state of one ray.
struct Composite {
    color: [f64; 3],
    alpha: f64,
    depth: f64,
}

impl Composite {
    fn new() -> Self {
        Self {
            color: [0.0; 3],
            alpha: 0.0,
            depth: f64::INFINITY,
        }
    }

    /// Adds a hit; false once the ray is opaque.
    #[inline(always)]
    fn add(
        &mut self,
        bt: &BtVolume,
        hit: &Hit,
        ray: &Ray,
        levels: &[IsoLevel],
        opts: &RenderOptions,
    ) -> bool {
        if self.depth.is_infinite() {
            self.depth = hit.t;
        }
        let lv = &levels[hit.level];
        let alpha = lv.opacity as f64;
        if alpha > 0.0 {
            let g = bt.shading_gradient(hit.position, hit.gradient, opts.normals);
            let s = shade(g, ray.dir, lv.color, &opts.shading);
            let w = (1.0 - self.alpha) * alpha;
            for (c, s) in self.color.iter_mut().zip(s) {
                *c += w * s;
            }
            self.alpha += w;
        }
        self.alpha < OPAQUE
    }
}

/// Renders the isosurfaces of `levels` as seen by `camera`. Fails with
/// [`Error::TooLarge`](crate::Error::TooLarge) when the image (8 bytes per pixel) exceeds
/// [`memory_limit`](crate::error::memory_limit).
pub fn render_cpu(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
) -> Result<Image> {
    render_cpu_with_progress(bt, camera, levels, opts, &Progress::none())
}

/// [`render_cpu`] reporting to `progress`; [`Error::Cancelled`](crate::Error) when it
/// is cancelled.
pub fn render_cpu_with_progress(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    progress: &Progress,
) -> Result<Image> {
    camera.validate()?;
    validate_levels(levels)?;
    opts.validate()?;
    bt.check_isos(levels.iter().map(|l| l.value))?;
    let n = camera.width as usize * camera.height as usize;
    check_memory(n.saturating_mul(8), "the image")?;
    let mut rgba = try_filled(4 * n, 0u8, "the image")?;
    let mut depth = try_filled(n, f32::INFINITY, "the depth image")?;
    render_cpu_into_with_progress(
        bt,
        camera,
        levels,
        opts,
        &mut rgba,
        Some(&mut depth),
        progress,
    )?;
    Ok(Image {
        width: camera.width,
        height: camera.height,
        rgba,
        depth,
    })
}

/// [`render_cpu`] into caller buffers, allocating nothing per pixel: `rgba` holds
/// `4 * width * height` bytes (top row first), `depth`, when given, `width * height`
/// distances (+infinity where a ray hits nothing). Longer buffers are written only
/// at their start; shorter ones are an [`Error::InvalidArgument`](crate::Error::InvalidArgument).
pub fn render_cpu_into(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    rgba: &mut [u8],
    depth: Option<&mut [f32]>,
) -> Result<()> {
    render_cpu_into_with_progress(bt, camera, levels, opts, rgba, depth, &Progress::none())
}

/// [`render_cpu_into`] reporting to `progress`, band by band; [`Error::Cancelled`]
/// when it is cancelled, with the buffers partly drawn.
pub fn render_cpu_into_with_progress(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    rgba: &mut [u8],
    depth: Option<&mut [f32]>,
    progress: &Progress,
) -> Result<()> {
    camera.validate()?;
    validate_levels(levels)?;
    opts.validate()?;
    bt.check_isos(levels.iter().map(|l| l.value))?;
    let (w, h) = (camera.width as usize, camera.height as usize);
    if rgba.len() < 4 * w * h || depth.as_ref().is_some_and(|d| d.len() < w * h) {
        return Err(invalid(format!(
            "image buffers are too short for {w}x{h} pixels"
        )));
    }
    let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
    let rays = camera.rays();
    let prepared = PreparedTrace::new(bt, &isos)?;
    let job = |band: usize| Band {
        prepared: &prepared,
        rays: &rays,
        levels,
        opts,
        width: w,
        y0: band * BAND_ROWS,
    };
    let bands = rgba[..4 * w * h]
        .par_chunks_mut(4 * w * BAND_ROWS)
        .enumerate();
    progress.stage().report(0.0)?;
    let done = progress.stage().counter(h.div_ceil(BAND_ROWS));
    let band = |b: usize, px: &mut [u8], dp: Option<&mut [f32]>| {
        done.check()?;
        render_band(&job(b), px, dp);
        done.add(1)
    };
    match depth {
        Some(d) => bands
            .zip(d[..w * h].par_chunks_mut(w * BAND_ROWS))
            .try_for_each(|((b, px), dp)| band(b, px, Some(dp))),
        None => bands.try_for_each(|(b, px)| band(b, px, None)),
    }
}

/// What one parallel job needs to render its band of rows.
struct Band<'a> {
    prepared: &'a PreparedTrace<'a>,
    rays: &'a RayGenerator,
    levels: &'a [IsoLevel],
    opts: &'a RenderOptions,
    width: usize,
    y0: usize,
}

/// Renders the rows of one band into `px` (RGBA8) and, when given, `dp` (depth). The
/// whole tracer is inlined here, so this compiles once per instruction set and picks the
/// best one at run time; all of them give identical results (the same IEEE operations in
/// the same order: Rust never fuses a multiply and an add on its own).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn render_band<'a>(job: &Band<'a>, px: &mut [u8], mut dp: Option<&mut [f32]>) {
    let w = job.width;
    let ss = job.opts.supersample as usize;
    let bg = job.opts.background;
    let rows = px.len() / (4 * w);
    // Tiles of TILE_COLS x BAND_ROWS pixels: neighbouring rays read the same cubes, so
    // they run one after another while those cubes are in cache.
    for x0 in (0..w).step_by(TILE_COLS) {
        for row in 0..rows {
            let y = job.y0 + row;
            for x in x0..(x0 + TILE_COLS).min(w) {
                let i = row * w + x;
                let mut col = [0.0f64; 4];
                let mut best = f64::INFINITY;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let ray = job.rays.ray(
                            x as f64 + (sx as f64 + 0.5) / ss as f64,
                            y as f64 + (sy as f64 + 0.5) / ss as f64,
                        );
                        let (c, a, t) =
                            shade_ray_prepared(job.prepared, &ray, job.levels, job.opts);
                        for k in 0..3 {
                            col[k] += c[k] + (1.0 - a) * bg[k] as f64;
                        }
                        col[3] += a + (1.0 - a) * bg[3] as f64;
                        best = best.min(t);
                    }
                }
                let n = (ss * ss) as f64;
                for k in 0..4 {
                    px[4 * i + k] = (col[k] / n * 255.0).round().clamp(0.0, 255.0) as u8;
                }
                if let Some(d) = dp.as_deref_mut() {
                    d[i] = best as f32;
                }
            }
        }
    }
}
