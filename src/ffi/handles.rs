//! Handles and the pipeline functions of the C ABI.

use std::ffi::c_void;

use super::progress::with_progress;
use super::{
    arg, boundary, btv_status, check_optional_out, give, out, slice, slice_mut, take,
    value_gradient_at, vec3_or, FfiError,
};
use crate::btvolume::{BtVolume, Precision, WorldTransform};
use crate::convolve::{convolve_owned, convolve_with_progress, ConvolveMethod, ConvolveOptions};
use crate::error::{checked_product, invalid, MAX_LATTICE_VALUES};
use crate::fit::{fit_with_progress, FitMode, FitOptions, Grid};
use crate::kernel::{BtFilter, FilterOptions, Kernel};
use crate::volume::{Boundary, SampledVolume};

/// A sampled input volume (copied from the caller's buffer).
///
/// Thread-safety: immutable once created; any number of threads may use one volume
/// at once. Free it (once) only when no other thread uses it.
pub struct btv_volume {
    pub(crate) inner: SampledVolume,
}

/// A reconstruction kernel fitted as a BT Volume filter.
///
/// Thread-safety: immutable once created; any number of threads may use one filter
/// at once (a custom kernel's callback is not called after creation). Free it (once)
/// only when no other thread uses it.
pub struct btv_filter {
    pub(crate) inner: BtFilter,
}

/// A BT Volume: the exact C0 cubic reconstruction, ready to render and mesh.
///
/// Thread-safety: immutable once created; any number of threads may render, mesh,
/// evaluate, save or upload one BT Volume at once, with the same results as one
/// call after another. Free it (once) only when no other thread uses it.
pub struct btv_bt {
    pub(crate) inner: BtVolume,
}

/// Scalar type of a caller buffer.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_dtype {
    /// unsigned 8-bit
    U8 = 0,
    /// unsigned 16-bit
    U16 = 1,
    /// signed 16-bit
    I16 = 2,
    /// 32-bit float
    F32 = 3,
    /// 64-bit float
    F64 = 4,
}

/// Synthetic volumes built in, no download needed.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_synthetic {
    /// C60 "bucky" electron density, values 0..255.
    Bucky = 0,
    /// Marschner-Lobb test function (fm 6, alpha 0.25), values 0..1, on [-1, 1]^3.
    MarschnerLobb = 1,
}

/// Reconstruction kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_kernel_type {
    /// Nearest neighbour.
    Box = 0,
    /// Trilinear.
    Tent = 1,
    /// Cubic B-spline (smoothing).
    CubicBspline = 2,
    /// Prefiltered (interpolating) cubic B-spline.
    PrefilteredBspline = 3,
    /// Catmull-Rom.
    CatmullRom = 4,
    /// Mitchell-Netravali with `b`, `c`.
    MitchellNetravali = 5,
    /// Gaussian with `sigma`, `radius`.
    Gaussian = 6,
    /// Lanczos with `radius` lobes.
    Lanczos = 7,
}

/// How a kernel or function becomes a BT Volume.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_fit_mode {
    /// Global least squares (the paper's method).
    LeastSquares = 0,
    /// Interpolation at the lattice points.
    Interpolate = 1,
}

/// A kernel and how to fit it. Fields a kernel does not use are ignored.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_kernel_desc {
    /// Which kernel: a `btv_kernel_type` value.
    pub kind: u32,
    /// Mitchell-Netravali B.
    pub b: f64,
    /// Mitchell-Netravali C.
    pub c: f64,
    /// Gaussian standard deviation (voxels).
    pub sigma: f64,
    /// Gaussian radius or Lanczos lobes (voxels, 1..=16).
    pub radius: u32,
    /// A `btv_fit_mode` value.
    pub fit: u32,
    /// Cubes per voxel edge, 1..=4 (0 means 1).
    pub refinement: u32,
}

/// Samples outside the volume.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_boundary {
    /// Repeat the edge sample.
    Clamp = 0,
    /// Zero.
    Zero = 1,
    /// Mirror about the edge sample.
    Mirror = 2,
}

/// Convolution algorithm.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum btv_method {
    /// Phase-split lattice convolution (any kernel).
    Lattice = 0,
    /// Separable passes (separable kernels).
    Separable = 1,
    /// Per-tetrahedron reference (slow).
    Reference = 2,
    /// The lattice method, made brick by brick where a requested level can be and
    /// cached (`btv_bt_set_cache_budget`, `btv_bt_get_cache_stats`): the same images
    /// and meshes in a fraction of the memory.
    OnDemand = 3,
}

