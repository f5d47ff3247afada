//! C ABI: saving and loading BT Volumes as .btv files.

use std::ffi::c_char;

use super::{arg, boundary, btv_status, check_optional_out, give, out, slice, slice_mut, FfiError};
use crate::btvolume::Precision;
use crate::error::invalid;
use crate::ffi::handles::{
    btv_bt, btv_convolve_options, btv_filter, btv_precision, btv_volume, convolve_options_of,
};
use crate::io::btv::{load_btv, save_btv, BtvMeta, CullWindow, SaveOptions};
use crate::io::btv_samples::{save_btv_samples, Recipe};
use crate::transform::orthonormalize;

/// How a .btv file is written (pass NULL for the defaults: the volume's precision,
/// no culling).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_save_options {
    /// Non-zero to convert to `precision` (a `btv_precision` value) when writing.
    pub set_precision: i32,
    /// The precision to write when `set_precision` is non-zero.
    pub precision: u32,
    /// Non-zero to drop cubes whose range lies outside [cull_lo, cull_hi] (lossless
    /// for iso levels inside the window).
    pub cull: i32,
    /// Lowest iso level the file must render exactly.
    pub cull_lo: f64,
    /// Highest iso level the file must render exactly.
    pub cull_hi: f64,
    /// Lossy: cubes with max - min below this are stored as their mean (0 = off).
    pub flat_threshold: f32,
}

/// A C string argument as UTF-8.
fn c_str<'a>(p: *const c_char, name: &'static str) -> Result<&'a str, FfiError> {
    if p.is_null() {
        return Err(FfiError::Null(name));
    }
    // SAFETY: non-NULL; the caller promises a NUL-terminated string.
    let s = unsafe { std::ffi::CStr::from_ptr(p) };
    s.to_str()
        .map_err(|_| FfiError::Status(btv_status::InvalidArgument, format!("{name} is not UTF-8")))
}

/// Writes the samples of `volume` and the recipe of its BT Volume (`filter`, and
/// `options` or NULL for the defaults: the boundary, the precision) to `path` as a
/// samples `.btv` file, atomically: about 4 bytes per voxel, where `btv_bt_save` writes
/// every ordinate (~110). `btv_bt_load` gives the BT Volume on demand, with the
/// ordinates `btv_convolve` of the same arguments gives with BTV_METHOD_LATTICE or
/// BTV_METHOD_ON_DEMAND (the separable and reference methods differ by rounding; the
/// method is not stored).
///
/// Errors: NULL_POINTER (volume, filter, path); INVALID_ARGUMENT (path not UTF-8, bad
/// options, a filter from `btv_filter_new_custom`: a function cannot be stored, a
/// volume with fewer than 2 samples along an axis); IO (missing folder, no space...). On
/// any error an existing file at `path` is left as it was.
///
/// # Safety
/// `path` must be a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn btv_save_samples(
    volume: *const btv_volume,
    filter: *const btv_filter,
    options: *const btv_convolve_options,
    path: *const c_char,
) -> btv_status {
    boundary(|| {
        let v = &arg(volume, "volume")?.inner;
        let f = &arg(filter, "filter")?.inner;
        let opts = convolve_options_of(options)?;
        let path = c_str(path, "path")?;
        let meta = BtvMeta::from_filter(f, "btv_save_samples");
        save_btv_samples(path, v, &Recipe::new(f, &opts), &meta)?;
        Ok(())
    })
}

