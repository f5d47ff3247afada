//! NIfTI-1 single files: `.nii` and gzip-compressed `.nii.gz`. The 348-byte header
//! is parsed by the `nifti` crate (either byte order); the data is read here so its
//! size can be checked against the file first. Datatypes u8, i8, i16, u16, i32, u32,
//! f32, f64; `scl_slope` / `scl_inter` are applied (a slope of 0 means none).
//! Placement, as nibabel and FSL read it: the sform when `sform_code > 0`, else the
//! qform (quaternion, `qfac = pixdim[0]`, `pixdim[1..=3]`, offsets) when
//! `qform_code > 0`, else `pixdim[1..=3]` along the axes from 0. World coordinates are
//! NIfTI's RAS+ (x to the right, y anterior, z superior; LPS tools such as ITK show x
//! and y negated). Flipped and permuted axes are reordered so that every voxel keeps
//! its place (the MNI templates' sform has -2 on x); rotated grids get a direction
//! matrix.
//! Volumes with more than three dimensions must have size 1 beyond the third.

use std::io::Read;
use std::path::Path;

use flate2::read::MultiGzDecoder;

use super::{
    axis_steps, bad, byte_count, decode_samples, finish_placed_volume, inflate_bounded, read_file,
    sample_count, unsupported, DType, Endian,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// Size of a NIfTI-1 header.
const HEADER_BYTES: usize = 348;

/// Reads a `.nii` or `.nii.gz` file (gzip is recognised by its magic bytes).
pub fn read_nifti(path: &Path) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_nifti(&path.display().to_string(), &bytes)
}

/// Decodes the bytes of a `.nii` or `.nii.gz` file; `name` names it in messages.
pub fn decode_nifti(name: &str, bytes: &[u8]) -> Result<SampledVolume> {
    let gz = bytes.starts_with(&[0x1f, 0x8b]);
    // The header first: at most 348 bytes, decompressed when needed.
    let head = if gz {
        let mut h = Vec::new();
        MultiGzDecoder::new(bytes)
            .take(HEADER_BYTES as u64)
            .read_to_end(&mut h)
            .map_err(|e| bad(name, format!("corrupt gzip data: {e}")))?;
        h
    } else {
        bytes[..bytes.len().min(HEADER_BYTES)].to_vec()
    };
    if head.len() < HEADER_BYTES {
        return Err(bad(
            name,
            format!(
                "{} bytes is too short for a NIfTI-1 header (348)",
                head.len()
            ),
        ));
    }
    let h = ::nifti::NiftiHeader::from_reader(&head[..])
        .map_err(|e| bad(name, format!("not a NIfTI-1 file: {e}")))?;
    if h.sizeof_hdr != HEADER_BYTES as i32 {
        return Err(bad(
            name,
            format!("sizeof_hdr is {}, not 348", h.sizeof_hdr),
        ));
    }
    if &h.magic != b"n+1\0" {
        return Err(unsupported(
            name,
            "header magic 'ni1': .hdr/.img pairs are not supported, only single .nii files",
        ));
    }
    let endian = match h.endianness {
        ::nifti::Endianness::Little => Endian::Little,
        ::nifti::Endianness::Big => Endian::Big,
    };
    let nd = h.dim[0] as usize;
    if !(1..=7).contains(&nd) {
        return Err(bad(name, format!("dim[0] = {nd} is not in 1..=7")));
    }
    let mut dims = [1usize; 3];
    for (d, out) in dims.iter_mut().enumerate().take(nd) {
        let v = h.dim[d + 1] as i16;
        if v < 1 {
            return Err(bad(name, format!("dim[{}] = {v} must be >= 1", d + 1)));
        }
        *out = v as usize;
    }
    if let Some(d) = (4..=nd).find(|&d| h.dim[d] as i16 != 1) {
        return Err(unsupported(
            name,
            format!(
                "dim[{d}] = {}: btvol reads one 3-D volume, not a series",
                h.dim[d] as i16
            ),
        ));
    }
    let dtype = match h.datatype {
        2 => DType::U8,
        4 => DType::I16,
        8 => DType::I32,
        16 => DType::F32,
        64 => DType::F64,
        256 => DType::I8,
        512 => DType::U16,
        768 => DType::U32,
        t @ (1 | 32 | 128 | 1024 | 1280 | 1536 | 1792 | 2048 | 2304) => {
            return Err(unsupported(
                name,
                format!("NIfTI datatype {t} is not supported"),
            ))
        }
        t => return Err(bad(name, format!("unknown NIfTI datatype {t}"))),
    };
    if h.bitpix as usize != 8 * dtype.size() {
        return Err(bad(
            name,
            format!(
                "bitpix {} does not match datatype {}",
                h.bitpix,
                dtype.name()
            ),
        ));
    }
    let off = h.vox_offset;
    if !off.is_finite() || off < HEADER_BYTES as f32 || off.fract() != 0.0 || off > 1e12 {
        return Err(bad(
            name,
            format!("vox_offset {off} is not a valid data offset"),
        ));
    }
    let off = off as usize;
    let mut spacing = [1.0f64; 3];
    for (d, out) in spacing.iter_mut().enumerate().take(nd) {
        let p = h.pixdim[d + 1] as f64;
        if !(p.is_finite() && p != 0.0) {
            return Err(bad(
                name,
                format!("pixdim[{}] = {p} is not a valid spacing", d + 1),
            ));
        }
        *out = p.abs();
    }
    let (what, steps, origin) = placement(&h, spacing);
    let n = sample_count(name, dims)?;
    let need = byte_count(name, n, dtype)?;
    let total = off
        .checked_add(need)
        .ok_or_else(|| bad(name, "data size overflows"))?;
    let inflated;
    let data: &[u8] = if gz {
        inflated = inflate_bounded(name, MultiGzDecoder::new(bytes), bytes.len(), total)?;
        &inflated[off..]
    } else {
        if bytes.len() < total {
            return Err(bad(
                name,
                format!(
                    "{dims:?} {} samples at offset {off} need {total} bytes, the file has {}",
                    dtype.name(),
                    bytes.len()
                ),
            ));
        }
        &bytes[off..]
    };
    let mut values = decode_samples(name, data, n, dtype, endian)?;
    let (slope, inter) = (h.scl_slope, h.scl_inter);
    if slope != 0.0 && slope.is_finite() && inter.is_finite() && (slope != 1.0 || inter != 0.0) {
        for v in &mut values {
            *v = (*v as f64 * slope as f64 + inter as f64) as f32;
        }
    }
    finish_placed_volume(name, what, values, dims, steps, origin)
}

