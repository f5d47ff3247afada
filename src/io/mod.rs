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
//! Every reader returns samples x fastest (`[[z, y, x]]`) with spacing and origin
//! filled in, placed where the file puts them ([`finish_placed_volume`]): axes the file
//! flips or permutes against the world axes are reordered so that every voxel keeps
//! its world position; grids rotated against the world axes are refused.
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

use std::fmt::Display;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::btvolume::{WorldTransform, MAX_COORD, MIN_SPACING};
use crate::error::{
    check_memory, checked_product, try_with_capacity, Error, Result, MAX_LATTICE_VALUES,
};
use crate::volume::SampledVolume;

pub mod btv;
mod dicom;
pub mod dx;
pub mod inv3;
pub mod metaimage;
pub mod nifti;
pub mod npy;
pub mod nrrd;
mod place;
pub mod raw;
pub mod vti;
pub mod vtk;

pub use btv::{decode, encode, load_btv, save_btv, BtvMeta, CullWindow, SaveOptions};
pub use raw::RawSpec;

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
    if path.is_dir() {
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

// ---------------------------------------------------------------------------------
// Helpers shared by the readers and writers.

/// Largest expansion of a deflate stream (zlib, gzip): 1032 output bytes per input
/// byte, plus a little slack for headers.
pub(crate) const MAX_DEFLATE_RATIO: u64 = 1032;

/// `s` with its control characters (ESC, CR, NUL, ...) written as `\xNN`, so that
/// text from a file cannot drive a terminal that shows the message.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.push_str(&format!("\\x{:02x}", c as u32));
        } else {
            out.push(c);
        }
    }
    out
}

/// A [`Error::Format`] naming the file.
pub(crate) fn bad(name: &str, msg: impl Display) -> Error {
    Error::Format(escape(&format!("{name}: {msg}")))
}

/// An [`Error::Unsupported`] naming the file.
pub(crate) fn unsupported(name: &str, msg: impl Display) -> Error {
    Error::Unsupported(escape(&format!("{name}: {msg}")))
}

/// An I/O error naming the file.
pub(crate) fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::Io(std::io::Error::new(
        e.kind(),
        escape(&format!("{}: {e}", path.display())),
    ))
}

/// What a file that is not a regular file is, for messages.
fn file_kind(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "a special file"
    }
}

/// The error for a path that is not a regular file; `what` follows the reason.
fn not_regular(path: &Path, t: std::fs::FileType, what: &str) -> Error {
    Error::Io(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        escape(&format!(
            "{} is not a regular file ({}){what}",
            path.display(),
            file_kind(t)
        )),
    ))
}

/// Opens a regular file for reading; returns it and its length. FIFOs, devices,
/// directories and sockets are refused without blocking: the file is opened with
/// `O_NONBLOCK` (a FIFO without a writer would block `open` forever), checked with
/// fstat, and only then made blocking again. Every reader opens files here.
pub(crate) fn open_regular(path: &Path) -> Result<(File, u64)> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let f = o.open(path).map_err(|e| io_err(path, e))?;
    let m = f.metadata().map_err(|e| io_err(path, e))?;
    if !m.is_file() {
        return Err(not_regular(path, m.file_type(), ""));
    }
    #[cfg(unix)]
    {
        use rustix::fs::{fcntl_getfl, fcntl_setfl, OFlags};
        fcntl_getfl(&f)
            .and_then(|fl| fcntl_setfl(&f, fl - OFlags::NONBLOCK))
            .map_err(|e| io_err(path, e.into()))?;
    }
    Ok((f, m.len()))
}

/// Which bytes of a file to read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Span {
    /// The whole file.
    All,
    /// At most the first `n` bytes.
    Head(u64),
    /// At most the last `n` bytes.
    Tail(u64),
}

/// Reads a whole regular file (see [`open_regular`]: FIFOs, devices and directories
/// are refused), after checking its size against the memory limit. Reads no more
/// than the length the file had when opened.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    read_span(path, Span::All)
}

/// Reads the `span` of a regular file, checked against the memory limit first.
pub(crate) fn read_span(path: &Path, span: Span) -> Result<Vec<u8>> {
    let (f, len) = open_regular(path)?;
    read_opened(path, f, len, span)
}

