//! Colour mapping as a post-pass over a rendered [`Image`], the same for every
//! renderer: each pixel with a surface gets its world point back from the camera ray
//! and its depth, a scalar there ([`ColorSource`]), and the colour the map gives it,
//! multiplied by the pixel's shading.
//!
//! The image to colour is rendered with white levels ([`white_levels`]): its RGB is
//! then the shading alone (ambient + diffuse + specular, clamped, composited over the
//! background), and `map colour x pixel` is the map's colour lit as a surface of that
//! colour would be (highlights saturate to the map colour instead of white).

use crate::error::{invalid, Result};
use crate::render::{Camera, ColorMap, Image, IsoLevel, NamedColorMap};
use crate::volume::SampledVolume;

/// The scalar a pixel is coloured by.
#[derive(Clone, Copy, Debug)]
pub enum ColorSource<'a> {
    /// Distance along the pixel's ray to the first surface (the image's depth: from
    /// the eye for perspective, from the eye plane for orthographic cameras).
    Depth,
    /// The value of a second volume at the hit point (trilinear in its samples, in
    /// world coordinates; NaN beyond half a voxel outside its grid).
    Array(&'a SampledVolume),
}

/// The levels with their colours made white (opacity kept): what to render before
/// [`apply_color_map`].
#[must_use]
pub fn white_levels(levels: &[IsoLevel]) -> Vec<IsoLevel> {
    levels
        .iter()
        .map(|l| IsoLevel {
            color: [1.0; 3],
            ..*l
        })
        .collect()
}

/// The scalar of every pixel of `img` (rendered by `camera`), row by row: NaN where
/// the image shows no surface (infinite depth).
pub fn pixel_scalars(img: &Image, camera: &Camera, source: &ColorSource<'_>) -> Result<Vec<f64>> {
    check_size(img)?;
    if (img.width, img.height) != (camera.width, camera.height) {
        return Err(invalid(format!(
            "the image is {}x{} but the camera {}x{}",
            img.width, img.height, camera.width, camera.height
        )));
    }
    let rays = camera.rays();
    let w = img.width as usize;
    Ok(img
        .depth
        .iter()
        .enumerate()
        .map(|(i, &d)| {
            if !d.is_finite() {
                return f64::NAN;
            }
            match source {
                ColorSource::Depth => d as f64,
                ColorSource::Array(vol) => {
                    let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                    trilinear(vol, rays.ray(x, y).at(d as f64))
                }
            }
        })
        .collect())
}

/// Smallest and largest finite value, None when there is none.
#[must_use]
pub fn scalar_range(values: &[f64]) -> Option<[f64; 2]> {
    let r = values
        .iter()
        .filter(|v| v.is_finite())
        .fold([f64::INFINITY, f64::NEG_INFINITY], |r, &v| {
            [r[0].min(v), r[1].max(v)]
        });
    (r[0] <= r[1]).then_some(r)
}

