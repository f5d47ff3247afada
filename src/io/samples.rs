//! Samples for the readers and writers: size checks before allocating, bounded
//! inflation, raw and ASCII decoding, encoding, header field parsing, and building the
//! placed volume every reader returns.

use std::io::Read;

use crate::btvolume::{WorldTransform, MAX_COORD, MIN_SPACING};
use crate::error::{
    check_memory, checked_product, try_with_capacity, try_zeroed, Error, Result, MAX_LATTICE_VALUES,
};
use crate::volume::SampledVolume;

use super::*;

/// Largest expansion of a deflate stream (zlib, gzip): 1032 output bytes per input
/// byte, plus a little slack for headers.
pub(crate) const MAX_DEFLATE_RATIO: u64 = 1032;

/// Sample count of `dims`, checked against btvol's limit.
pub(crate) fn sample_count(name: &str, dims: [usize; 3]) -> Result<usize> {
    if dims.contains(&0) {
        return Err(bad(name, format!("dimensions {dims:?} must all be >= 1")));
    }
    checked_product(&dims, MAX_LATTICE_VALUES, "volume")
        .map_err(|e| Error::TooLarge(escape(&format!("{name}: {e}"))))
}

/// Bytes of `n` samples of `dtype`, checked for overflow.
pub(crate) fn byte_count(name: &str, n: usize, dtype: DType) -> Result<usize> {
    n.checked_mul(dtype.size()).ok_or_else(|| {
        Error::TooLarge(escape(&format!(
            "{name}: {n} samples overflow the byte count"
        )))
    })
}

