//! The C ABI's cameras, iso levels and the CPU renderer.

use super::progress::with_progress;
use super::FfiError;
use super::{arg, boundary, btv_bt, btv_status, optional_slice_mut, out, slice, slice_mut};
use std::ffi::c_void;
use std::sync::Mutex;

use crate::error::invalid;
use crate::render::{
    render_cpu_colored_into, render_cpu_into_with_progress, Camera, ColorMap, HitColoring,
    IsoLevel, Projection, RenderOptions,
};

/// Camera projection.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_projection {
    /// Parallel rays (the paper).
    Orthographic = 0,
    /// Rays from the eye.
    Perspective = 1,
}

/// A look-at camera with its image size.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_camera {
    /// Eye position (world).
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Up direction.
    pub up: [f64; 3],
    /// Projection: a `btv_projection` value.
    pub projection: u32,
    /// Orthographic: world height of the image.
    pub ortho_height: f64,
    /// Perspective: vertical field of view in degrees.
    pub fov_y_degrees: f64,
    /// Image width in pixels (1..=32768).
    pub width: u32,
    /// Image height in pixels (1..=32768).
    pub height: u32,
}

/// One isosurface to draw.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_iso_level {
    /// Iso value (finite).
    pub value: f64,
    /// RGB in [0, 1].
    pub color: [f32; 3],
    /// Opacity in [0, 1].
    pub opacity: f32,
}

/// Render options (NULL for the defaults: white background, no supersampling).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_render_options {
    /// Background RGBA in [0, 1].
    pub background: [f32; 4],
    /// Rays per pixel edge, 1..=8.
    pub supersample: u32,
}

c_enum!(btv_projection {
    Orthographic,
    Perspective
});

// ---- rendering ------------------------------------------------------------------------

pub(crate) fn camera_of(c: &btv_camera) -> Result<Camera, FfiError> {
    Ok(Camera {
        eye: c.eye,
        target: c.target,
        up: c.up,
        projection: match btv_projection::from_c(c.projection, "camera projection")? {
            btv_projection::Orthographic => Projection::Orthographic {
                height: c.ortho_height,
            },
            btv_projection::Perspective => Projection::Perspective {
                fov_y_degrees: c.fov_y_degrees,
            },
        },
        width: c.width,
        height: c.height,
    })
}

/// A camera looking along `view_dir` (3 doubles) with `up` (3 doubles) that frames the
/// BT Volume's bounding box; `perspective` non-zero for a perspective camera.
///
/// Errors: NULL_POINTER (bt, view_dir, up, camera); INVALID_ARGUMENT (zero or > 32768
/// size, a zero or non-finite direction, up zero, non-finite or parallel to the view).
#[no_mangle]
pub extern "C" fn btv_camera_frame(
    bt: *const btv_bt,
    view_dir: *const f64,
    up: *const f64,
    perspective: i32,
    width: u32,
    height: u32,
    camera: *mut btv_camera,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let d = slice(view_dir, 3, "view_dir")?;
        let u = slice(up, 3, "up")?;
        let o = out(camera, "camera")?;
        let (lo, hi) = b.world_bounds();
        let c = Camera::framing(
            lo,
            hi,
            [d[0], d[1], d[2]],
            [u[0], u[1], u[2]],
            perspective != 0,
            width,
            height,
        );
        c.validate()?;
        let (projection, ortho_height, fov_y_degrees) = match c.projection {
            Projection::Orthographic { height } => {
                (btv_projection::Orthographic as u32, height, 30.0)
            }
            Projection::Perspective { fov_y_degrees } => {
                (btv_projection::Perspective as u32, 1.0, fov_y_degrees)
            }
        };
        *o = btv_camera {
            eye: c.eye,
            target: c.target,
            up: c.up,
            projection,
            ortho_height,
            fov_y_degrees,
            width,
            height,
        };
        Ok(())
    })
}

pub(crate) fn levels_of(levels: *const btv_iso_level, n: usize) -> Result<Vec<IsoLevel>, FfiError> {
    if n > crate::render::MAX_LEVELS {
        return Err(invalid(format!(
            "{n} iso levels given, at most {} are supported",
            crate::render::MAX_LEVELS
        ))
        .into());
    }
    let l = if n == 0 {
        &[][..]
    } else {
        slice(levels, n, "levels")?
    };
    Ok(l.iter()
        .map(|l| IsoLevel {
            value: l.value,
            color: l.color,
            opacity: l.opacity,
        })
        .collect())
}