/// Ordinate storage precision.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum btv_precision {
    /// 32-bit floats.
    #[default]
    F32 = 0,
    /// 16-bit floats.
    F16 = 1,
}

/// Convolution options (pass NULL for the defaults: clamp, lattice, f32).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_convolve_options {
    /// Boundary rule: a `btv_boundary` value.
    pub boundary: u32,
    /// Algorithm: a `btv_method` value.
    pub method: u32,
    /// Result precision: a `btv_precision` value.
    pub precision: u32,
}

/// A function of world coordinates for least-squares fitting. Called from several
/// threads at once: it must be thread-safe. It must return finite values.
pub type btv_function =
    Option<unsafe extern "C" fn(user: *mut c_void, x: f64, y: f64, z: f64) -> f64>;

/// Read-only facts about a BT Volume.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct btv_bt_info {
    /// Cubes per axis.
    pub cubes: [usize; 3],
    /// Cubes per voxel edge.
    pub refinement: u32,
    /// Lattice ordinates stored.
    pub ordinates: usize,
    /// Smallest ordinate (bounds every value).
    pub value_min: f64,
    /// Largest ordinate.
    pub value_max: f64,
    /// Bytes of ordinates and range tables.
    pub memory_bytes: usize,
    /// Bytes per voxel of the input grid.
    pub bytes_per_voxel: f64,
    /// World origin.
    pub origin: [f64; 3],
    /// World spacing per voxel.
    pub spacing: [f64; 3],
    /// World bounding box, minimum corner.
    pub bounds_min: [f64; 3],
    /// World bounding box, maximum corner.
    pub bounds_max: [f64; 3],
    /// Ordinate precision: a `btv_precision` value.
    pub precision: u32,
}

c_enum!(btv_dtype {
    U8,
    U16,
    I16,
    F32,
    F64
});
c_enum!(btv_synthetic {
    Bucky,
    MarschnerLobb
});
c_enum!(btv_kernel_type {
    Box,
    Tent,
    CubicBspline,
    PrefilteredBspline,
    CatmullRom,
    MitchellNetravali,
    Gaussian,
    Lanczos
});
c_enum!(btv_fit_mode {
    LeastSquares,
    Interpolate
});
c_enum!(btv_boundary {
    Clamp,
    Zero,
    Mirror
});
c_enum!(btv_method {
    Lattice,
    Separable,
    Reference,
    OnDemand
});
c_enum!(btv_precision { F32, F16 });
/// A `btv_boundary` value as the boundary rule.
pub(crate) fn boundary_of(v: u32) -> Result<Boundary, FfiError> {
    Ok(match btv_boundary::from_c(v, "boundary")? {
        btv_boundary::Clamp => Boundary::Clamp,
        btv_boundary::Zero => Boundary::Zero,
        btv_boundary::Mirror => Boundary::Mirror,
    })
}

fn fit_mode_of(v: u32) -> Result<FitMode, FfiError> {
    Ok(match btv_fit_mode::from_c(v, "fit mode")? {
        btv_fit_mode::LeastSquares => FitMode::LeastSquares,
        btv_fit_mode::Interpolate => FitMode::Interpolate,
    })
}

fn kernel_of(d: &btv_kernel_desc) -> Result<(Kernel, FilterOptions), FfiError> {
    let kernel = match btv_kernel_type::from_c(d.kind, "kernel kind")? {
        btv_kernel_type::Box => Kernel::Box,
        btv_kernel_type::Tent => Kernel::Tent,
        btv_kernel_type::CubicBspline => Kernel::CubicBSpline,
        btv_kernel_type::PrefilteredBspline => Kernel::PrefilteredBSpline,
        btv_kernel_type::CatmullRom => Kernel::CatmullRom,
        btv_kernel_type::MitchellNetravali => Kernel::MitchellNetravali { b: d.b, c: d.c },
        btv_kernel_type::Gaussian => Kernel::Gaussian {
            sigma: d.sigma,
            radius: d.radius as usize,
        },
        btv_kernel_type::Lanczos => Kernel::Lanczos {
            a: d.radius as usize,
        },
    };
    let fit = fit_mode_of(d.fit)?;
    Ok((
        kernel,
        FilterOptions {
            fit,
            refinement: d.refinement.max(1) as usize,
        },
    ))
}

