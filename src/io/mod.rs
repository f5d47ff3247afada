//! The file layer: the `.btv` format for BT Volumes, readers of common volume formats
//! into a [`SampledVolume`], and writers for some of them.
//!
//! | format | read | write | module |
//! | --- | --- | --- | --- |
//! | `.btv` (BT Volume) | [`load_btv`] | [`save_btv`] | [`btv`] |
//! | raw (`.raw`, any name with a [`RawSpec`]) | yes | yes | [`raw`] |
//! | NRRD (`.nrrd` attached, `.nhdr` detached; raw, gzip, ascii) | yes | yes | [`nrrd`] |
//! | MetaImage (`.mha` attached, `.mhd` detached; zlib) | yes | yes | [`metaimage`] |
//! | NIfTI-1 (`.nii`, `.nii.gz`) | yes | no | [`nifti`] |
//! | NumPy (`.npy`, `.npz`) | yes | `.npy` | [`npy`] |
//! | OpenDX regular grid (`.dx`, ASCII) | yes | no | [`dx`] |
//! | InVesalius project (`.inv3`) | yes | no | [`inv3`] |
//! | VTK legacy structured points (`.vtk`) | yes | no | [`vtk`] |
//! | VTK XML image data (`.vti`: ascii, base64, appended raw or base64, zlib) | yes | yes | [`vti`] |
//! | DICOM series (a directory, or a `.dcm` file of the series) | yes | no | `dicom` |
//!
//! Triangle meshes (isosurfaces from [`crate::mesh`]) are written as `.ply`, `.obj`,
//! `.stl` or `.vtp` by [`write_mesh`] ([`mesh_files`]), oriented as VTK's contour
//! filters orient them.
//!
//! Every reader returns samples x fastest (`[[z, y, x]]`) with spacing and origin
//! filled in, placed where the file puts them ([`finish_placed_volume`]): axes the file
//! flips or permutes against the world axes are reordered so that every voxel keeps
//! its world position; grids rotated against the world axes keep their sample order
//! and get a direction matrix (`WorldTransform::direction`); sheared grids are refused.
//!
//! Readers never panic and never allocate more than the file justifies: declared
//! sizes are checked against the file's length (or, for compressed data, against the
//! most a deflate stream of that length can expand to) before any buffer for them is
//! made, and compressed data is decompressed into buffers that grow only as data
//! arrives and fail once it inflates beyond what the header declares. Files are
//! opened only when regular ([`read_file`]: no FIFOs, devices, directories), and a
//! detached data file must lie in its header's directory unless
//! [`ReadOptions::allow_outside_dir`] (SECURITY.md, "Hostile files and paths"). Malformed files give [`Error::Format`] (or [`Error::TooLarge`] for sizes
//! beyond btvol's limits, [`Error::Unsupported`] for valid features btvol does not
//! read), with a message naming the file and the problem.
//!
//! Writers are atomic ([`write_atomic`]): they write a temporary file in the target's
//! directory, fsync it and rename it over the target, so a failed write leaves an
//! existing file intact; a symbolic link's target is replaced, a non-regular target
//! refused.
//! A detached header and its data file are both written and fsynced before either is
//! renamed (data first), so a failed write leaves the old pair as it was.

use std::path::Path;

use crate::error::{Error, Result};
use crate::volume::SampledVolume;

pub mod btv;
pub mod btv_samples;
mod dicom;
pub mod dx;
mod files;
pub mod inv3;
pub mod mesh_files;
pub mod metaimage;
pub mod nifti;
pub mod npy;
pub mod nrrd;
mod place;
pub mod raw;
mod samples;
pub mod vti;
pub mod vtk;

pub use btv::{decode, encode, load_btv, save_btv, BtvMeta, CullWindow, SaveOptions};
pub use btv_samples::{encode_btv_samples, save_btv_samples, Recipe};
pub(crate) use files::*;
pub use files::{is_btv_file, read_file, write_atomic};
pub use mesh_files::{write_mesh, MeshFormat, MESH_EXTENSIONS};
pub use raw::RawSpec;
pub(crate) use samples::*;