pub(crate) fn render_options_of(o: *const btv_render_options) -> Result<RenderOptions, FfiError> {
    if o.is_null() {
        return Ok(RenderOptions::default());
    }
    let o = arg(o, "options")?;
    Ok(RenderOptions {
        background: o.background,
        supersample: o.supersample,
        ..RenderOptions::default()
    })
}

/// The checked arguments of a frame (`btv_render_cpu`, `btv_gpu_render`): the camera,
/// levels and options, and the caller's image buffers as slices of the frame's size.
pub(crate) struct FrameArgs<'a> {
    pub camera: Camera,
    pub levels: Vec<IsoLevel>,
    pub options: RenderOptions,
    pub rgba: &'a mut [u8],
    pub depth: Option<&'a mut [f32]>,
}

impl FrameArgs<'_> {
    /// Checks every argument before any work (NULL_POINTER, INVALID_ARGUMENT,
    /// BUFFER_TOO_SMALL as `btv_render_cpu` documents).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        camera: *const btv_camera,
        levels: *const btv_iso_level,
        n_levels: usize,
        options: *const btv_render_options,
        rgba: *mut u8,
        rgba_len: usize,
        depth: *mut f32,
        depth_len: usize,
    ) -> Result<Self, FfiError> {
        let camera = camera_of(arg(camera, "camera")?)?;
        camera.validate()?;
        let levels = levels_of(levels, n_levels)?;
        crate::render::validate_levels(&levels)?;
        let options = render_options_of(options)?;
        options.validate()?;
        let n = camera.width as usize * camera.height as usize;
        let rgba = slice_mut(rgba, rgba_len, 4 * n, "rgba")?;
        let depth = optional_slice_mut(depth, depth_len, n, "depth")?;
        Ok(Self {
            camera,
            levels,
            options,
            rgba,
            depth,
        })
    }
}

/// Renders the iso levels with the CPU ray tracer into `rgba` (`4 * width * height`
/// bytes, top row first) and, unless NULL, `depth` (`width * height` floats: distance
/// along each ray to the first surface, +infinity where none).
///
/// Errors: NULL_POINTER (bt, camera, rgba, levels when n_levels > 0);
/// INVALID_ARGUMENT (camera: zero or > 32768 size, NaN/Inf, eye == target, up
/// parallel to the view or zero, bad projection value, ortho height <= 0, fov outside
/// (0, 180); levels: more than 4, NaN/Inf value, colour or opacity outside [0, 1] or
/// NaN; options: supersample outside 1..=8, background outside [0, 1]);
/// BUFFER_TOO_SMALL (rgba_len or depth_len too small, checked before any work).
/// The image is written straight into `rgba` and `depth`: nothing image-sized is
/// allocated, so the memory limit does not apply.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_render_cpu(
    bt: *const btv_bt,
    camera: *const btv_camera,
    levels: *const btv_iso_level,
    n_levels: usize,
    options: *const btv_render_options,
    rgba: *mut u8,
    rgba_len: usize,
    depth: *mut f32,
    depth_len: usize,
) -> btv_status {
    boundary(|| {
        cpu_frame(
            bt, camera, levels, n_levels, options, rgba, rgba_len, depth, depth_len, None,
        )
    })
}

/// `btv_render_cpu`, plain or coloured: the frame's arguments checked, then rendered
/// straight into the caller's buffers (no image-sized allocation here).
#[allow(clippy::too_many_arguments)]
fn cpu_frame(
    bt: *const btv_bt,
    camera: *const btv_camera,
    levels: *const btv_iso_level,
    n_levels: usize,
    options: *const btv_render_options,
    rgba: *mut u8,
    rgba_len: usize,
    depth: *mut f32,
    depth_len: usize,
    coloring: Option<&HitColoring<'_>>,
) -> Result<(), FfiError> {
    let b = &arg(bt, "bt")?.inner;
    let FrameArgs {
        camera,
        levels,
        options,
        rgba,
        depth,
    } = FrameArgs::new(
        camera, levels, n_levels, options, rgba, rgba_len, depth, depth_len,
    )?;
    with_progress(|p| {
        Ok(match coloring {
            None => render_cpu_into_with_progress(b, &camera, &levels, &options, rgba, depth, p),
            Some(c) => render_cpu_colored_into(b, &camera, &levels, &options, c, rgba, depth, p),
        }?)
    })
}