fn transform_of(origin: *const f64, spacing: *const f64) -> Result<WorldTransform, FfiError> {
    let t = WorldTransform {
        origin: vec3_or(origin, [0.0; 3], "origin")?,
        spacing: vec3_or(spacing, [1.0; 3], "spacing")?,
        ..Default::default()
    };
    t.validate()?;
    Ok(t)
}

// ---- volumes ------------------------------------------------------------------------

/// Creates a volume by copying `count = nx * ny * nz` samples of type `dtype` (a
/// `btv_dtype` value) from
/// `data` (x fastest). `spacing` and `origin` point to 3 doubles each, or are NULL for
/// (1,1,1) and (0,0,0).
///
/// Errors: NULL_POINTER (data, out); INVALID_ARGUMENT (a zero dimension, `count` not
/// the product of the dims, NaN/Inf samples, spacing <= 0 or non-finite, NaN/Inf
/// origin, bad dtype); TOO_LARGE (the product overflows `size_t` or exceeds 2^32
/// samples or the memory limit). The dims are checked against `count` before `data`
/// is read.
///
/// # Safety
/// `data` must point to `count` readable elements of `dtype`.
#[no_mangle]
pub unsafe extern "C" fn btv_volume_new(
    dtype: u32,
    data: *const c_void,
    count: usize,
    nx: usize,
    ny: usize,
    nz: usize,
    spacing: *const f64,
    origin: *const f64,
    out_volume: *mut *mut btv_volume,
) -> btv_status {
    boundary(|| {
        out(out_volume, "out_volume")?;
        let t = transform_of(origin, spacing)?;
        let dims = [nx, ny, nz];
        let dt = btv_dtype::from_c(dtype, "dtype")?;
        if dims.contains(&0) {
            return Err(invalid(format!("volume dims {dims:?} must all be >= 1")).into());
        }
        let n = checked_product(&dims, MAX_LATTICE_VALUES, "volume")?;
        if count != n {
            return Err(invalid(format!(
                "volume of {dims:?} needs {n} samples, count is {count}"
            ))
            .into());
        }
        let v = match dt {
            btv_dtype::U8 => {
                SampledVolume::from_slice(slice(data as *const u8, count, "data")?, dims, t)
            }
            btv_dtype::U16 => {
                SampledVolume::from_slice(slice(data as *const u16, count, "data")?, dims, t)
            }
            btv_dtype::I16 => {
                SampledVolume::from_slice(slice(data as *const i16, count, "data")?, dims, t)
            }
            btv_dtype::F32 => {
                SampledVolume::from_slice(slice(data as *const f32, count, "data")?, dims, t)
            }
            btv_dtype::F64 => {
                SampledVolume::from_slice(slice(data as *const f64, count, "data")?, dims, t)
            }
        }?;
        give(out_volume, btv_volume { inner: v })
    })
}

/// Creates one of the built-in synthetic volumes (`kind`: a `btv_synthetic` value)
/// with `n^3` samples (2..=512).
///
/// Errors: NULL_POINTER (out); INVALID_ARGUMENT (n out of range, bad kind).
#[no_mangle]
pub extern "C" fn btv_volume_new_synthetic(
    kind: u32,
    n: usize,
    out_volume: *mut *mut btv_volume,
) -> btv_status {
    boundary(|| {
        out(out_volume, "out_volume")?;
        if !(2..=512).contains(&n) {
            return Err(invalid(format!("synthetic volume size {n} must be in 2..=512")).into());
        }
        let v = match btv_synthetic::from_c(kind, "synthetic kind")? {
            btv_synthetic::Bucky => crate::synthetic::bucky(n)?,
            btv_synthetic::MarschnerLobb => crate::synthetic::marschner_lobb_volume(n)?,
        };
        give(out_volume, btv_volume { inner: v })
    })
}

/// Writes the volume's dims (3 values) and value range (min, max) to the given
/// pointers; any of them may be NULL.
///
/// Errors: NULL_POINTER (volume).
#[no_mangle]
pub extern "C" fn btv_volume_info(
    volume: *const btv_volume,
    dims: *mut usize,
    range: *mut f64,
) -> btv_status {
    boundary(|| {
        let v = &arg(volume, "volume")?.inner;
        check_optional_out(dims, "dims")?;
        check_optional_out(range, "range")?;
        if !dims.is_null() {
            slice_mut(dims, 3, 3, "dims")?.copy_from_slice(&v.dims());
        }
        if !range.is_null() {
            let r = v.range();
            slice_mut(range, 2, 2, "range")?.copy_from_slice(&[r[0] as f64, r[1] as f64]);
        }
        Ok(())
    })
}

