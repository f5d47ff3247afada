//! InVesalius 3 projects (`.inv3`): a gzip-compressed tar holding `main.plist` and
//! the volume it names (`matrix.dat`: raw samples in z-y-x order, x fastest, little
//! endian as numpy writes them on x86). `main.plist` gives the matrix's `dtype`
//! (numpy name: `int16`, `uint8`, `uint16`, `int8`, `int32`, `uint32`, `float32`,
//! `float64`), its `shape` `[nz, ny, nx]` and the `spacing` `[sx, sy, sz]`. The
//! project carries no origin: 0. Masks and surfaces in the project are skipped.

use std::io::{Cursor, Read};
use std::path::Path;

use flate2::read::MultiGzDecoder;

use super::{
    bad, byte_count, decode_samples, finish_volume, read_file, sample_count, unsupported, DType,
    Endian, MAX_DEFLATE_RATIO,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// Largest `main.plist` read.
const MAX_PLIST: u64 = 1 << 20;

/// The file-name part of a tar entry path.
fn base_name(p: &str) -> &str {
    p.rsplit('/').next().unwrap_or(p)
}

/// Reads the entry whose base name is `want` from the gzip tar in `bytes`, at most
/// `limit` bytes long (None: any size a deflate stream of this length can hold).
fn read_entry(name: &str, bytes: &[u8], want: &str, limit: Option<u64>) -> Result<Vec<u8>> {
    let most = (bytes.len() as u64)
        .saturating_mul(MAX_DEFLATE_RATIO)
        .saturating_add(4096);
    let limit = limit.unwrap_or(most).min(most);
    let mut ar = tar::Archive::new(MultiGzDecoder::new(bytes));
    let entries = ar
        .entries()
        .map_err(|e| bad(name, format!("not a gzip tar archive: {e}")))?;
    for entry in entries {
        let mut entry = entry.map_err(|e| bad(name, format!("corrupt archive: {e}")))?;
        let path = entry
            .path()
            .map_err(|e| bad(name, format!("corrupt archive entry name: {e}")))?
            .to_string_lossy()
            .into_owned();
        if base_name(&path) != want {
            continue;
        }
        let size = entry.size();
        if size > limit {
            return Err(bad(
                name,
                format!(
                    "archive entry '{path}' declares {size} bytes, more than the {limit} allowed"
                ),
            ));
        }
        let mut out = Vec::new();
        (&mut entry)
            .take(size)
            .read_to_end(&mut out)
            .map_err(|e| bad(name, format!("corrupt archive entry '{path}': {e}")))?;
        if (out.len() as u64) < size {
            return Err(bad(
                name,
                format!(
                    "archive entry '{path}' ends after {} of {size} bytes",
                    out.len()
                ),
            ));
        }
        return Ok(out);
    }
    Err(bad(name, format!("the archive holds no '{want}'")))
}

fn dtype_of(name: &str, t: &str) -> Result<DType> {
    Ok(match t {
        "uint8" => DType::U8,
        "int8" => DType::I8,
        "uint16" => DType::U16,
        "int16" => DType::I16,
        "uint32" => DType::U32,
        "int32" => DType::I32,
        "float32" => DType::F32,
        "float64" => DType::F64,
        t => {
            return Err(unsupported(
                name,
                format!("matrix dtype '{t}' is not supported"),
            ))
        }
    })
}

fn as_f64(v: &plist::Value) -> Option<f64> {
    v.as_real()
        .or_else(|| v.as_signed_integer().map(|i| i as f64))
}

/// Reads an `.inv3` file.
pub fn read_inv3(path: &Path) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_inv3(&path.display().to_string(), &bytes)
}

/// Decodes the bytes of an `.inv3` file; `name` names it in messages.
pub fn decode_inv3(name: &str, bytes: &[u8]) -> Result<SampledVolume> {
    let plist_bytes = read_entry(name, bytes, "main.plist", Some(MAX_PLIST))?;
    let root = plist::Value::from_reader(Cursor::new(&plist_bytes))
        .map_err(|e| bad(name, format!("main.plist: {e}")))?;
    let dict = root
        .as_dictionary()
        .ok_or_else(|| bad(name, "main.plist is not a dictionary"))?;
    let matrix = dict
        .get("matrix")
        .and_then(plist::Value::as_dictionary)
        .ok_or_else(|| bad(name, "main.plist has no 'matrix' dictionary"))?;
    let dtype = dtype_of(
        name,
        matrix
            .get("dtype")
            .and_then(plist::Value::as_string)
            .ok_or_else(|| bad(name, "main.plist: matrix has no 'dtype'"))?,
    )?;
    let file = matrix
        .get("filename")
        .and_then(plist::Value::as_string)
        .unwrap_or("matrix.dat")
        .to_string();
    let shape: Vec<usize> = matrix
        .get("shape")
        .and_then(plist::Value::as_array)
        .ok_or_else(|| bad(name, "main.plist: matrix has no 'shape'"))?
        .iter()
        .map(|v| {
            v.as_unsigned_integer()
                .and_then(|u| usize::try_from(u).ok())
        })
        .collect::<Option<Vec<usize>>>()
        .ok_or_else(|| bad(name, "main.plist: matrix 'shape' holds a non-count"))?;
    let [nz, ny, nx] = shape[..] else {
        return Err(unsupported(
            name,
            format!("matrix shape {shape:?} is not 3-D [nz, ny, nx]"),
        ));
    };
    let dims = [nx, ny, nz];
    let spacing: Vec<f64> = dict
        .get("spacing")
        .and_then(plist::Value::as_array)
        .ok_or_else(|| bad(name, "main.plist has no 'spacing'"))?
        .iter()
        .map(as_f64)
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| bad(name, "main.plist: 'spacing' holds a non-number"))?;
    let [sx, sy, sz] = spacing[..] else {
        return Err(bad(
            name,
            format!("spacing {spacing:?} does not have 3 values"),
        ));
    };
    let n = sample_count(name, dims)?;
    let need = byte_count(name, n, dtype)?;
    let data = read_entry(name, bytes, base_name(&file), Some(need as u64))?;
    if data.len() != need {
        return Err(bad(
            name,
            format!(
                "'{file}' has {} bytes, a {dims:?} {} matrix needs {need}",
                data.len(),
                dtype.name()
            ),
        ));
    }
    let values = decode_samples(name, &data, n, dtype, Endian::Little)?;
    finish_volume(name, values, dims, [sx, sy, sz], [0.0; 3])
}
