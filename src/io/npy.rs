//! NumPy `.npy` arrays and `.npz` archives, through the `ndarray-npy` crate. Arrays
//! are 3-D, indexed `[z][y][x]` (C order, x fastest in memory) or stored in Fortran
//! order (then x slowest in memory, the same logical indexing); element types
//! `|u1 |i1 <u2 <i2 <u4 <i4 <f4 <f8` and their big-endian forms. The file carries no
//! spacing or origin: unit spacing, origin 0.
//!
//! The array's size is checked against the bytes present before any buffer for it is
//! made (through `ndarray-npy`'s zero-copy view, which checks the length first).

use std::io::{Cursor, Read, Write};
use std::path::Path;

use ndarray::{Array3, ArrayView3};
use ndarray_npy::{
    ReadNpyExt, ReadableElement, ViewElement, ViewNpyError, ViewNpyExt, WritableElement,
    WriteNpyExt,
};

use super::{
    bad, check_samples_memory, encode_samples, finish_volume, io_err, read_file, sample_count,
    unsupported, write_atomic, DType, Endian, MAX_DEFLATE_RATIO,
};
use crate::error::{Error, Result};
use crate::volume::SampledVolume;

/// Element types an `.npy` array may hold.
trait Elem: ViewElement + ReadableElement + Copy {
    fn to_f32(self) -> f32;
}

macro_rules! elem {
    ($($t:ty),*) => {$(
        impl Elem for $t {
            #[inline]
            fn to_f32(self) -> f32 {
                self as f32
            }
        }
    )*};
}
elem!(u8, i8, u16, i16, u32, i32, f32, f64);

fn view_error(name: &str, e: ViewNpyError) -> Error {
    match e {
        ViewNpyError::WrongNdim(_, n) => bad(
            name,
            format!("array is {n}-dimensional; btvol reads 3-D arrays [z][y][x]"),
        ),
        ViewNpyError::LengthOverflow => {
            Error::TooLarge(format!("{name}: the array's shape overflows"))
        }
        e => bad(name, format!("not a valid .npy array: {e}")),
    }
}

/// The x-fastest samples and `[nx, ny, nz]` of a 3-D array view.
fn samples<T: Elem>(name: &str, v: ArrayView3<T>) -> Result<(Vec<f32>, [usize; 3])> {
    let (nz, ny, nx) = v.dim();
    let dims = [nx, ny, nz];
    let n = sample_count(name, dims)?;
    check_samples_memory(name, n)?;
    Ok((v.iter().map(|&x| x.to_f32()).collect(), dims))
}

/// The same bytes with the byte-order character of the header's `descr` flipped, so
/// that a zero-copy view can check a non-native array's length.
fn flipped_byte_order(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let (start, len): (usize, usize) = match bytes.get(6) {
        Some(1) => (
            10,
            bytes
                .get(8..10)
                .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]) as usize),
        ),
        _ => (
            12,
            bytes
                .get(8..12)
                .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
        ),
    };
    let end = start.saturating_add(len).min(out.len());
    for i in start.max(1)..end {
        if matches!(out[i], b'<' | b'>') && matches!(out[i - 1], b'\'' | b'"') {
            out[i] = if out[i] == b'<' { b'>' } else { b'<' };
            break;
        }
    }
    out
}

/// Reads the array as `T`; None when its descriptor is not `T`'s.
fn attempt<T: Elem>(name: &str, bytes: &[u8]) -> Result<Option<(Vec<f32>, [usize; 3])>>
where
    for<'a> ArrayView3<'a, T>: ViewNpyExt<'a>,
    Array3<T>: ReadNpyExt,
{
    let read_owned = || -> Result<Option<(Vec<f32>, [usize; 3])>> {
        let a = Array3::<T>::read_npy(bytes)
            .map_err(|e| bad(name, format!("not a valid .npy array: {e}")))?;
        samples(name, a.view()).map(Some)
    };
    match ArrayView3::<T>::view_npy(bytes) {
        Ok(v) => samples(name, v).map(Some),
        Err(ViewNpyError::WrongDescriptor(_)) => Ok(None),
        // The view checks the length before the alignment: the size is right.
        Err(ViewNpyError::MisalignedData) => read_owned(),
        Err(ViewNpyError::NonNativeEndian) => {
            // Check the length on the native-order twin before reading for real.
            let twin = flipped_byte_order(bytes);
            match ArrayView3::<T>::view_npy(&twin) {
                Ok(_) | Err(ViewNpyError::MisalignedData) => read_owned(),
                Err(e) => Err(view_error(name, e)),
            }
        }
        Err(e) => Err(view_error(name, e)),
    }
}