/// Scalar sample types of volume files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum DType {
    /// Unsigned 8-bit integer.
    U8,
    /// Signed 8-bit integer.
    I8,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 16-bit integer.
    I16,
    /// Unsigned 32-bit integer.
    U32,
    /// Signed 32-bit integer.
    I32,
    /// 32-bit IEEE float.
    #[default]
    F32,
    /// 64-bit IEEE float.
    F64,
}

impl DType {
    /// Bytes per sample.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::F64 => 8,
        }
    }

    /// Short name (`u8`, `i16`, `f32`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::I8 => "i8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::U32 => "u32",
            DType::I32 => "i32",
            DType::F32 => "f32",
            DType::F64 => "f64",
        }
    }

    /// True for the integer types.
    #[must_use]
    pub fn is_integer(self) -> bool {
        !matches!(self, DType::F32 | DType::F64)
    }

    /// Smallest and largest value of an integer type (None for floats).
    fn int_range(self) -> Option<(f64, f64)> {
        Some(match self {
            DType::U8 => (0.0, u8::MAX as f64),
            DType::I8 => (i8::MIN as f64, i8::MAX as f64),
            DType::U16 => (0.0, u16::MAX as f64),
            DType::I16 => (i16::MIN as f64, i16::MAX as f64),
            DType::U32 => (0.0, u32::MAX as f64),
            DType::I32 => (i32::MIN as f64, i32::MAX as f64),
            DType::F32 | DType::F64 => return None,
        })
    }
}

/// Byte order of multi-byte samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Endian {
    /// Least significant byte first (x86, ARM).
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

/// Options of [`read_volume`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadOptions {
    /// Layout of a headerless raw file. When set, the file is read as raw whatever
    /// its extension; a `.raw` file needs it.
    pub raw: Option<RawSpec>,
    /// Name of the array to read: from a `.npz` file (without `.npy`; the first
    /// array when None), or the point array of a `.vti` file (its active scalars, else
    /// its first one-component point array, when None).
    pub npz_array: Option<String>,
    /// Let a detached header (`.nhdr`, `.mhd`) name a data file outside its own
    /// directory (an absolute path, `..`, a symbolic link leading out). Off by default:
    /// a hostile header could otherwise make btvol read any file.
    pub allow_outside_dir: bool,
}

/// Options of [`write_volume`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Sample type written; integer types round to nearest and fail on samples out
    /// of their range.
    pub dtype: DType,
    /// Byte order (raw, NRRD, MetaImage; `.npy` always writes little endian).
    pub endian: Endian,
    /// Compress the data: gzip for NRRD, zlib for MetaImage and `.vti`. Raw and
    /// `.npy` files are never compressed.
    pub compress: bool,
}

/// The file formats [`read_volume`] and [`write_volume`] know.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Headerless samples.
    Raw,
    /// NRRD with attached (`.nrrd`) or detached (`.nhdr`) data.
    Nrrd,
    /// MetaImage with attached (`.mha`) or detached (`.mhd`) data.
    MetaImage,
    /// NIfTI-1 (`.nii`, `.nii.gz`).
    Nifti,
    /// NumPy `.npy`.
    Npy,
    /// NumPy `.npz` archive.
    Npz,
    /// OpenDX regular grid.
    Dx,
    /// InVesalius 3 project.
    Inv3,
    /// VTK legacy structured points (`.vtk`).
    Vtk,
    /// VTK XML image data.
    Vti,
    /// A DICOM series: a directory, or one file of the series (`.dcm`, or any name
    /// whose contents start like DICOM).
    Dicom,
}