/// Reads the `span` of `f`, a regular file of `len` bytes opened by [`open_regular`].
pub(crate) fn read_opened(path: &Path, mut f: File, len: u64, span: Span) -> Result<Vec<u8>> {
    let (start, n) = match span {
        Span::All => (0, len),
        Span::Head(n) => (0, n.min(len)),
        Span::Tail(n) => (len.saturating_sub(n), n.min(len)),
    };
    let what = || escape(&format!("reading {}", path.display()));
    let n_bytes = usize::try_from(n).unwrap_or(usize::MAX);
    check_memory(n_bytes, &what())?;
    let mut out = Vec::new();
    out.try_reserve_exact(n_bytes)
        .map_err(|_| Error::TooLarge(format!("{}: cannot allocate {n} bytes", what())))?;
    if start > 0 {
        f.seek(SeekFrom::Start(start))
            .map_err(|e| io_err(path, e))?;
    }
    f.take(n)
        .read_to_end(&mut out)
        .map_err(|e| io_err(path, e))?;
    Ok(out)
}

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
/// after checking them against the memory limit.
pub(crate) fn decode_samples(
    name: &str,
    bytes: &[u8],
    n: usize,
    dtype: DType,
    endian: Endian,
) -> Result<Vec<f32>> {
    check_samples_memory(name, n)?;
    let mut out = try_with_capacity(n, "the samples")?;
    decode_raw(bytes, n, dtype, endian, &mut out);
    Ok(out)
}

/// [`decode_samples`] without the memory check, appending to `out`.
fn decode_raw(bytes: &[u8], n: usize, dtype: DType, endian: Endian, out: &mut Vec<f32>) {
    macro_rules! conv {
        ($t:ty, $w:expr) => {{
            let it = bytes[..n * $w].chunks_exact($w).map(|c| {
                let a: [u8; $w] = c.try_into().unwrap_or([0; $w]);
                match endian {
                    Endian::Little => <$t>::from_le_bytes(a),
                    Endian::Big => <$t>::from_be_bytes(a),
                }
            });
            out.extend(it.map(|v| v as f32))
        }};
    }
    match dtype {
        DType::U8 => out.extend(bytes[..n].iter().map(|&v| v as f32)),
        DType::I8 => out.extend(bytes[..n].iter().map(|&v| v as i8 as f32)),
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
/// are reordered so that every voxel keeps its world position; rotated grids are
/// refused (see [`place::place`]).
pub(crate) fn finish_placed_volume(
    name: &str,
    what: &str,
    values: Vec<f32>,
    dims: [usize; 3],
    steps: [[f64; 3]; 3],
    origin: [f64; 3],
) -> Result<SampledVolume> {
    let p = place::place(name, what, values, dims, steps, origin)?;
    finish_volume(name, p.values, p.dims, p.spacing, p.origin)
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
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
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
    let transform = WorldTransform { origin, spacing };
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

/// Writes a file atomically: a temporary file in the same directory, flushed and
/// fsynced, then renamed over `path` (the directory is fsynced too where possible).
/// On any error the temporary file is removed and an existing `path` is untouched.
/// An existing `path` must be a regular file, or a symbolic link to one (or to
/// nothing): the link's target is replaced and the link kept. Devices, FIFOs,
/// directories and sockets are refused.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<()> {
    let target = save_target(path)?;
    commit(stage(&target, write)?, &target)
}

/// Writes a detached header and its data file: both are written to temporary files
/// and fsynced before either is renamed (data first, header last), so a failed write
/// leaves the old pair as it was and a reader never sees a header that names
/// unwritten data.
pub(crate) fn write_atomic_pair(data: (&Path, &[u8]), header: (&Path, &[u8])) -> Result<()> {
    let put = |(p, bytes): (&Path, &[u8])| {
        let target = save_target(p)?;
        let tmp = stage(&target, |w: &mut dyn Write| {
            w.write_all(bytes).map_err(|e| io_err(p, e))
        })?;
        Ok::<_, Error>((tmp, target))
    };
    let (d, dt) = put(data)?;
    let (h, ht) = put(header)?;
    commit(d, &dt)?;
    commit(h, &ht)
}

/// The directory a file is written in.
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The file a save to `path` replaces: `path`, or where the chain of symbolic links
/// at `path` ends. Refuses an existing target that is not a regular file.
fn save_target(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(io_err(&p, e)),
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|e| io_err(&p, e))?;
                p = parent_dir(&p).join(to);
            }
            Ok(m) if m.is_file() => return Ok(p),
            Ok(m) => {
                return Err(not_regular(
                    &p,
                    m.file_type(),
                    "; btvol replaces only regular files",
                ))
            }
        }
    }
    Err(io_err(
        path,
        std::io::Error::other("too many levels of symbolic links"),
    ))
}

/// Prefix of btvol's temporary files: `.btvol-<pid>-<random>.tmp`.
const TMP_PREFIX: &str = ".btvol-";

/// Age after which any temporary file of btvol is stale.
const TMP_STALE: std::time::Duration = std::time::Duration::from_secs(3600);