/// A colour table over a value range for `btv_render_cpu_colored`: entry
/// `floor((v - range[0]) / (range[1] - range[0]) * n_colors)`, clamped to the table,
/// as vtkLookupTable picks it (so the same table and range give VTK's colours).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_color_map {
    /// `3 * n_colors` floats: RGB entries in [0, 1], from `range[0]` to `range[1]`.
    pub colors: *const f32,
    /// Number of entries, 1..=65536.
    pub n_colors: usize,
    /// Values of the first entry's lower edge and the last entry's upper edge
    /// (finite, `range[0] < range[1]`).
    pub range: [f64; 2],
    /// Colour of NaN values, RGB in [0, 1].
    pub nan_color: [f32; 3],
}

/// The scalar at each hit of `btv_render_cpu_colored`: write to `values[i]` the scalar
/// at world point `(points[3i], points[3i+1], points[3i+2])` for every `i < n`. Return
/// 0 to go on, non-zero to stop the render (it then returns BTV_STATUS_CANCELLED).
/// It is called with the hits of a band of rows at a time, one call at a time, from
/// btvol's worker threads (not necessarily the calling thread).
pub type btv_hit_scalar_fn = Option<
    unsafe extern "C" fn(
        points: *const f64,
        n: usize,
        values: *mut f64,
        user_data: *mut c_void,
    ) -> i32,
>;

/// `btv_render_cpu` with every surface coloured by a scalar at each hit: each hit's
/// colour is `map`'s colour of the value `scalar` gives at the hit's world position
/// (for example the distance to a reference surface); opacity, shading and
/// supersampling are those of `btv_render_cpu`, whose progress callback applies too.
///
/// Errors: those of `btv_render_cpu`; NULL_POINTER (map, map->colors, scalar);
/// INVALID_ARGUMENT (map: 0 or more than 65536 entries, an entry or the NaN colour
/// outside [0, 1], a range that is not finite or has range[0] >= range[1]);
/// CANCELLED (scalar returned non-zero, or the progress callback cancelled; the
/// buffers are then partly drawn).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_render_cpu_colored(
    bt: *const btv_bt,
    camera: *const btv_camera,
    levels: *const btv_iso_level,
    n_levels: usize,
    options: *const btv_render_options,
    map: *const btv_color_map,
    scalar: btv_hit_scalar_fn,
    user_data: *mut c_void,
    rgba: *mut u8,
    rgba_len: usize,
    depth: *mut f32,
    depth_len: usize,
) -> btv_status {
    boundary(|| {
        arg(bt, "bt")?;
        let m = arg(map, "map")?;
        let n = m.n_colors;
        if n == 0 || n > crate::render::color::MAX_COLOR_MAP_ENTRIES {
            return Err(invalid(format!("map has {n} entries, 1..=65536 are allowed")).into());
        }
        let rgb = slice(m.colors, 3 * n, "map->colors")?;
        let map = ColorMap {
            colors: rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            range: m.range,
            nan_color: m.nan_color,
        };
        map.validate()?;
        let scalar = scalar.ok_or(FfiError::Null("scalar"))?;
        // One call at a time: the caller's function need not be thread-safe.
        let one_at_a_time = Mutex::new(user_data as usize);
        let hit_scalar = |points: &[[f64; 3]], values: &mut [f64]| {
            let user = one_at_a_time.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: `points` holds 3 * len contiguous f64 and `values` len writable
            // f64; the caller promises `scalar` reads and writes only those.
            unsafe {
                scalar(
                    points.as_ptr().cast(),
                    points.len(),
                    values.as_mut_ptr(),
                    *user as *mut c_void,
                ) == 0
            }
        };
        let coloring = HitColoring {
            map: &map,
            scalar: &hit_scalar,
        };
        cpu_frame(
            bt,
            camera,
            levels,
            n_levels,
            options,
            rgba,
            rgba_len,
            depth,
            depth_len,
            Some(&coloring),
        )
    })
}