/// Copies the samples as floats (x fastest) into `dst`, which holds `dst_len` floats.
///
/// Errors: NULL_POINTER (volume, dst); BUFFER_TOO_SMALL (`dst_len` < sample count).
#[no_mangle]
pub extern "C" fn btv_volume_copy_samples(
    volume: *const btv_volume,
    dst: *mut f32,
    dst_len: usize,
) -> btv_status {
    boundary(|| {
        let v = &arg(volume, "volume")?.inner;
        let n = v.data().len();
        let d = slice_mut(dst, dst_len, n, "dst")?;
        for (o, s) in d.iter_mut().zip(v.data().iter()) {
            *o = *s;
        }
        Ok(())
    })
}

/// Frees a volume; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_volume_free(volume: *mut btv_volume) {
    take(volume)
}

// ---- filters ------------------------------------------------------------------------

/// Fits a kernel into a BT Volume filter.
///
/// Errors: NULL_POINTER (desc, out); INVALID_ARGUMENT (radius 0 or > 16, sigma <= 0,
/// NaN/Inf parameters, parameters whose kernel values overflow (e.g. sigma 1e-300),
/// refinement > 4, bad kind or fit values). Fields the kernel does not use are ignored.
#[no_mangle]
pub extern "C" fn btv_filter_new(
    desc: *const btv_kernel_desc,
    out_filter: *mut *mut btv_filter,
) -> btv_status {
    boundary(|| {
        out(out_filter, "out_filter")?;
        let (k, o) = kernel_of(arg(desc, "desc")?)?;
        let inner = with_progress(|p| Ok(BtFilter::new_with_progress(k, o, p)?))?;
        give(out_filter, btv_filter { inner })
    })
}

struct UserFn {
    f: unsafe extern "C" fn(*mut c_void, f64, f64, f64) -> f64,
    user: usize,
}

impl UserFn {
    fn call(&self, p: [f64; 3]) -> f64 {
        // SAFETY: the caller promised a valid, thread-safe function and user pointer.
        unsafe { (self.f)(self.user as *mut c_void, p[0], p[1], p[2]) }
    }
}

/// Fits a caller kernel `f(user, x, y, z)` (voxel offsets from the kernel centre,
/// zero outside `[-radius, radius]^3`) into a BT Volume filter.
///
/// Errors: NULL_POINTER (f, out); INVALID_ARGUMENT (radius 0 or > 16, refinement > 4,
/// bad fit mode, the function returned NaN/Inf or values beyond the f32 range).
/// `f` and `user` are only used during this call.
///
/// # Safety
/// `f` must be safe to call from several threads at once with `user`.
#[no_mangle]
pub unsafe extern "C" fn btv_filter_new_custom(
    f: btv_function,
    user: *mut c_void,
    radius: u32,
    fit_mode: u32,
    refinement: u32,
    out_filter: *mut *mut btv_filter,
) -> btv_status {
    boundary(|| {
        out(out_filter, "out_filter")?;
        let f = f.ok_or(FfiError::Null("f"))?;
        let uf = std::sync::Arc::new(UserFn {
            f,
            user: user as usize,
        });
        let kernel = Kernel::Custom {
            name: "custom".into(),
            f: std::sync::Arc::new(move |p| uf.call(p)),
            radius: radius as usize,
        };
        let fit = fit_mode_of(fit_mode)?;
        let opts = FilterOptions {
            fit,
            refinement: refinement.max(1) as usize,
        };
        let inner = with_progress(|p| Ok(BtFilter::new_with_progress(kernel, opts, p)?))?;
        give(out_filter, btv_filter { inner })
    })
}

/// The filter's approximation error against its kernel: max, RMS and the kernel's
/// peak value. Any pointer except `filter` may be NULL.
///
/// Errors: NULL_POINTER (filter).
#[no_mangle]
pub extern "C" fn btv_filter_error(
    filter: *const btv_filter,
    max_abs: *mut f64,
    rms: *mut f64,
    peak: *mut f64,
) -> btv_status {
    boundary(|| {
        let e = arg(filter, "filter")?.inner.error();
        let outputs = [
            (max_abs, e.max_abs, "max_abs"),
            (rms, e.rms, "rms"),
            (peak, e.peak, "peak"),
        ];
        for &(p, _, name) in &outputs {
            check_optional_out(p, name)?;
        }
        for (p, v, name) in outputs {
            if !p.is_null() {
                *out(p, name)? = v;
            }
        }
        Ok(())
    })
}