/// Checks the version and the header length of an `.npy` file against its size
/// before `ndarray-npy` reads (and allocates) the header.
fn check_preamble(name: &str, bytes: &[u8]) -> Result<()> {
    let (major, minor) = match bytes.get(6..8) {
        Some(v) => (v[0], v[1]),
        None => return Err(bad(name, "truncated before the format version")),
    };
    let (len_bytes, header_len) = match major {
        1 => (
            2,
            bytes
                .get(8..10)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize),
        ),
        2 | 3 => (
            4,
            bytes
                .get(8..12)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
        ),
        _ => {
            return Err(bad(
                name,
                format!("format version {major}.{minor} is not one btvol reads (1.0, 2.0, 3.0)"),
            ))
        }
    };
    let Some(header_len) = header_len else {
        return Err(bad(name, "truncated in the header length"));
    };
    let start = 8 + len_bytes;
    if header_len > bytes.len() - start.min(bytes.len()) {
        return Err(bad(
            name,
            format!(
                "header of {header_len} bytes declared, the file has {} bytes",
                bytes.len()
            ),
        ));
    }
    Ok(())
}

/// Largest `.npy` preamble + header read from an archive before its shape is known.
const MAX_NPY_HEADER: u64 = 1 << 20;

/// The data bytes an `.npy` header dict `header` declares: shape times item size.
/// None when its `descr` or `shape` cannot be read here (the decoder then reports it).
fn npy_bytes(header: &[u8]) -> Option<u64> {
    let text = std::str::from_utf8(header).ok()?;
    let value = |key: &str| {
        let i = text
            .find(&format!("'{key}'"))
            .or_else(|| text.find(&format!("\"{key}\"")))?;
        let rest = &text[i + key.len() + 2..];
        Some(rest[rest.find(':')? + 1..].trim_start())
    };
    let descr = value("descr")?;
    let q = descr.chars().next().filter(|c| *c == '\'' || *c == '"')?;
    let descr = &descr[1..1 + descr[1..].find(q)?];
    let digits = descr.trim_start_matches(|c: char| !c.is_ascii_digit());
    let item: u64 = digits.parse().ok()?;
    let shape = value("shape")?.strip_prefix('(')?;
    let shape = &shape[..shape.find(')')?];
    let mut n: u64 = 1;
    for d in shape.split(',').map(str::trim).filter(|d| !d.is_empty()) {
        n = n.checked_mul(d.parse().ok()?)?;
    }
    n.checked_mul(item)
}

/// Decodes the bytes of an `.npy` file; `name` names it in messages.
pub fn decode_npy(name: &str, bytes: &[u8]) -> Result<SampledVolume> {
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(bad(name, "not a .npy file (no \\x93NUMPY magic)"));
    }
    check_preamble(name, bytes)?;
    macro_rules! try_types {
        ($($t:ty),*) => {$(
            if let Some((v, dims)) = attempt::<$t>(name, bytes)? {
                return finish_volume(name, v, dims, [1.0; 3], [0.0; 3]);
            }
        )*};
    }
    try_types!(u8, i8, u16, i16, u32, i32, f32, f64);
    Err(unsupported(
        name,
        "array element type is not one of u1 i1 u2 i2 u4 i4 f4 f8",
    ))
}

/// Reads a `.npy` file.
pub fn read_npy(path: &Path) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_npy(&path.display().to_string(), &bytes)
}

/// Reads the array `array` (name without `.npy`), or the first array when None, from
/// an `.npz` archive (stored or deflated).
pub fn read_npz(path: &Path, array: Option<&str>) -> Result<SampledVolume> {
    let name = path.display().to_string();
    let bytes = read_file(path)?;
    decode_npz(&name, &bytes, array)
}