/// Writes a BT Volume to `path` (a .btv file), atomically: a temporary file in the same
/// folder is written, synced and renamed, so a failure never leaves a partial file.
///
/// Errors: NULL_POINTER (bt, path); INVALID_ARGUMENT (path not UTF-8, NaN/Inf or
/// reversed cull window, negative or NaN threshold, bad precision value); UNSUPPORTED
/// (ordinates that do not fit f16); IO (missing folder, a folder or "" as the path, no
/// space...). On any error an existing file at `path` is left as it was.
///
/// # Safety
/// `path` must be a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn btv_bt_save(
    bt: *const btv_bt,
    path: *const c_char,
    options: *const btv_save_options,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let path = c_str(path, "path")?;
        let mut opts = SaveOptions::default();
        if !options.is_null() {
            let o = arg(options, "options")?;
            if o.set_precision != 0 {
                opts.precision = Some(match btv_precision::from_c(o.precision, "precision")? {
                    btv_precision::F32 => Precision::F32,
                    btv_precision::F16 => Precision::F16,
                });
            }
            if o.cull != 0 {
                if !(o.cull_lo.is_finite() && o.cull_hi.is_finite() && o.cull_lo <= o.cull_hi) {
                    return Err(invalid("the cull window must be finite with lo <= hi").into());
                }
                opts.cull = Some(CullWindow {
                    lo: o.cull_lo,
                    hi: o.cull_hi,
                });
            }
            if o.flat_threshold != 0.0 {
                if !(o.flat_threshold.is_finite() && o.flat_threshold > 0.0) {
                    return Err(invalid("flat_threshold must be finite and >= 0").into());
                }
                opts.flat_threshold = Some(o.flat_threshold);
            }
        }
        save_btv(path, b, &BtvMeta::default(), &opts)?;
        Ok(())
    })
}

/// Loads a .btv file into a new BT Volume.
///
/// Errors: NULL_POINTER (path, out); INVALID_ARGUMENT (path not UTF-8); IO (missing or
/// unreadable file, a folder); FORMAT (wrong magic, unknown or future version,
/// truncated or corrupt data, checksum mismatch, empty file); TOO_LARGE (declared sizes
/// beyond the file or the limits). Nothing larger than the file justifies is allocated.
///
/// # Safety
/// `path` must be a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn btv_bt_load(path: *const c_char, out_bt: *mut *mut btv_bt) -> btv_status {
    boundary(|| {
        out(out_bt, "out_bt")?;
        let path = c_str(path, "path")?;
        let (bt, _meta) = load_btv(path)?;
        give(out_bt, btv_bt { inner: bt })
    })
}

/// How `btv_volume_read` reads a file (pass NULL for the defaults: detached data files
/// confined to the header's folder, the first array of a `.npz`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct btv_read_options {
    /// Non-zero lets a detached header (`.nhdr`, `.mhd`) name a data file outside its
    /// own folder (an absolute path, `..`, a symbolic link leading out). Off by
    /// default: a hostile header could otherwise make btvol read any file.
    pub allow_outside_dir: i32,
    /// The array to read (NUL-terminated), or NULL: of a `.npz` file (without `.npy`;
    /// NULL: the first), or the point array of a `.vti` file (NULL: its active
    /// scalars, else its first one-component point array).
    pub npz_array: *const c_char,
}

/// Reads a volume file into a new volume with the readers and limits of the command
/// line, choosing the reader by the extension: `.nrrd` `.nhdr` `.mha` `.mhd` `.nii`
/// `.nii.gz` `.npy` `.npz` `.dx` `.inv3` `.vtk` (legacy structured points) `.vti`
/// (VTK XML image data), a DICOM series (its directory, or one of its files: `.dcm` or
/// any file that starts like DICOM; sorted by Image Position, Rescale Slope/Intercept
/// applied, LPS world). Each
/// sample is placed where the file says (flipped and permuted axes are reordered; see
/// README "Where the voxels go").
///
/// Errors: NULL_POINTER (path, out); INVALID_ARGUMENT (path or npz_array not UTF-8,
/// a headerless `.raw` file: use `btv_volume_new` with its layout); IO (missing file,
/// a FIFO or device); FORMAT (malformed, truncated or corrupt files, bad
/// spacings, sheared grids); UNSUPPORTED (unknown extension, detached data outside the
/// folder without `allow_outside_dir`); TOO_LARGE (beyond 2^32 samples or the memory
/// limit, checked before the samples are read).
///
/// # Safety
/// `path` (and `options->npz_array` unless NULL) must be NUL-terminated strings.
#[no_mangle]
pub unsafe extern "C" fn btv_volume_read(
    path: *const c_char,
    options: *const btv_read_options,
    out_volume: *mut *mut btv_volume,
) -> btv_status {
    boundary(|| {
        out(out_volume, "out_volume")?;
        let path = c_str(path, "path")?;
        let mut opts = crate::io::ReadOptions::default();
        if !options.is_null() {
            let o = arg(options, "options")?;
            opts.allow_outside_dir = o.allow_outside_dir != 0;
            if !o.npz_array.is_null() {
                opts.npz_array = Some(c_str(o.npz_array, "npz_array")?.to_string());
            }
        }
        let v = crate::io::read_volume(path, &opts)?;
        give(out_volume, btv_volume { inner: v })
    })
}