/// Frees a filter; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_filter_free(filter: *mut btv_filter) {
    take(filter)
}

// ---- BT Volumes ---------------------------------------------------------------------

/// Convolves a volume with a filter into a new BT Volume (options may be NULL).
///
/// Errors: NULL_POINTER (volume, filter, out); INVALID_ARGUMENT (fewer than 2 samples
/// on an axis, the separable method with a custom kernel, bad option values);
/// TOO_LARGE (an output lattice beyond 2^32 ordinates, or beyond the memory limit:
/// about 12 bytes per ordinate and 16 per sample, checked before allocating);
/// UNSUPPORTED (f16 precision with ordinates beyond the f16 range).
#[no_mangle]
pub extern "C" fn btv_convolve(
    volume: *const btv_volume,
    filter: *const btv_filter,
    options: *const btv_convolve_options,
    out_bt: *mut *mut btv_bt,
) -> btv_status {
    boundary(|| {
        out(out_bt, "out_bt")?;
        let v = &arg(volume, "volume")?.inner;
        let f = &arg(filter, "filter")?.inner;
        let o = convolve_options_of(options)?;
        let inner = with_progress(|p| Ok(convolve_with_progress(v, f, &o, p)?))?;
        give(out_bt, btv_bt { inner })
    })
}

/// Convolves like [`btv_convolve`], giving the volume up: the same BT Volume in less
/// memory. On demand (`BTV_METHOD_ON_DEMAND`), the padded samples the bricks are made
/// from are made in the volume's own buffer, and the smooth shading normals keep a
/// uint8 or int16 copy of the samples where every sample is such an integer, so the
/// float samples are not held twice (a 1024^3 uint8 volume: 4.3 GB less).
///
/// Once the arguments are checked, `*volume` is freed and set to NULL, whether the
/// convolution then succeeds or fails (a cancelled or refused call keeps nothing).
///
/// Errors: NULL_POINTER (volume, *volume, filter, out), with nothing freed; then as
/// [`btv_convolve`].
#[no_mangle]
pub extern "C" fn btv_convolve_consume(
    volume: *mut *mut btv_volume,
    filter: *const btv_filter,
    options: *const btv_convolve_options,
    out_bt: *mut *mut btv_bt,
) -> btv_status {
    boundary(|| {
        out(out_bt, "out_bt")?;
        let slot = out(volume, "volume")?;
        arg(*slot as *const btv_volume, "*volume")?;
        let f = &arg(filter, "filter")?.inner;
        let o = convolve_options_of(options)?;
        // SAFETY: `*slot` is a live handle made by `give` (Box::into_raw); it is taken
        // once, and the caller's pointer is cleared so that it is not freed again.
        let v = unsafe { Box::from_raw(*slot) };
        *slot = std::ptr::null_mut();
        let inner = with_progress(|p| Ok(convolve_owned(v.inner, f, &o, p)?))?;
        give(out_bt, btv_bt { inner })
    })
}

/// The convolution options a caller passed (NULL: the defaults).
pub(crate) fn convolve_options_of(
    options: *const btv_convolve_options,
) -> Result<ConvolveOptions, FfiError> {
    if options.is_null() {
        return Ok(ConvolveOptions::default());
    }
    let o = arg(options, "options")?;
    let method = btv_method::from_c(o.method, "method")?;
    Ok(ConvolveOptions {
        boundary: boundary_of(o.boundary)?,
        method: match method {
            btv_method::Lattice | btv_method::OnDemand => ConvolveMethod::Lattice,
            btv_method::Separable => ConvolveMethod::Separable,
            btv_method::Reference => ConvolveMethod::Reference,
        },
        storage: match method {
            btv_method::OnDemand => crate::Storage::on_demand(),
            _ => crate::Storage::Lattice,
        },
        precision: precision_of(btv_precision::from_c(o.precision, "precision")?),
        ..ConvolveOptions::default()
    })
}

fn precision_of(p: btv_precision) -> Precision {
    match p {
        btv_precision::F32 => Precision::F32,
        btv_precision::F16 => Precision::F16,
    }
}