/// The header field that places the voxels, the world step along each index axis and
/// the world position of voxel 0 (NIfTI-1 methods 3, 2 and 1).
fn placement(
    h: &::nifti::NiftiHeader,
    spacing: [f64; 3],
) -> (&'static str, [[f64; 3]; 3], [f64; 3]) {
    if h.sform_code > 0 {
        let r = [h.srow_x, h.srow_y, h.srow_z].map(|r| r.map(f64::from));
        let steps = std::array::from_fn(|a| [r[0][a], r[1][a], r[2][a]]);
        return ("sform", steps, [r[0][3], r[1][3], r[2][3]]);
    }
    if h.qform_code > 0 {
        let (b, c, d) = (
            f64::from(h.quatern_b),
            f64::from(h.quatern_c),
            f64::from(h.quatern_d),
        );
        // a from the unit quaternion; a sum just above 1 (rounding) means a = 0.
        let a2 = 1.0 - (b * b + c * c + d * d);
        let (a, b, c, d) = if a2 < 1e-7 {
            let n = (b * b + c * c + d * d).sqrt();
            (0.0, b / n, c / n, d / n)
        } else {
            (a2.sqrt(), b, c, d)
        };
        let rot = [
            [
                a * a + b * b - c * c - d * d,
                2.0 * (b * c - a * d),
                2.0 * (b * d + a * c),
            ],
            [
                2.0 * (b * c + a * d),
                a * a + c * c - b * b - d * d,
                2.0 * (c * d - a * b),
            ],
            [
                2.0 * (b * d - a * c),
                2.0 * (c * d + a * b),
                a * a + d * d - c * c - b * b,
            ],
        ];
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let scale = [spacing[0], spacing[1], qfac * spacing[2]];
        let steps = std::array::from_fn(|ax| std::array::from_fn(|k| rot[k][ax] * scale[ax]));
        let origin = [h.quatern_x, h.quatern_y, h.quatern_z].map(f64::from);
        return ("qform", steps, origin);
    }
    ("pixdim", axis_steps(spacing), [0.0; 3])
}