/// Decodes the bytes of an `.npz` archive; see [`read_npz`].
pub fn decode_npz(name: &str, bytes: &[u8], array: Option<&str>) -> Result<SampledVolume> {
    let mut zip = zip::ZipArchive::new(Cursor::new(bytes))
        .map_err(|e| bad(name, format!("not a valid .npz (zip) archive: {e}")))?;
    let entries: Vec<String> = zip.file_names().map(str::to_string).collect();
    let entry = match array {
        Some(a) => {
            let want = format!("{a}.npy");
            entries
                .iter()
                .find(|e| **e == want || **e == a)
                .cloned()
                .ok_or_else(|| {
                    bad(
                        name,
                        format!("no array '{a}' in the archive (it holds {entries:?})"),
                    )
                })?
        }
        None => {
            // The first array in archive order.
            let mut first = None;
            for i in 0..zip.len() {
                let f = zip
                    .by_index_raw(i)
                    .map_err(|e| bad(name, format!("bad archive entry {i}: {e}")))?;
                if f.name().ends_with(".npy") {
                    first = Some(f.name().to_string());
                    break;
                }
            }
            first.ok_or_else(|| bad(name, "the archive holds no .npy array"))?
        }
    };
    let ename = format!("{name}[{entry}]");
    let mut f = zip
        .by_name(&entry)
        .map_err(|e| bad(&ename, format!("cannot open archive entry: {e}")))?;
    let size = f.size();
    let most = f
        .compressed_size()
        .min(bytes.len() as u64)
        .saturating_mul(MAX_DEFLATE_RATIO)
        .saturating_add(4096);
    if size > most {
        return Err(bad(
            &ename,
            format!("declares {size} bytes, more than its compressed data can hold"),
        ));
    }
    // The preamble and header first; then only the bytes its shape needs.
    let mut buf = Vec::new();
    let mut fill = |buf: &mut Vec<u8>, upto: u64| -> Result<()> {
        let more = upto.min(size).saturating_sub(buf.len() as u64);
        (&mut f)
            .take(more)
            .read_to_end(buf)
            .map(drop)
            .map_err(|e| bad(&ename, format!("corrupt archive entry: {e}")))
    };
    fill(&mut buf, 12)?;
    let header = match buf.get(6) {
        Some(1) => buf
            .get(8..10)
            .map(|b| (10, 10 + u16::from_le_bytes([b[0], b[1]]) as u64)),
        _ => buf
            .get(8..12)
            .map(|b| (12, 12 + u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)),
    };
    if let Some((start, end)) = header.filter(|&(_, end)| end <= MAX_NPY_HEADER) {
        fill(&mut buf, end)?;
        if let Some(need) = buf
            .get(start..)
            .and_then(npy_bytes)
            .and_then(|d| d.checked_add(end))
        {
            if size > need {
                return Err(bad(
                    &ename,
                    format!(
                        "compressed data inflates beyond the {need} bytes its header declares \
                         ({size} bytes in the archive)"
                    ),
                ));
            }
        }
    }
    fill(&mut buf, size)?;
    if (buf.len() as u64) < size {
        return Err(bad(
            &ename,
            format!("entry ends after {} of {size} bytes", buf.len()),
        ));
    }
    decode_npy(&ename, &buf)
}

fn typed<T: WritableElement>(volume: &SampledVolume, f: impl Fn(f32) -> T) -> Array3<T> {
    volume.data().mapv(f)
}

/// Writes the volume as a C-order `[z][y][x]` `.npy` array of `dtype` (little
/// endian), atomically. Integer types round to nearest and fail on samples out of
/// range.
pub fn write_npy(path: &Path, volume: &SampledVolume, dtype: DType) -> Result<()> {
    // Checks every sample fits the type before anything is written.
    encode_samples(volume, dtype, Endian::Little)?;
    macro_rules! go {
        ($t:ty) => {{
            let a = typed(volume, |v| v.round() as $t);
            write_atomic(path, |w: &mut dyn Write| {
                a.write_npy(w)
                    .map_err(|e| io_err(path, std::io::Error::other(e)))
            })
        }};
    }
    match dtype {
        DType::U8 => go!(u8),
        DType::I8 => go!(i8),
        DType::U16 => go!(u16),
        DType::I16 => go!(i16),
        DType::U32 => go!(u32),
        DType::I32 => go!(i32),
        DType::F32 => {
            let a = typed(volume, |v| v);
            write_atomic(path, |w: &mut dyn Write| {
                a.write_npy(w)
                    .map_err(|e| io_err(path, std::io::Error::other(e)))
            })
        }
        DType::F64 => {
            let a = typed(volume, f64::from);
            write_atomic(path, |w: &mut dyn Write| {
                a.write_npy(w)
                    .map_err(|e| io_err(path, std::io::Error::other(e)))
            })
        }
    }
}