/// Fits `f(user, x, y, z)` (world coordinates) by least squares (or interpolation) on
/// the box of `nx * ny * nz` voxels at `origin` with `spacing` (3 doubles each, NULL for
/// defaults), with `refinement` cubes per voxel edge (0 means 1).
///
/// Errors: NULL_POINTER (f, out); INVALID_ARGUMENT (zero dims, refinement > 16, bad
/// fit mode, bad spacing or origin, function values that are NaN/Inf or beyond f32);
/// TOO_LARGE (a lattice of `(3 r n + 1)` points per axis beyond 2^32 points or
/// overflowing, or beyond the memory limit: about 112 bytes per lattice point for least
/// squares, 24 for interpolation; refused before allocating or calling `f`, so e.g.
/// nx = ny = nz = 100000 returns at once); NO_CONVERGENCE.
///
/// # Safety
/// `f` must be safe to call from several threads at once with `user`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn btv_fit_function(
    f: btv_function,
    user: *mut c_void,
    nx: usize,
    ny: usize,
    nz: usize,
    spacing: *const f64,
    origin: *const f64,
    fit_mode: u32,
    refinement: u32,
    out_bt: *mut *mut btv_bt,
) -> btv_status {
    boundary(|| {
        out(out_bt, "out_bt")?;
        let f = f.ok_or(FfiError::Null("f"))?;
        let uf = UserFn {
            f,
            user: user as usize,
        };
        let grid = Grid {
            transform: transform_of(origin, spacing)?,
            voxels: [nx, ny, nz],
        };
        let opts = FitOptions {
            mode: fit_mode_of(fit_mode)?,
            refinement: refinement.max(1) as usize,
            ..FitOptions::default()
        };
        let g = move |p: [f64; 3]| uf.call(p);
        let inner = with_progress(|p| Ok(fit_with_progress(&g, &grid, &opts, p)?))?;
        give(out_bt, btv_bt { inner })
    })
}

/// Field value at a world point (3 doubles), clamped into the volume.
///
/// Errors: NULL_POINTER (bt, point, value); INVALID_ARGUMENT (non-finite point).
/// Finite points outside the volume, however far, are clamped into it.
#[no_mangle]
pub extern "C" fn btv_bt_value(
    bt: *const btv_bt,
    point: *const f64,
    value: *mut f64,
) -> btv_status {
    btv_bt_value_gradient(bt, point, value, std::ptr::null_mut())
}

/// Field value and world-space gradient (3 doubles; NULL to skip) at a world point.
///
/// Errors: NULL_POINTER (bt, point, value); INVALID_ARGUMENT (non-finite point).
#[no_mangle]
pub extern "C" fn btv_bt_value_gradient(
    bt: *const btv_bt,
    point: *const f64,
    value: *mut f64,
    gradient: *mut f64,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        value_gradient_at(point, value, gradient, |p| {
            let (v, g) = b.value_gradient(p);
            (g, v)
        })
    })
}

/// Facts about a BT Volume. (Not `btv_bt_info`: in C that name is the struct's typedef.)
///
/// Errors: NULL_POINTER (bt, info).
#[no_mangle]
pub extern "C" fn btv_bt_get_info(bt: *const btv_bt, info: *mut btv_bt_info) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let o = out(info, "info")?;
        let t = b.transform();
        let (lo, hi) = b.world_bounds();
        let r = b.value_range();
        *o = btv_bt_info {
            cubes: b.dims().cubes,
            refinement: b.refinement() as u32,
            ordinates: b.dims().points().iter().product(),
            value_min: r[0] as f64,
            value_max: r[1] as f64,
            memory_bytes: b.memory_bytes(),
            bytes_per_voxel: b.bytes_per_voxel(),
            origin: t.origin,
            spacing: t.spacing,
            bounds_min: lo,
            bounds_max: hi,
            precision: match b.precision() {
                Precision::F32 => btv_precision::F32 as u32,
                Precision::F16 => btv_precision::F16 as u32,
            },
        };
        Ok(())
    })
}

/// Number of tetrahedra whose coefficient range contains at least one of the
/// `n_isos` iso values (what a culling pass keeps).
///
/// Errors: NULL_POINTER (bt, isos when n_isos > 0, count); INVALID_ARGUMENT (NaN or Inf iso).
#[no_mangle]
pub extern "C" fn btv_bt_count_active_tets(
    bt: *const btv_bt,
    isos: *const f64,
    n_isos: usize,
    count: *mut usize,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let c = out(count, "count")?;
        let isos = if n_isos == 0 {
            &[][..]
        } else {
            slice(isos, n_isos, "isos")?
        };
        if isos.iter().any(|v| !v.is_finite()) {
            return Err(invalid("iso values must be finite").into());
        }
        *c = b.count_active_tets(isos)?;
        Ok(())
    })
}

/// Frees a BT Volume; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_bt_free(bt: *mut btv_bt) {
    take(bt)
}