/// Decompresses exactly `expected` bytes from `decoder` (fed by `compressed_len`
/// bytes), failing before any buffer is made when no deflate stream of that length
/// can hold so much, when the data ends early and when it inflates beyond
/// `expected` (a bomb). Nothing past `expected` is kept.
pub(crate) fn inflate_bounded(
    name: &str,
    decoder: impl Read,
    compressed_len: usize,
    expected: usize,
) -> Result<Vec<u8>> {
    let most = (compressed_len as u64)
        .saturating_mul(MAX_DEFLATE_RATIO)
        .saturating_add(4096);
    if expected as u64 > most {
        return Err(bad(
            name,
            format!(
                "declares {expected} bytes of data but {compressed_len} compressed bytes \
                 can expand to at most {most}"
            ),
        ));
    }
    check_memory(expected, &escape(&format!("{name}: decompressing")))?;
    let corrupt = |e: std::io::Error| bad(name, format!("corrupt compressed data: {e}"));
    // Exactly what the header declares (already bounded by the deflate ratio and the
    // memory limit): growing by doubling would hold up to 3 times as much.
    let mut out = try_with_capacity(expected, &escape(&format!("{name}: decompressing")))?;
    let mut decoder = decoder;
    (&mut decoder)
        .take(expected as u64)
        .read_to_end(&mut out)
        .map_err(corrupt)?;
    if out.len() < expected {
        return Err(bad(
            name,
            format!(
                "compressed data ends after {} of the {expected} bytes declared",
                out.len()
            ),
        ));
    }
    // The stream must end here; reading to its end also verifies its checksum.
    let mut one = [0u8; 1];
    loop {
        match decoder.read(&mut one) {
            Ok(0) => return Ok(out),
            Ok(_) => {
                return Err(bad(
                    name,
                    format!(
                        "compressed data inflates beyond the {expected} bytes its header \
                         declares"
                    ),
                ))
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(corrupt(e)),
        }
    }
}

/// Fails when `n` samples (f32, then the volume made of them) exceed the memory limit.
pub(crate) fn check_samples_memory(name: &str, n: usize) -> Result<()> {
    check_memory(
        n.saturating_mul(8),
        &escape(&format!("{name}: {n} samples")),
    )
}

/// Decodes `n` samples from the start of `bytes` (which must hold them) to f32,
/// after checking them against the memory limit; in parallel, by blocks of samples.
pub(crate) fn decode_samples(
    name: &str,
    bytes: &[u8],
    n: usize,
    dtype: DType,
    endian: Endian,
) -> Result<Vec<f32>> {
    use rayon::prelude::*;
    const BLOCK: usize = 1 << 16;
    check_samples_memory(name, n)?;
    let mut out = try_zeroed(n, "the samples")?;
    let w = dtype.size();
    out.par_chunks_mut(BLOCK)
        .zip(bytes[..n * w].par_chunks(BLOCK * w))
        .for_each(|(o, b)| decode_raw(b, dtype, endian, o));
    Ok(out)
}

/// Decodes the samples of `bytes` (`out.len()` of them) into `out`.
fn decode_raw(bytes: &[u8], dtype: DType, endian: Endian, out: &mut [f32]) {
    macro_rules! conv {
        ($t:ty, $w:expr) => {{
            for (o, c) in out.iter_mut().zip(bytes.chunks_exact($w)) {
                let a: [u8; $w] = c.try_into().unwrap_or([0; $w]);
                *o = match endian {
                    Endian::Little => <$t>::from_le_bytes(a),
                    Endian::Big => <$t>::from_be_bytes(a),
                } as f32;
            }
        }};
    }
    match dtype {
        DType::U8 => out.iter_mut().zip(bytes).for_each(|(o, &v)| *o = v as f32),
        DType::I8 => out
            .iter_mut()
            .zip(bytes)
            .for_each(|(o, &v)| *o = v as i8 as f32),
        DType::U16 => conv!(u16, 2),
        DType::I16 => conv!(i16, 2),
        DType::U32 => conv!(u32, 4),
        DType::I32 => conv!(i32, 4),
        DType::F32 => conv!(f32, 4),
        DType::F64 => conv!(f64, 8),
    }
}

/// Parses exactly `n` whitespace-separated numbers from `text` (ASCII encodings).
pub(crate) fn parse_ascii_samples(name: &str, text: &[u8], n: usize) -> Result<Vec<f32>> {
    // Every number takes at least one character and one separator.
    if n > text.len() / 2 + 1 {
        return Err(bad(
            name,
            format!(
                "declares {n} text samples but only {} bytes of text follow",
                text.len()
            ),
        ));
    }
    check_samples_memory(name, n)?;
    let mut out = Vec::with_capacity(n);
    for tok in text
        .split(|b| b.is_ascii_whitespace() || *b == b',')
        .filter(|t| !t.is_empty())
    {
        if out.len() == n {
            return Err(bad(
                name,
                format!("more than the {n} text samples declared"),
            ));
        }
        out.push(parse_f64_token(name, tok)? as f32);
    }
    if out.len() < n {
        return Err(bad(
            name,
            format!(
                "text data ends after {} of the {n} samples declared",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// Parses one number token.
pub(crate) fn parse_f64_token(name: &str, tok: &[u8]) -> Result<f64> {
    std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .ok_or_else(|| {
            bad(
                name,
                format!("'{}' is not a number", String::from_utf8_lossy(tok)),
            )
        })
}

/// Builds the volume from x-fastest samples in the file's index order, where index
/// `i` lies at `origin + sum_a i[a] * steps[a]` in world space (`steps[a]`: the world
/// step along index axis `a`, from the header field `what`): flipped and permuted axes
/// are reordered so that every voxel keeps its world position; rotated grids get a
/// direction matrix (see [`place::place`]).
pub(crate) fn finish_placed_volume(
    name: &str,
    what: &str,
    values: Vec<f32>,
    dims: [usize; 3],
    steps: [[f64; 3]; 3],
    origin: [f64; 3],
) -> Result<SampledVolume> {
    let p = place::place(name, what, values, dims, steps, origin)?;
    let transform = WorldTransform {
        origin: p.origin,
        spacing: p.spacing,
        direction: p.direction,
    };
    finish_transformed(name, p.values, p.dims, transform)
}

/// Fails naming `field` unless every spacing lies in `MIN_SPACING..=MAX_COORD` (the
/// range [`WorldTransform::validate`] allows; NaN and infinities are outside it).
pub(crate) fn check_spacing(name: &str, field: &str, spacing: [f64; 3]) -> Result<()> {
    match spacing
        .iter()
        .enumerate()
        .find(|(_, s)| !(MIN_SPACING..=MAX_COORD).contains(*s))
    {
        Some((a, s)) => Err(bad(
            name,
            format!("{field} {s} (axis {a}) is not a positive spacing"),
        )),
        None => Ok(()),
    }
}

/// The steps of an axis-aligned grid with `spacing`.
pub(crate) fn axis_steps(spacing: [f64; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|a| std::array::from_fn(|k| if a == k { spacing[a] } else { 0.0 }))
}

/// Builds the volume from x-fastest samples, with errors that name the file.
pub(crate) fn finish_volume(
    name: &str,
    values: Vec<f32>,
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
) -> Result<SampledVolume> {
    finish_transformed(
        name,
        values,
        dims,
        WorldTransform::axis_aligned(origin, spacing),
    )
}

/// The index of the first sample that is not finite, found in parallel.
fn first_non_finite(values: &[f32]) -> Option<usize> {
    use rayon::prelude::*;
    const BLOCK: usize = 1 << 16;
    values
        .par_chunks(BLOCK)
        .enumerate()
        .find_first(|(_, c)| c.iter().any(|v| !v.is_finite()))
        .and_then(|(k, c)| Some(k * BLOCK + c.iter().position(|v| !v.is_finite())?))
}

/// [`finish_volume`] with any transform.
fn finish_transformed(
    name: &str,
    values: Vec<f32>,
    dims: [usize; 3],
    transform: WorldTransform,
) -> Result<SampledVolume> {
    if let Some(i) = first_non_finite(&values) {
        let x = i % dims[0];
        let y = (i / dims[0]) % dims[1];
        let z = i / (dims[0] * dims[1]);
        return Err(bad(
            name,
            format!(
                "sample at voxel ({x}, {y}, {z}) is {} (samples must be finite)",
                values[i]
            ),
        ));
    }
    transform.validate().map_err(|e| bad(name, e))?;
    let arr = ndarray::Array3::from_shape_vec((dims[2], dims[1], dims[0]), values)
        .map_err(|e| bad(name, e))?;
    // The samples move in: no second f32 copy at the peak of a load.
    SampledVolume::from_f32_array(arr, transform).map_err(|e| bad(name, e))
}

/// Encodes the volume's samples (x fastest) as `dtype`; integer types round to
/// nearest and fail on samples out of range.
pub(crate) fn encode_samples(
    volume: &SampledVolume,
    dtype: DType,
    endian: Endian,
) -> Result<Vec<u8>> {
    let data = volume.data();
    let mut out = Vec::with_capacity(data.len() * dtype.size());
    let range = dtype.int_range();
    for (i, &v) in data.iter().enumerate() {
        let r = v as f64;
        if let Some((lo, hi)) = range {
            let q = r.round();
            if !(lo..=hi).contains(&q) {
                let [nx, ny, _] = volume.dims();
                return Err(Error::InvalidArgument(format!(
                    "sample {v} at voxel ({}, {}, {}) does not fit {}",
                    i % nx,
                    (i / nx) % ny,
                    i / (nx * ny),
                    dtype.name()
                )));
            }
        }
        macro_rules! put {
            ($x:expr) => {
                match endian {
                    Endian::Little => out.extend_from_slice(&$x.to_le_bytes()),
                    Endian::Big => out.extend_from_slice(&$x.to_be_bytes()),
                }
            };
        }
        let q = r.round();
        match dtype {
            DType::U8 => out.push(q as u8),
            DType::I8 => out.push(q as i8 as u8),
            DType::U16 => put!(q as u16),
            DType::I16 => put!(q as i16),
            DType::U32 => put!(q as u32),
            DType::I32 => put!(q as i32),
            DType::F32 => put!(v),
            DType::F64 => put!(r),
        }
    }
    Ok(out)
}

/// Splits `key<sep>value` header lines of text formats: returns (key, value), both
/// trimmed, or None when `sep` is absent.
pub(crate) fn split_field<'a>(line: &'a str, sep: &str) -> Option<(&'a str, &'a str)> {
    let i = line.find(sep)?;
    Some((line[..i].trim(), line[i + sep.len()..].trim()))
}

/// Parses whitespace-separated numbers of a header field.
pub(crate) fn parse_numbers<T: std::str::FromStr>(
    name: &str,
    field: &str,
    v: &str,
) -> Result<Vec<T>> {
    v.split_whitespace()
        .map(|t| {
            t.parse::<T>().map_err(|_| {
                bad(
                    name,
                    format!("field '{field}': '{t}' is not a valid number"),
                )
            })
        })
        .collect()
}

/// Parses exactly three numbers of a header field.
pub(crate) fn parse_three<T: std::str::FromStr + Copy>(
    name: &str,
    field: &str,
    v: &str,
) -> Result<[T; 3]> {
    let n = parse_numbers::<T>(name, field, v)?;
    match n[..] {
        [a, b, c] => Ok([a, b, c]),
        _ => Err(bad(
            name,
            format!("field '{field}' needs 3 values, got {} ('{v}')", n.len()),
        )),
    }
}

/// The raw samples of `dims` and `dtype` in `data` after skipping `skip` bytes, the value
/// of the header field `field` (-1: the samples end the data, as NRRD's `byte skip` and
/// MetaImage's `HeaderSize` say).
pub(crate) fn raw_samples(
    name: &str,
    data: &[u8],
    (field, skip): (&str, i64),
    dims: [usize; 3],
    dtype: DType,
    endian: Endian,
) -> Result<Vec<f32>> {
    let n = sample_count(name, dims)?;
    let need = byte_count(name, n, dtype)?;
    let start = if skip == -1 {
        data.len().checked_sub(need)
    } else {
        usize::try_from(skip)
            .ok()
            .filter(|&s| s.checked_add(need).is_some_and(|e| e <= data.len()))
    };
    let Some(start) = start else {
        return Err(bad(
            name,
            format!(
                "{dims:?} {} samples need {need} data bytes ({field} {skip}), only {} are there",
                dtype.name(),
                data.len()
            ),
        ));
    };
    decode_samples(name, &data[start..], n, dtype, endian)
}