impl Format {
    /// The format a file name's extension names (case-insensitive).
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Format> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        let ext = |e: &str| name.ends_with(e);
        Some(if ext(".nii.gz") || ext(".nii") {
            Format::Nifti
        } else if ext(".nrrd") || ext(".nhdr") {
            Format::Nrrd
        } else if ext(".mha") || ext(".mhd") {
            Format::MetaImage
        } else if ext(".npy") {
            Format::Npy
        } else if ext(".npz") {
            Format::Npz
        } else if ext(".dx") {
            Format::Dx
        } else if ext(".inv3") {
            Format::Inv3
        } else if ext(".vtk") {
            Format::Vtk
        } else if ext(".vti") {
            Format::Vti
        } else if ext(".dcm") || ext(".dicom") {
            Format::Dicom
        } else if ext(".raw") {
            Format::Raw
        } else {
            return None;
        })
    }
}

/// Reads a volume, choosing the reader by the file's extension (see the module
/// table). With [`ReadOptions::raw`] set the file is read as raw whatever its name.
pub fn read_volume(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<SampledVolume> {
    let path = path.as_ref();
    if let Some(spec) = &opts.raw {
        return raw::read_raw(path, spec);
    }
    // A directory is a DICOM series, unless its name says it is another format's file.
    if path.is_dir() && matches!(Format::from_path(path), None | Some(Format::Dicom)) {
        return dicom::read_dicom(path, opts);
    }
    match Format::from_path(path) {
        Some(Format::Raw) => Err(Error::InvalidArgument(format!(
            "{}: a raw file needs a RawSpec (ReadOptions::raw) giving its layout",
            path.display()
        ))),
        Some(Format::Nrrd) => nrrd::read_nrrd(path, opts),
        Some(Format::MetaImage) => metaimage::read_metaimage(path, opts),
        Some(Format::Nifti) => nifti::read_nifti(path),
        Some(Format::Npy) => npy::read_npy(path),
        Some(Format::Npz) => npy::read_npz(path, opts.npz_array.as_deref()),
        Some(Format::Dx) => dx::read_dx(path),
        Some(Format::Inv3) => inv3::read_inv3(path),
        Some(Format::Vtk) => vtk::read_vtk(path),
        Some(Format::Vti) => vti::read_vti(path, opts.npz_array.as_deref()),
        Some(Format::Dicom) => dicom::read_dicom(path, opts),
        None if dicom::is_dicom_file(path) => dicom::read_dicom(path, opts),
        None => Err(Error::Unsupported(format!(
            "{}: unknown volume file extension (known: .raw .nrrd .nhdr .mha .mhd .nii \
             .nii.gz .npy .npz .dx .inv3 .vtk .vti .dcm, a DICOM file or a directory of \
             DICOM files)",
            path.display()
        ))),
    }
}

/// Writes a volume, choosing the writer by the file's extension: `.raw` (samples
/// only), `.nrrd` / `.nhdr` (NRRD; `.nhdr` writes its data beside it), `.mha` /
/// `.mhd` (MetaImage; `.mhd` writes its data beside it), `.npy`, `.vti` (VTK XML
/// image data, appended raw; zlib with [`WriteOptions::compress`]).
pub fn write_volume(
    path: impl AsRef<Path>,
    volume: &SampledVolume,
    opts: &WriteOptions,
) -> Result<()> {
    let path = path.as_ref();
    match Format::from_path(path) {
        Some(Format::Raw) => raw::write_raw(path, volume, opts.dtype, opts.endian).map(|_| ()),
        Some(Format::Nrrd) => nrrd::write_nrrd(path, volume, opts),
        Some(Format::MetaImage) => metaimage::write_metaimage(path, volume, opts),
        Some(Format::Npy) => npy::write_npy(path, volume, opts.dtype),
        Some(Format::Vti) => vti::write_vti(path, volume, opts),
        _ => Err(Error::Unsupported(format!(
            "{}: no writer for this extension (known: .raw .nrrd .nhdr .mha .mhd .npy .vti)",
            path.display()
        ))),
    }
}

// The helpers shared by the readers and writers live in `files` (file access, atomic
// writes) and `samples` (sizes, decoding, placing); re-exported here for the readers.

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WorldTransform;
    use std::io::Write;

    #[test]
    fn btv_files_are_recognised_by_extension_or_magic() {
        let dir = tempfile::tempdir().unwrap();
        let bt = crate::fit::fit(
            &|p| p[0],
            &crate::fit::Grid {
                transform: crate::WorldTransform::default(),
                voxels: [2, 2, 2],
            },
            &crate::fit::FitOptions::default(),
        )
        .unwrap();
        let no_ext = dir.path().join("volume");
        save_btv(&no_ext, &bt, &BtvMeta::default(), &SaveOptions::default()).unwrap();
        assert!(is_btv_file(&no_ext));
        assert!(is_btv_file(&dir.path().join("missing.BTV")));
        let other = dir.path().join("other");
        std::fs::write(&other, b"NRRD0004\n").unwrap();
        assert!(!is_btv_file(&other));
        // A name a volume format claims is that format, whatever its bytes.
        let nrrd = dir.path().join("v.nrrd");
        std::fs::copy(&no_ext, &nrrd).unwrap();
        assert!(!is_btv_file(&nrrd));
        assert!(!is_btv_file(&dir.path().join("missing")));
    }

    #[test]
    fn failing_atomic_write_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        std::fs::write(&p, b"old").unwrap();
        let r = write_atomic(&p, |w: &mut dyn Write| {
            w.write_all(b"new partial").unwrap();
            Err(Error::InvalidArgument("boom".into()))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&p, |w: &mut dyn Write| Ok(w.write_all(b"new")?)).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn failing_pair_write_leaves_both_old_files() {
        let dir = tempfile::tempdir().unwrap();
        let (d, h) = (dir.path().join("a.raw"), dir.path().join("a.nhdr"));
        std::fs::write(&d, b"old data").unwrap();
        std::fs::write(&h, b"old header").unwrap();
        // The header cannot be staged (its directory is missing): the data file must
        // not be replaced either.
        let missing = dir.path().join("no/such/dir/a.nhdr");
        let r = write_atomic_pair((&d, b"new data"), (&missing, b"new header"));
        assert!(matches!(r, Err(Error::Io(_))), "{r:?}");
        assert_eq!(std::fs::read(&d).unwrap(), b"old data");
        assert_eq!(std::fs::read(&h).unwrap(), b"old header");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        write_atomic_pair((&d, b"new data"), (&h, b"new header")).unwrap();
        assert_eq!(std::fs::read(&d).unwrap(), b"new data");
        assert_eq!(std::fs::read(&h).unwrap(), b"new header");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn inflate_refuses_impossible_sizes_and_short_data() {
        use flate2::write::GzEncoder;
        let mut e = GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&[7u8; 1000]).unwrap();
        let gz = e.finish().unwrap();
        let d = || flate2::read::MultiGzDecoder::new(&gz[..]);
        assert_eq!(
            inflate_bounded("t", d(), gz.len(), 1000).unwrap(),
            vec![7u8; 1000]
        );
        assert!(matches!(
            inflate_bounded("t", d(), gz.len(), 1001),
            Err(Error::Format(_))
        ));
        assert!(matches!(
            inflate_bounded("t", d(), gz.len(), usize::MAX / 2),
            Err(Error::Format(_))
        ));
    }

    #[test]
    fn samples_round_trip_through_every_dtype() {
        let v = SampledVolume::from_slice(
            &[0.0f32, 1.0, 2.0, 3.0, 100.0, 7.0, 8.0, 9.0],
            [2, 2, 2],
            WorldTransform::default(),
        )
        .unwrap();
        for dt in [
            DType::U8,
            DType::I8,
            DType::U16,
            DType::I16,
            DType::U32,
            DType::I32,
            DType::F32,
            DType::F64,
        ] {
            for en in [Endian::Little, Endian::Big] {
                let b = encode_samples(&v, dt, en).unwrap();
                assert_eq!(b.len(), 8 * dt.size());
                let back = decode_samples("t", &b, 8, dt, en).unwrap();
                assert_eq!(back, v.data().iter().copied().collect::<Vec<_>>());
            }
        }
        let neg =
            SampledVolume::from_slice(&[-1.0f32], [1, 1, 1], WorldTransform::default()).unwrap();
        assert!(encode_samples(&neg, DType::U8, Endian::Little).is_err());
    }
}
