//! Rendering of BT Volume isosurfaces: cameras, iso levels with colours, shading,
//! images, and the CPU ray tracer (the reference every other renderer is compared to).

pub mod camera;
pub mod color;
pub mod colorize;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod trace;

use crate::error::{invalid, Error, Result};
pub use crate::reconstruction::Normals;
pub use camera::{Camera, Projection, Ray};
pub use color::{ColorMap, HitColoring, HitScalar, NamedColorMap};
pub use colorize::{colorize, ColorSource, Colorized};
pub use cpu::{
    render_cpu, render_cpu_colored, render_cpu_colored_into, render_cpu_into,
    render_cpu_into_with_progress, render_cpu_with_progress,
};
pub use trace::{trace, Hit, PreparedTrace};

/// One isosurface to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsoLevel {
    /// Iso value.
    pub value: f64,
    /// Linear RGB colour in [0, 1].
    pub color: [f32; 3],
    /// Opacity in [0, 1]; surfaces are composited front to back.
    pub opacity: f32,
}

impl IsoLevel {
    /// An opaque level of the given colour.
    #[must_use]
    pub fn opaque(value: f64, color: [f32; 3]) -> Self {
        Self {
            value,
            color,
            opacity: 1.0,
        }
    }
}

/// Largest number of iso levels drawn at once.
pub const MAX_LEVELS: usize = 4;

/// Checks iso levels: 0..=MAX_LEVELS of them, finite values, colours and opacities in [0, 1].
pub fn validate_levels(levels: &[IsoLevel]) -> Result<()> {
    if levels.len() > MAX_LEVELS {
        return Err(invalid(format!(
            "{} iso levels given, at most {MAX_LEVELS} are supported",
            levels.len()
        )));
    }
    for (i, l) in levels.iter().enumerate() {
        if !l.value.is_finite() {
            return Err(invalid(format!(
                "iso level {i} value {} is not finite",
                l.value
            )));
        }
        if !(0.0..=1.0).contains(&l.opacity) || l.color.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(invalid(format!(
                "iso level {i}: colour and opacity must be within [0, 1]"
            )));
        }
    }
    Ok(())
}

/// Blinn-Phong parameters; the light sits at the camera (a headlight).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient factor.
    pub ambient: f64,
    /// Diffuse factor.
    pub diffuse: f64,
    /// Specular factor (white highlights).
    pub specular: f64,
    /// Specular exponent.
    pub shininess: f64,
}

impl Default for Shading {
    fn default() -> Self {
        Self {
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.25,
            shininess: 40.0,
        }
    }
}

/// Shaded colour of a surface point: `normal` is the field gradient (any length,
/// either orientation: lighting is two-sided), `dir` the unit ray direction.
#[must_use]
#[inline]
pub fn shade(gradient: [f64; 3], dir: [f64; 3], color: [f32; 3], s: &Shading) -> [f64; 3] {
    let mut n = camera::normalize(gradient);
    if camera::dot(n, dir) > 0.0 {
        n = camera::scale(n, -1.0);
    }
    // Headlight: light and view directions are both -dir, so the half vector is -dir.
    let ndl = (-camera::dot(n, dir)).max(0.0);
    let spec = if ndl > 0.0 {
        ndl.powf(s.shininess)
    } else {
        0.0
    };
    let k = s.ambient + s.diffuse * ndl;
    [
        (color[0] as f64 * k + s.specular * spec).min(1.0),
        (color[1] as f64 * k + s.specular * spec).min(1.0),
        (color[2] as f64 * k + s.specular * spec).min(1.0),
    ]
}

/// Options of a render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Background RGBA in [0, 1].
    pub background: [f32; 4],
    /// Samples per pixel edge (1 = one ray per pixel; `s` gives `s^2` rays, averaged).
    pub supersample: u32,
    /// Lighting.
    pub shading: Shading,
    /// Which gradient gives the shading normals (default: the kernel reconstruction's,
    /// continuous across faces, where the BT Volume knows it).
    pub normals: Normals,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            background: [1.0, 1.0, 1.0, 1.0],
            supersample: 1,
            shading: Shading::default(),
            normals: Normals::default(),
        }
    }
}

impl RenderOptions {
    /// Checks the background and the supersampling factor.
    pub fn validate(&self) -> Result<()> {
        if self.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(invalid("background colour must be within [0, 1]"));
        }
        if !(1..=8).contains(&self.supersample) {
            return Err(invalid(format!(
                "supersample {} must be in 1..=8",
                self.supersample
            )));
        }
        Ok(())
    }
}

/// A rendered image: RGBA8 (row-major, top row first) and per-pixel depth (distance
/// along the ray to the first surface, `f32::INFINITY` where none).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `4 * width * height` bytes.
    pub rgba: Vec<u8>,
    /// `width * height` depths.
    pub depth: Vec<f32>,
}

impl Image {
    /// Writes the RGBA pixels as a PNG file.
    pub fn write_png(&self, path: impl AsRef<std::path::Path>) -> Result<()> {
        write_png(path.as_ref(), self.width, self.height, &self.rgba)
    }

    /// Number of pixels with a surface.
    #[must_use]
    pub fn hit_count(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }
}

/// Writes RGBA8 pixels as a PNG file.
pub fn write_png(path: &std::path::Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    if rgba.len() != 4 * width as usize * height as usize {
        return Err(invalid("pixel buffer does not match the image size"));
    }
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc
        .write_header()
        .map_err(|e| Error::Io(std::io::Error::other(e)))?;
    w.write_image_data(rgba)
        .map_err(|e| Error::Io(std::io::Error::other(e)))?;
    w.finish()
        .map_err(|e| Error::Io(std::io::Error::other(e)))?;
    Ok(())
}

/// Reads a PNG file into (width, height, RGBA8 pixels).
pub fn read_png(path: &std::path::Path) -> Result<(u32, u32, Vec<u8>)> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path)?));
    let mut reader = dec
        .read_info()
        .map_err(|e| Error::Format(format!("{}: {e}", path.display())))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| Error::Format(format!("{}: {e}", path.display())))?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width, info.height);
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        other => return Err(Error::Unsupported(format!("PNG colour type {other:?}"))),
    };
    if info.bit_depth != png::BitDepth::Eight {
        return Err(Error::Unsupported("only 8-bit PNG files are read".into()));
    }
    Ok((w, h, rgba))
}