/// The process id in the name of a btvol temporary file.
fn temp_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(TMP_PREFIX)?.strip_suffix(".tmp")?;
    rest.split_once('-')?.0.parse().ok()
}

/// True unless process `pid` is known not to exist.
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        use rustix::process::{test_kill_process, Pid};
        match i32::try_from(pid).ok().and_then(Pid::from_raw) {
            Some(p) => test_kill_process(p) != Err(rustix::io::Errno::SRCH),
            None => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes temporary files a crashed save left in `dir`: those of processes that no
/// longer run and any older than an hour. Errors are ignored.
fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temp_pid) else {
            continue;
        };
        let Ok(m) = e.path().symlink_metadata() else {
            continue;
        };
        if m.is_dir() {
            continue;
        }
        let old = m
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > TMP_STALE);
        if old || !process_alive(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes and fsyncs the temporary file for `path` (removed again when dropped).
fn stage(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> Result<()>,
) -> Result<tempfile::NamedTempFile> {
    let dir = parent_dir(path);
    remove_stale_temps(&dir);
    let prefix = format!("{TMP_PREFIX}{}-", std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    let perms = {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(path)
            .map(|m| m.permissions())
            .unwrap_or_else(|_| std::fs::Permissions::from_mode(0o644))
    };
    #[cfg(unix)]
    builder.permissions(perms);
    let mut tmp = builder.tempfile_in(&dir).map_err(|e| io_err(path, e))?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        write(&mut w)?;
        w.flush().map_err(|e| io_err(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| io_err(path, e))?;
    Ok(tmp)
}

/// Renames a staged file over `path` and fsyncs the directory.
fn commit(tmp: tempfile::NamedTempFile, path: &Path) -> Result<()> {
    tmp.persist(path).map_err(|e| io_err(path, e.error))?;
    if let Ok(d) = File::open(parent_dir(path)) {
        // Makes the rename durable; not every platform can fsync a directory.
        let _ = d.sync_all();
    }
    Ok(())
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

/// A data file named by a detached header, relative to the header's directory.
pub(crate) fn sibling(header: &Path, file: &str) -> PathBuf {
    let p = Path::new(file);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        header.parent().unwrap_or(Path::new("")).join(p)
    }
}

/// True when `path` names a `.btv` file: by its extension, else (for a name no volume
/// format claims) by its magic bytes.
#[must_use]
pub fn is_btv_file(path: &Path) -> bool {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() == Some("btv") {
        return true;
    }
    if Format::from_path(path).is_some() {
        return false;
    }
    let mut magic = [0u8; 8];
    open_regular(path)
        .ok()
        .is_some_and(|(mut f, _)| f.read_exact(&mut magic).is_ok())
        && magic == btv::MAGIC
}

/// Fails unless `data` (which must exist) lies in the directory of `header` or below
/// it, both with symbolic links resolved.
fn check_inside(name: &str, header: &Path, data: &Path) -> Result<()> {
    let dir = parent_dir(header);
    let dir = dir.canonicalize().map_err(|e| io_err(&dir, e))?;
    let real = data.canonicalize().map_err(|e| io_err(data, e))?;
    if real.starts_with(&dir) {
        return Ok(());
    }
    Err(unsupported(
        name,
        format!(
            "data file {} lies outside the header's directory {} (allow it with \
             ReadOptions::allow_outside_dir, btvol --allow-detached-outside)",
            real.display(),
            dir.display()
        ),
    ))
}

/// Reads the data file `file` named by the header field `field` of the detached header
/// `header_path` of `name` (relative to its directory, and inside it unless
/// `allow_outside_dir`): the bytes of `span` and the data file's name. Lists of files
/// (`LIST`) and numbered file patterns (`name%03d.raw 1 10 1`) are not supported.
pub(crate) fn read_detached(
    name: &str,
    header_path: Option<&Path>,
    (field, file): (&str, &str),
    span: Span,
    allow_outside_dir: bool,
) -> Result<(Vec<u8>, String)> {
    if file.is_empty() {
        return Err(bad(name, format!("field '{field}' names no file")));
    }
    if file == "LIST" || file.starts_with("LIST ") || file.split_whitespace().count() > 1 {
        return Err(unsupported(
            name,
            format!("{field} form '{file}' is not supported"),
        ));
    }
    let Some(hp) = header_path else {
        return Err(bad(
            name,
            format!("names data file '{file}' but no directory is known"),
        ));
    };
    let p = sibling(hp, file);
    if !allow_outside_dir {
        check_inside(name, hp, &p)?;
    }
    Ok((read_span(&p, span)?, p.display().to_string()))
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

#[cfg(test)]
mod tests {
    use super::*;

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
