//! Headerless raw volumes: samples x fastest, the layout given by a [`RawSpec`].

use std::io::Write;
use std::path::Path;

use super::{
    bad, byte_count, decode_samples, encode_samples, finish_volume, io_err, open_regular,
    read_opened, sample_count, write_atomic, DType, Endian, Span,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// Layout of a raw file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawSpec {
    /// Samples per axis `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// Sample type.
    pub dtype: DType,
    /// Byte order.
    pub endian: Endian,
    /// World size of a voxel per axis.
    pub spacing: [f64; 3],
    /// World position of sample (0, 0, 0).
    pub origin: [f64; 3],
    /// Bytes before the first sample.
    pub header_skip: u64,
}

impl Default for RawSpec {
    fn default() -> Self {
        Self {
            dims: [1, 1, 1],
            dtype: DType::U8,
            endian: Endian::Little,
            spacing: [1.0; 3],
            origin: [0.0; 3],
            header_skip: 0,
        }
    }
}

impl RawSpec {
    /// The spec that reads back what [`write_raw`] writes for `volume`.
    #[must_use]
    pub fn for_volume(volume: &SampledVolume, dtype: DType, endian: Endian) -> Self {
        let t = volume.transform();
        Self {
            dims: volume.dims(),
            dtype,
            endian,
            spacing: t.spacing,
            origin: t.origin,
            header_skip: 0,
        }
    }
}

/// Reads a raw file. The file must hold exactly `header_skip` bytes plus the samples.
pub fn read_raw(path: &Path, spec: &RawSpec) -> Result<SampledVolume> {
    let name = path.display().to_string();
    let n = sample_count(&name, spec.dims)?;
    let need = byte_count(&name, n, spec.dtype)?;
    let (file, len) = open_regular(path)?;
    let total = spec.header_skip.checked_add(need as u64);
    if total != Some(len) {
        return Err(bad(
            &name,
            format!(
                "a raw volume of {:?} {} samples after {} header bytes needs {} bytes, the \
                 file has {len}",
                spec.dims,
                spec.dtype.name(),
                spec.header_skip,
                total.map_or("too many".to_string(), |t| t.to_string())
            ),
        ));
    }
    let bytes = read_opened(path, file, len, Span::All)?;
    let Some(data) = usize::try_from(spec.header_skip)
        .ok()
        .and_then(|s| bytes.get(s..))
        .filter(|d| d.len() >= need)
    else {
        return Err(bad(&name, "file changed while it was read"));
    };
    let values = decode_samples(&name, data, n, spec.dtype, spec.endian)?;
    finish_volume(&name, values, spec.dims, spec.spacing, spec.origin)
}

/// Writes the samples (x fastest) as `dtype` in byte order `endian`, atomically, and
/// returns the spec that reads them back.
pub fn write_raw(
    path: &Path,
    volume: &SampledVolume,
    dtype: DType,
    endian: Endian,
) -> Result<RawSpec> {
    let bytes = encode_samples(volume, dtype, endian)?;
    write_atomic(path, |w: &mut dyn Write| {
        w.write_all(&bytes).map_err(|e| io_err(path, e))
    })?;
    Ok(RawSpec::for_volume(volume, dtype, endian))
}
