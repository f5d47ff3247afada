//! The CPU renderer: one exact ray trace per pixel (or per sub-sample), rayon over
//! bands of rows, front-to-back compositing of every iso level.

use rayon::prelude::*;

use crate::btvolume::BtVolume;
use crate::error::{check_memory, invalid, try_filled, Error, Result};
use crate::progress::Progress;
use crate::render::camera::RayGenerator;
use crate::render::color::HitColoring;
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
        acc.add_hit(bt, hit, ray, levels, opts)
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
        acc.add_hit(bt, hit, ray, levels, opts)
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

    /// Adds a hit shaded in its level's colour; false once the ray is opaque.
    #[inline(always)]
    fn add_hit(
        &mut self,
        bt: &BtVolume,
        hit: &Hit,
        ray: &Ray,
        levels: &[IsoLevel],
        opts: &RenderOptions,
    ) -> bool {
        self.first_hit(hit.t);
        let lv = &levels[hit.level];
        if lv.opacity > 0.0 {
            let g = bt.shading_gradient(hit.position, hit.gradient, opts.normals);
            self.add(
                lv.opacity as f64,
                shade(g, ray.dir, lv.color, &opts.shading),
            );
        }
        self.alpha < OPAQUE
    }

    /// Records the depth of the first hit.
    #[inline(always)]
    fn first_hit(&mut self, t: f64) {
        if self.depth.is_infinite() {
            self.depth = t;
        }
    }

    /// Adds a surface of opacity `alpha` and shaded colour `shaded` behind those so far.
    #[inline(always)]
    fn add(&mut self, alpha: f64, shaded: [f64; 3]) {
        let w = (1.0 - self.alpha) * alpha;
        for (c, s) in self.color.iter_mut().zip(shaded) {
            *c += w * s;
        }
        self.alpha += w;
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
    render_image(bt, camera, levels, opts, None, progress)
}

/// [`render_cpu`] with every surface coloured by a scalar at each hit through a colour
/// map ([`HitColoring`]): for example the distance to a reference surface. Opacity,
/// shading and supersampling are those of the plain render; the scalar is asked for the
/// hits of a band of rows at a time.
pub fn render_cpu_colored(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    coloring: &HitColoring<'_>,
    progress: &Progress,
) -> Result<Image> {
    render_image(bt, camera, levels, opts, Some(coloring), progress)
}

fn render_image(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    coloring: Option<&HitColoring<'_>>,
    progress: &Progress,
) -> Result<Image> {
    camera.validate()?;
    let n = camera.width as usize * camera.height as usize;
    check_memory(n.saturating_mul(8), "the image")?;
    let mut rgba = try_filled(4 * n, 0u8, "the image")?;
    let mut depth = try_filled(n, f32::INFINITY, "the depth image")?;
    render_into(
        bt,
        camera,
        levels,
        opts,
        coloring,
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
    render_into(bt, camera, levels, opts, None, rgba, depth, progress)
}

/// [`render_cpu_colored`] into caller buffers, as [`render_cpu_into_with_progress`].
#[allow(clippy::too_many_arguments)]
pub fn render_cpu_colored_into(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    coloring: &HitColoring<'_>,
    rgba: &mut [u8],
    depth: Option<&mut [f32]>,
    progress: &Progress,
) -> Result<()> {
    render_into(
        bt,
        camera,
        levels,
        opts,
        Some(coloring),
        rgba,
        depth,
        progress,
    )
}

/// The one render loop: bands of rows in parallel, each plain or coloured by a scalar.
#[allow(clippy::too_many_arguments)]
fn render_into(
    bt: &BtVolume,
    camera: &Camera,
    levels: &[IsoLevel],
    opts: &RenderOptions,
    coloring: Option<&HitColoring<'_>>,
    rgba: &mut [u8],
    depth: Option<&mut [f32]>,
    progress: &Progress,
) -> Result<()> {
    camera.validate()?;
    validate_levels(levels)?;
    opts.validate()?;
    if let Some(c) = coloring {
        c.map.validate()?;
    }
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
        match coloring {
            None => render_band(&job(b), px, dp),
            Some(c) => render_band_colored(&job(b), c, px, dp)?,
        }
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

impl Band<'_> {
    /// The ray of sub-sample `(sx, sy)` of pixel `(x, y)`.
    #[inline(always)]
    fn ray(&self, x: usize, y: usize, sx: usize, sy: usize) -> Ray {
        let ss = self.opts.supersample as f64;
        self.rays.ray(
            x as f64 + (sx as f64 + 0.5) / ss,
            y as f64 + (sy as f64 + 0.5) / ss,
        )
    }
}

/// One pixel's sub-samples, averaged over the background.
struct Pixel {
    col: [f64; 4],
    depth: f64,
}

impl Pixel {
    #[inline(always)]
    fn new() -> Self {
        Self {
            col: [0.0; 4],
            depth: f64::INFINITY,
        }
    }

    /// Adds one sub-sample: its colour, opacity and first-hit depth.
    #[inline(always)]
    fn add(&mut self, (c, a, t): ([f64; 3], f64, f64), bg: [f32; 4]) {
        for k in 0..3 {
            self.col[k] += c[k] + (1.0 - a) * bg[k] as f64;
        }
        self.col[3] += a + (1.0 - a) * bg[3] as f64;
        self.depth = self.depth.min(t);
    }

    /// Writes the average of `samples` sub-samples to pixel `i`.
    #[inline(always)]
    fn write(&self, samples: usize, px: &mut [u8], dp: Option<&mut [f32]>, i: usize) {
        let n = samples as f64;
        for k in 0..4 {
            px[4 * i + k] = (self.col[k] / n * 255.0).round().clamp(0.0, 255.0) as u8;
        }
        if let Some(d) = dp {
            d[i] = self.depth as f32;
        }
    }
}

/// Renders the rows of one band into `px` (RGBA8) and, when given, `dp` (depth). The
/// whole tracer is inlined here, so this compiles once per instruction set and picks the
/// best one at run time; all of them give identical results (the same IEEE operations in
/// the same order: Rust never fuses a multiply and an add on its own).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn render_band<'a>(job: &Band<'a>, px: &mut [u8], mut dp: Option<&mut [f32]>) {
    let w = job.width;
    let ss = job.opts.supersample as usize;
    let rows = px.len() / (4 * w);
    // Tiles of TILE_COLS x BAND_ROWS pixels: neighbouring rays read the same cubes, so
    // they run one after another while those cubes are in cache.
    for x0 in (0..w).step_by(TILE_COLS) {
        for row in 0..rows {
            for x in x0..(x0 + TILE_COLS).min(w) {
                let mut pixel = Pixel::new();
                for sy in 0..ss {
                    for sx in 0..ss {
                        let ray = job.ray(x, job.y0 + row, sx, sy);
                        let sample = shade_ray_prepared(job.prepared, &ray, job.levels, job.opts);
                        pixel.add(sample, job.opts.background);
                    }
                }
                pixel.write(ss * ss, px, dp.as_deref_mut(), row * w + x);
            }
        }
    }
}