/// Writes the volume's spacing and the world position of sample (0, 0, 0) (3 doubles
/// each) to the given pointers; either may be NULL. Sample `(i, j, k)` lies at
/// `origin + D * (spacing * (i, j, k))`, with `D` the direction matrix
/// (`btv_volume_get_direction`; the identity for axis-aligned grids).
///
/// Errors: NULL_POINTER (volume).
#[no_mangle]
pub extern "C" fn btv_volume_get_transform(
    volume: *const btv_volume,
    spacing: *mut f64,
    origin: *mut f64,
) -> btv_status {
    boundary(|| {
        let v = &arg(volume, "volume")?.inner;
        check_optional_out(spacing, "spacing")?;
        check_optional_out(origin, "origin")?;
        let t = v.transform();
        for (p, values, name) in [
            (spacing, t.spacing, "spacing"),
            (origin, t.origin, "origin"),
        ] {
            if !p.is_null() {
                slice_mut(p, 3, 3, name)?.copy_from_slice(&values);
            }
        }
        Ok(())
    })
}

/// Writes a direction matrix (9 doubles, row-major like VTK's `GetDirectionMatrix`:
/// column `a` is the world direction of index axis `a`) to `direction`.
fn write_direction(direction: *mut f64, d: &[[f64; 3]; 3]) -> Result<(), FfiError> {
    let o = slice_mut(direction, 9, 9, "direction")?;
    for (dst, src) in o.iter_mut().zip(d.iter().flatten()) {
        *dst = *src;
    }
    Ok(())
}

/// Writes the volume's direction matrix (9 doubles, row-major: column `a` is the world
/// direction of index axis `a`, as `vtkImageData::GetDirectionMatrix`) to `direction`.
/// The identity for axis-aligned grids; readers fill it from the file (NRRD `space
/// directions`, MetaImage `TransformMatrix`, NIfTI sform/qform, DICOM Image
/// Orientation, VTK `Direction`).
///
/// Errors: NULL_POINTER (volume, direction).
#[no_mangle]
pub extern "C" fn btv_volume_get_direction(
    volume: *const btv_volume,
    direction: *mut f64,
) -> btv_status {
    boundary(|| {
        let v = &arg(volume, "volume")?.inner;
        write_direction(direction, &v.transform().direction)
    })
}

/// Sets the volume's direction matrix (9 doubles, row-major, as
/// `btv_volume_get_direction`). A BT Volume convolved from the volume carries it:
/// renderers, meshes and value queries then work in world space. The matrix must be
/// orthonormal (a rotation, possibly with a reflection) to 1e-4 (float rounding); it is
/// made exactly orthonormal. On error the volume is unchanged.
///
/// Errors: NULL_POINTER (volume, direction); INVALID_ARGUMENT (NaN/Inf, singular,
/// sheared or scaled matrices).
#[no_mangle]
pub extern "C" fn btv_volume_set_direction(
    volume: *mut btv_volume,
    direction: *const f64,
) -> btv_status {
    boundary(|| {
        let v = &mut out(volume, "volume")?.inner;
        let d = slice(direction, 9, "direction")?;
        let m: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| d[3 * r + c]));
        let mut t = v.transform();
        t.direction = orthonormalize(m, "direction")?;
        v.set_transform(t)?;
        Ok(())
    })
}

/// Writes the BT Volume's direction matrix (9 doubles, row-major, as
/// `btv_volume_get_direction`): the one of the volume it was convolved from, or of the
/// `.btv` file it was loaded from.
///
/// Errors: NULL_POINTER (bt, direction).
#[no_mangle]
pub extern "C" fn btv_bt_get_direction(bt: *const btv_bt, direction: *mut f64) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        write_direction(direction, &b.transform().direction)
    })
}
