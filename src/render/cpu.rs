//! The CPU renderer: one exact ray trace per pixel (or per sub-sample), rayon over
//! bands of rows, front-to-back compositing of every iso level.

use rayon::prelude::*;

use crate::btvolume::BtVolume;
use crate::error::{check_memory, invalid, Result};
use crate::render::{shade, trace, validate_levels, Camera, Image, IsoLevel, Ray, RenderOptions};

/// Rows per parallel job: fixed, so images do not depend on the thread count.
const BAND_ROWS: usize = 4;

/// Accumulated opacity at which a ray stops.
const OPAQUE: f64 = 0.9999;

/// Colour, opacity and first-hit depth of one ray.
#[must_use]
pub fn shade_ray(
    bt: &BtVolume,
    ray: &Ray,
    levels: &[IsoLevel],
    isos: &[f64],
    opts: &RenderOptions,
) -> ([f64; 3], f64, f64) {
    let mut c = [0.0f64; 3];
    let mut a = 0.0f64;
    let mut depth = f64::INFINITY;
    trace(bt, ray, isos, 0.0, f64::INFINITY, |hit| {
        if depth.is_infinite() {
            depth = hit.t;
        }
        let lv = &levels[hit.level];
        let alpha = lv.opacity as f64;
        if alpha > 0.0 {
            let s = shade(hit.gradient, ray.dir, lv.color, &opts.shading);
            let w = (1.0 - a) * alpha;
            for k in 0..3 {
                c[k] += w * s[k];
            }
            a += w;
        }
        a < OPAQUE
    });
    (c, a, depth)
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
    camera.validate()?;
    let n = camera.width as usize * camera.height as usize;
    check_memory(n.saturating_mul(8), "the image")?;
    let mut rgba = vec![0u8; 4 * n];
    let mut depth = vec![f32::INFINITY; n];
    render_cpu_into(bt, camera, levels, opts, &mut rgba, Some(&mut depth))?;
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
    camera.validate()?;
    validate_levels(levels)?;
    opts.validate()?;
    let (w, h) = (camera.width as usize, camera.height as usize);
    if rgba.len() < 4 * w * h || depth.as_ref().is_some_and(|d| d.len() < w * h) {
        return Err(invalid(format!(
            "image buffers are too short for {w}x{h} pixels"
        )));
    }
    let rgba = &mut rgba[..4 * w * h];
    let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
    let ss = opts.supersample as usize;
    let bg = opts.background;
    let band = |band: usize, px: &mut [u8], mut dp: Option<&mut [f32]>| {
        for (i, p) in px.chunks_exact_mut(4).enumerate() {
            let (x, y) = (i % w, band * BAND_ROWS + i / w);
            let mut col = [0.0f64; 4];
            let mut best = f64::INFINITY;
            for sy in 0..ss {
                for sx in 0..ss {
                    let ray = camera.ray(
                        x as f64 + (sx as f64 + 0.5) / ss as f64,
                        y as f64 + (sy as f64 + 0.5) / ss as f64,
                    );
                    let (c, a, t) = shade_ray(bt, &ray, levels, &isos, opts);
                    for k in 0..3 {
                        col[k] += c[k] + (1.0 - a) * bg[k] as f64;
                    }
                    col[3] += a + (1.0 - a) * bg[3] as f64;
                    best = best.min(t);
                }
            }
            let n = (ss * ss) as f64;
            for k in 0..4 {
                p[k] = (col[k] / n * 255.0).round().clamp(0.0, 255.0) as u8;
            }
            if let Some(d) = dp.as_deref_mut() {
                d[i] = best as f32;
            }
        }
    };
    let bands = rgba.par_chunks_mut(4 * w * BAND_ROWS).enumerate();
    match depth {
        Some(d) => bands
            .zip(d[..w * h].par_chunks_mut(w * BAND_ROWS))
            .for_each(|((b, px), dp)| band(b, px, Some(dp))),
        None => bands.for_each(|(b, px)| band(b, px, None)),
    }
    Ok(())
}