/// The image's RGBA with every surface pixel (finite depth) coloured
/// `map.color(value) x pixel RGB` (rounded); background pixels and alpha unchanged.
pub fn apply_color_map(img: &Image, values: &[f64], map: &ColorMap) -> Result<Vec<u8>> {
    check_size(img)?;
    map.validate()?;
    if values.len() != img.depth.len() {
        return Err(invalid(format!(
            "{} values for {} pixels",
            values.len(),
            img.depth.len()
        )));
    }
    let mut out = img.rgba.clone();
    for (i, (&d, &v)) in img.depth.iter().zip(values).enumerate() {
        if !d.is_finite() {
            continue;
        }
        let c = map.color(v);
        for k in 0..3 {
            let p = &mut out[4 * i + k];
            *p = (c[k] as f64 * *p as f64).round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}

/// What [`colorize`] made: the coloured pixels and the value range the map spans.
#[derive(Clone, Debug, PartialEq)]
pub struct Colorized {
    /// `4 * width * height` bytes.
    pub rgba: Vec<u8>,
    /// The value range of the map (the scalar bar's ends).
    pub range: [f64; 2],
}

/// The whole post-pass: [`pixel_scalars`], the map over `range` (None: over the
/// visible values, [`scalar_range`]; an image without surface gets `[0, 1]`), and
/// [`apply_color_map`].
pub fn colorize(
    img: &Image,
    camera: &Camera,
    source: &ColorSource<'_>,
    map: NamedColorMap,
    range: Option<[f64; 2]>,
) -> Result<Colorized> {
    let values = pixel_scalars(img, camera, source)?;
    let range = range
        .or_else(|| scalar_range(&values))
        .unwrap_or([0.0, 1.0]);
    let rgba = apply_color_map(img, &values, &map.color_map(range)?)?;
    Ok(Colorized { rgba, range })
}

fn check_size(img: &Image) -> Result<()> {
    let n = img.width as usize * img.height as usize;
    if img.rgba.len() != 4 * n || img.depth.len() != n {
        return Err(invalid("the image's buffers do not match its size"));
    }
    Ok(())
}

/// Trilinear value of `vol` at world point `p`, NaN beyond half a voxel outside it.
fn trilinear(vol: &SampledVolume, p: [f64; 3]) -> f64 {
    let v = vol.transform().to_voxel(p);
    let dims = vol.dims();
    let mut i0 = [0usize; 3];
    let mut f = [0.0f64; 3];
    for a in 0..3 {
        let n = dims[a] as f64;
        if !(v[a] >= -0.5 && v[a] <= n - 0.5) {
            return f64::NAN;
        }
        let c = v[a].clamp(0.0, n - 1.0);
        let base = (c.floor() as usize).min(dims[a].saturating_sub(2));
        i0[a] = base;
        f[a] = if dims[a] > 1 { c - base as f64 } else { 0.0 };
    }
    let data = vol.data();
    let at = |dx: usize, dy: usize, dz: usize| {
        let idx = |a: usize, d: usize| (i0[a] + d).min(dims[a] - 1);
        data[[idx(2, dz), idx(1, dy), idx(0, dx)]] as f64
    };
    let mut sum = 0.0;
    for dz in 0..2 {
        for dy in 0..2 {
            for dx in 0..2 {
                let w = (if dx == 1 { f[0] } else { 1.0 - f[0] })
                    * (if dy == 1 { f[1] } else { 1.0 - f[1] })
                    * (if dz == 1 { f[2] } else { 1.0 - f[2] });
                if w != 0.0 {
                    sum += w * at(dx, dy, dz);
                }
            }
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{fit, FitOptions, Grid};
    use crate::render::color::{COOL_WARM_STOPS, NAMED_MAP_ENTRIES, VIRIDIS_STOPS};
    use crate::render::{render_cpu, RenderOptions};
    use crate::WorldTransform;

    /// A ball of radius 3 about (4, 4.2, 3.9) on a 9^3 grid: |p - c| at iso 3.
    fn ball() -> crate::BtVolume {
        fit(
            &|p| ((p[0] - 4.0).powi(2) + (p[1] - 4.2).powi(2) + (p[2] - 3.9).powi(2)).sqrt(),
            &Grid {
                transform: WorldTransform::default(),
                voxels: [8, 8, 8],
            },
            &FitOptions::default(),
        )
        .unwrap()
    }

    fn camera(bt: &crate::BtVolume, perspective: bool) -> Camera {
        let (lo, hi) = bt.world_bounds();
        Camera::framing(
            lo,
            hi,
            [-1.0, -0.6, -0.8],
            [0.0, 0.0, 1.0],
            perspective,
            48,
            40,
        )
    }

    fn opts() -> RenderOptions {
        RenderOptions {
            background: [0.2, 0.3, 0.4, 1.0],
            ..RenderOptions::default()
        }
    }

    /// Flat lighting: every hit pixel of a white level is white.
    fn flat() -> RenderOptions {
        RenderOptions {
            shading: crate::render::Shading {
                ambient: 1.0,
                diffuse: 0.0,
                specular: 0.0,
                shininess: 1.0,
            },
            ..opts()
        }
    }

    /// Position of a colour along the map's table (index of the nearest entry).
    fn index_in(map: &ColorMap, c: [f32; 3]) -> usize {
        let d = |e: &[f32; 3]| (0..3).map(|k| (e[k] - c[k]).powi(2)).sum::<f32>();
        (0..map.colors.len())
            .min_by(|&a, &b| d(&map.colors[a]).total_cmp(&d(&map.colors[b])))
            .unwrap()
    }

    #[test]
    fn depth_colouring_of_a_sphere_runs_along_the_map_from_the_nearest_pixel() {
        let bt = ball();
        for perspective in [false, true] {
            let cam = camera(&bt, perspective);
            let levels = white_levels(&[IsoLevel::opaque(3.0, [0.9, 0.1, 0.1])]);
            let img = render_cpu(&bt, &cam, &levels, &opts()).unwrap();
            assert!(img.hit_count() > 200);
            let c = colorize(
                &img,
                &cam,
                &ColorSource::Depth,
                NamedColorMap::Viridis,
                None,
            )
            .unwrap();
            let map = NamedColorMap::Viridis.color_map(c.range).unwrap();
            // The range is that of the visible depths; the nearest pixel gets the
            // map's low end, the farthest its high end.
            let depths: Vec<f64> = img.depth.iter().map(|&d| d as f64).collect();
            assert_eq!(c.range, scalar_range(&depths).unwrap());
            let near = (0..depths.len())
                .min_by(|&a, &b| depths[a].total_cmp(&depths[b]))
                .unwrap();
            assert_eq!(map.color(depths[near]), map.colors[0]);
            let far = (0..depths.len())
                .filter(|&i| depths[i].is_finite())
                .max_by(|&a, &b| depths[a].total_cmp(&depths[b]))
                .unwrap();
            assert_eq!(map.color(depths[far]), map.colors[255]);
            for (i, &depth) in depths.iter().enumerate() {
                let (px, new) = (&img.rgba[4 * i..4 * i + 4], &c.rgba[4 * i..4 * i + 4]);
                if !depth.is_finite() {
                    assert_eq!(px, new, "background pixel {i} untouched");
                    continue;
                }
                // White levels: grey shading, multiplied by the map colour.
                assert!(px[0] == px[1] && px[1] == px[2]);
                let want = map.color(depth);
                for k in 0..3 {
                    let w = (want[k] as f64 * px[k] as f64).round() as u8;
                    assert_eq!(new[k], w);
                }
                assert_eq!(new[3], px[3]);
            }
            // Farther pixels lie further along the map: the table index grows with
            // depth (flat lighting: each pixel's colour is the map's).
            let img = render_cpu(&bt, &cam, &levels, &flat()).unwrap();
            let c = colorize(
                &img,
                &cam,
                &ColorSource::Depth,
                NamedColorMap::Viridis,
                None,
            )
            .unwrap();
            let mut lit: Vec<(f64, usize)> = (0..depths.len())
                .filter(|&i| depths[i].is_finite())
                .map(|i| {
                    let px = &c.rgba[4 * i..4 * i + 3];
                    let col = [0, 1, 2].map(|k| px[k] as f32 / 255.0);
                    (depths[i], index_in(&map, col))
                })
                .collect();
            lit.sort_by(|a, b| a.0.total_cmp(&b.0));
            assert!(lit.windows(2).all(|w| w[1].1 + 1 >= w[0].1), "{lit:?}");
            assert_eq!((lit[0].1, lit.last().unwrap().1), (0, 255));
        }
    }

    #[test]
    fn array_colouring_of_a_linear_ramp_gives_the_map_colour_of_x() {
        let bt = ball();
        // A second array on another grid (half the spacing): value = world x.
        let ramp = SampledVolume::from_fn(
            [17, 17, 17],
            WorldTransform::axis_aligned([0.0; 3], [0.5; 3]),
            |v| 0.5 * v[0],
        )
        .unwrap();
        let cam = camera(&bt, false);
        let levels = white_levels(&[IsoLevel::opaque(3.0, [1.0; 3])]);
        let img = render_cpu(&bt, &cam, &levels, &flat()).unwrap();
        let values = pixel_scalars(&img, &cam, &ColorSource::Array(&ramp)).unwrap();
        let rays = cam.rays();
        let map = NamedColorMap::CoolWarm.color_map([1.0, 7.0]).unwrap();
        let rgba = apply_color_map(&img, &values, &map).unwrap();
        let mut checked = 0;
        for (i, &d) in img.depth.iter().enumerate() {
            if !d.is_finite() {
                assert!(values[i].is_nan());
                assert_eq!(rgba[4 * i..4 * i + 4], img.rgba[4 * i..4 * i + 4]);
                continue;
            }
            let (x, y) = ((i % 48) as f64 + 0.5, (i / 48) as f64 + 0.5);
            let p = rays.ray(x, y).at(d as f64);
            // Trilinear of a linear ramp is exact; the hit lies on the sphere.
            assert!((values[i] - p[0]).abs() < 1e-4, "{} vs {}", values[i], p[0]);
            let r = ((p[0] - 4.0).powi(2) + (p[1] - 4.2).powi(2) + (p[2] - 3.9).powi(2)).sqrt();
            assert!((r - 3.0).abs() < 0.05, "hit at radius {r}");
            if img.rgba[4 * i] == 255 {
                let want = map.color(p[0]);
                for k in 0..3 {
                    let got = rgba[4 * i + k] as f32 / 255.0;
                    assert!((got - want[k]).abs() <= 0.5 / 255.0 + 1e-6);
                }
                checked += 1;
            }
        }
        assert!(checked > 10);
        // Left and right ends of the sphere (x about 1 and 7) get the map's ends.
        assert_eq!(map.color(1.0), COOL_WARM_STOPS[0]);
        // Outside the second grid: NaN, the map's NaN colour.
        let small = SampledVolume::from_fn([3, 3, 3], WorldTransform::default(), |_| 1.0).unwrap();
        let v = pixel_scalars(&img, &cam, &ColorSource::Array(&small)).unwrap();
        assert!(v.iter().all(|v| v.is_nan() || *v == 1.0));
        assert!(v
            .iter()
            .zip(&img.depth)
            .any(|(v, d)| v.is_nan() && d.is_finite()));
    }

    #[test]
    fn named_maps_and_bad_inputs() {
        for m in NamedColorMap::all() {
            assert_eq!(NamedColorMap::from_name(m.name()), Some(m));
            let map = m.color_map([0.0, 1.0]).unwrap();
            assert_eq!(map.colors.len(), NAMED_MAP_ENTRIES);
            assert_eq!(map.colors[0], m.stops()[0]);
            assert_eq!(map.colors[255], *m.stops().last().unwrap());
        }
        // viridis brightens monotonically (it is perceptually ordered).
        let lum = |c: &[f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        assert!(VIRIDIS_STOPS.windows(2).all(|w| lum(&w[1]) > lum(&w[0])));
        // cool-warm: blue end, grey middle, red end.
        let cw = NamedColorMap::CoolWarm.color_map([0.0, 1.0]).unwrap();
        assert!(cw.colors[0][2] > cw.colors[0][0] && cw.colors[255][0] > cw.colors[255][2]);
        let mid = cw.color(0.5);
        assert!((mid[0] - mid[2]).abs() < 0.1);
        assert!(NamedColorMap::Viridis.color_map([2.0, 2.0]).is_ok());
        assert!(NamedColorMap::Viridis.color_map([0.0, f64::NAN]).is_err());
        let img = Image {
            width: 2,
            height: 1,
            rgba: vec![0; 8],
            depth: vec![1.0, f32::INFINITY],
        };
        let cam = Camera::framing(
            [0.0; 3],
            [1.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            false,
            3,
            1,
        );
        assert!(pixel_scalars(&img, &cam, &ColorSource::Depth).is_err());
        let map = NamedColorMap::Viridis.color_map([0.0, 1.0]).unwrap();
        assert!(apply_color_map(&img, &[0.0], &map).is_err());
        assert_eq!(scalar_range(&[f64::NAN]), None);
    }
}