/// A hit kept until its scalar is known: where it is, its level and shading gradient.
struct KeptHit {
    position: [f64; 3],
    gradient: [f64; 3],
    level: usize,
}

/// [`render_band`] with the colours of a [`HitColoring`]: every ray of the band is
/// traced first (opacity alone decides where a ray stops, so the hits are those of the
/// plain render), then the scalar is asked for all their positions at once, then each
/// ray is composited in the colours the map gives.
fn render_band_colored(
    job: &Band<'_>,
    coloring: &HitColoring<'_>,
    px: &mut [u8],
    mut dp: Option<&mut [f32]>,
) -> Result<()> {
    let w = job.width;
    let ss = job.opts.supersample as usize;
    let rows = px.len() / (4 * w);
    let bt = job.prepared.bt();
    let mut hits: Vec<KeptHit> = Vec::new();
    // Per ray: the end of its hits in `hits`, and its first-hit depth.
    let mut rays: Vec<(usize, f64)> = Vec::with_capacity(rows * w * ss * ss);
    let each_ray = |f: &mut dyn FnMut(usize, usize, Ray)| {
        for x0 in (0..w).step_by(TILE_COLS) {
            for row in 0..rows {
                for x in x0..(x0 + TILE_COLS).min(w) {
                    for sy in 0..ss {
                        for sx in 0..ss {
                            f(row, x, job.ray(x, job.y0 + row, sx, sy));
                        }
                    }
                }
            }
        }
    };
    each_ray(&mut |_, _, ray| {
        let mut acc = Composite::new();
        job.prepared.trace(&ray, 0.0, f64::INFINITY, |hit| {
            acc.first_hit(hit.t);
            let lv = &job.levels[hit.level];
            if lv.opacity > 0.0 {
                let gradient = bt.shading_gradient(hit.position, hit.gradient, job.opts.normals);
                hits.push(KeptHit {
                    position: hit.position,
                    gradient,
                    level: hit.level,
                });
                acc.add(lv.opacity as f64, [0.0; 3]);
            }
            acc.alpha < OPAQUE
        });
        rays.push((hits.len(), acc.depth));
    });
    let positions: Vec<[f64; 3]> = hits.iter().map(|h| h.position).collect();
    let mut values = vec![f64::NAN; positions.len()];
    if !(coloring.scalar)(&positions, &mut values) {
        return Err(Error::Cancelled);
    }
    let (mut r, mut start) = (0, 0);
    let mut pixel = Pixel::new();
    each_ray(&mut |row, x, ray| {
        let (end, depth) = rays[r];
        let mut acc = Composite::new();
        acc.first_hit(depth);
        for (h, &v) in hits[start..end].iter().zip(&values[start..end]) {
            let lv = &job.levels[h.level];
            let color = coloring.map.color(v);
            acc.add(
                lv.opacity as f64,
                shade(h.gradient, ray.dir, color, &job.opts.shading),
            );
        }
        pixel.add((acc.color, acc.alpha, acc.depth), job.opts.background);
        (r, start) = (r + 1, end);
        if r % (ss * ss) == 0 {
            pixel.write(ss * ss, px, dp.as_deref_mut(), row * w + x);
            pixel = Pixel::new();
        }
    });
    Ok(())
}
