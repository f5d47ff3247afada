//! The `.btv` file format of a [`BtVolume`]: header, metadata, range tables and the
//! ordinate lattice, with CRC32 checksums, optionally culled. The byte layout is in
//! `docs/btv-format.md`.
//!
//! **Culling** (the paper's culled storage). With a [`CullWindow`] `[lo, hi]`, cubes
//! whose ordinate range lies entirely below `lo` or above `hi` are not stored; only
//! lattice points of at least one kept cube are. On load, every point not stored is
//! filled with a value on the same side of the window as the culled cubes touching it
//! (the smallest stored cube minimum of those cubes for "below", the largest cube
//! maximum for "above"; two cubes on opposite sides never share a point). So every
//! culled cube's range stays outside the window, every kept cube has its exact
//! ordinates, and for iso levels inside `[lo, hi]` the loaded volume has exactly the
//! surfaces of the original. This is lossless for those iso levels.
//!
//! **Flat-cube culling** ([`SaveOptions::flat_threshold`]) is *lossy*: cubes whose
//! `max - min` is below the threshold (and that the window does not cull) are not
//! stored either; their points, where no kept cube holds them, are filled with the
//! cube's mean ordinate (the average of the means where several such cubes meet).
//! Iso levels inside such a cube's range may then lose or change their surface.

use std::borrow::Cow;
use std::io::Write;
use std::path::Path;

use half::f16;

use super::{escape, io_err, read_file, write_atomic};
use crate::btvolume::{BtVolume, KeptLevels, Ordinates, Precision, WorldTransform};
use crate::error::{
    checked_product, try_filled, try_with_capacity, try_zeroed, Error, Result, MAX_LATTICE_VALUES,
};
use crate::kernel::{BtFilter, KernelError};
use crate::lattice::LatticeDims;

/// The 8 magic bytes that open every `.btv` file.
pub const MAGIC: [u8; 8] = *b"BTVOL\0\0\0";
/// The newest format version this build writes and reads. It writes version 1 (which
/// older builds read too) for axis-aligned lattice files, version 2 for a rotated grid
/// (the direction matrix) or a samples file.
pub const VERSION: u32 = 2;
/// Bytes of the direction matrix at the end of a version 2 metadata block.
const DIRECTION_BYTES: usize = 72;
/// Bytes of the fixed part of the header (before the metadata block).
pub const FIXED_HEADER_BYTES: usize = 152;
/// Largest metadata block accepted.
pub const MAX_META_BYTES: usize = 1 << 20;
/// Largest macrocell edge accepted.
pub const MAX_MACROCELL: usize = 4096;

const FLAG_WINDOW: u32 = 1;
const FLAG_FLAT: u32 = 2;
const FLAG_KERNEL_ERROR: u32 = 4;
/// The payload is the samples and the metadata ends with their recipe
/// (`super::btv_samples`).
pub(super) const FLAG_SAMPLES: u32 = 8;
const KNOWN_FLAGS: u32 = FLAG_WINDOW | FLAG_FLAT | FLAG_KERNEL_ERROR | FLAG_SAMPLES;

/// Where a BT Volume came from: stored in the file's metadata block.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BtvMeta {
    /// Reconstruction kernel name (e.g. `catmull-rom`); empty when not a convolution.
    pub kernel: String,
    /// How the kernel was fitted (`least-squares`, `interpolate`), or empty.
    pub fit_mode: String,
    /// How well the BT filter approximates the kernel, when known.
    pub kernel_error: Option<KernelError>,
    /// Free text: the input file, the command, anything.
    pub source: String,
}

impl BtvMeta {
    /// The metadata of a volume convolved with `filter`.
    #[must_use]
    pub fn from_filter(filter: &BtFilter, source: impl Into<String>) -> Self {
        Self {
            kernel: filter.kernel().name(),
            fit_mode: match filter.options().fit {
                crate::fit::FitMode::LeastSquares => "least-squares".into(),
                crate::fit::FitMode::Interpolate => "interpolate".into(),
            },
            kernel_error: Some(filter.error()),
            source: source.into(),
        }
    }
}

/// Iso-level window of culled storage: cubes entirely below `lo` or above `hi` are
/// not stored, losslessly for iso levels in `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CullWindow {
    /// Lowest iso level the file must render exactly.
    pub lo: f64,
    /// Highest iso level the file must render exactly.
    pub hi: f64,
}

/// Options of [`save_btv`] / [`encode`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SaveOptions {
    /// Storage precision in the file; None keeps the volume's.
    pub precision: Option<Precision>,
    /// Lossless culling outside an iso window.
    pub cull: Option<CullWindow>,
    /// Lossy culling: cubes with `max - min` below this are stored as their mean.
    pub flat_threshold: Option<f32>,
}

/// What happens to a cube in a culled file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Class {
    Kept,
    Below,
    Above,
    Flat,
}

/// The class of a cube that is not kept, or None when it must be kept.
fn cull_class(r: [f32; 2], window: Option<CullWindow>, flat: Option<f32>) -> Option<Class> {
    if let Some(w) = window {
        if (r[1] as f64) < w.lo {
            return Some(Class::Below);
        }
        if (r[0] as f64) > w.hi {
            return Some(Class::Above);
        }
    }
    match flat {
        Some(t) if r[1] - r[0] < t => Some(Class::Flat),
        _ => None,
    }
}

/// Calls `f` with the linear index of each of cube `c`'s 64 lattice points.
#[inline]
fn for_cube_points(dims: &LatticeDims, c: [usize; 3], mut f: impl FnMut(usize)) {
    let p = dims.points();
    for dz in 0..4 {
        for dy in 0..4 {
            let row = 3 * c[0] + p[0] * ((3 * c[1] + dy) + p[1] * (3 * c[2] + dz));
            for dx in 0..4 {
                f(row + dx);
            }
        }
    }
}

fn cube_of(i: usize, c: [usize; 3]) -> [usize; 3] {
    [i % c[0], (i / c[0]) % c[1], i / (c[0] * c[1])]
}

fn put_str(out: &mut Vec<u8>, s: &str) -> Result<()> {
    let n = u32::try_from(s.len())
        .map_err(|_| Error::InvalidArgument("metadata string too long".into()))?;
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

/// The version a file of this transform is written in: 1 for axis-aligned lattice files,
/// else 2.
pub(super) fn version_for(t: &WorldTransform, samples: bool) -> u32 {
    if !samples && t.is_axis_aligned() {
        1
    } else {
        VERSION
    }
}

/// The metadata block: kernel error, the three strings, the direction matrix (version
/// 2), then `extra` (a samples file's recipe).
pub(super) fn meta_block(
    meta: &BtvMeta,
    t: &WorldTransform,
    version: u32,
    extra: &[u8],
) -> Result<Vec<u8>> {
    let mut block = Vec::new();
    let ke = meta.kernel_error.unwrap_or(KernelError {
        max_abs: 0.0,
        rms: 0.0,
        peak: 0.0,
    });
    for v in [ke.max_abs, ke.rms, ke.peak] {
        block.extend_from_slice(&v.to_le_bytes());
    }
    put_str(&mut block, &meta.kernel)?;
    put_str(&mut block, &meta.fit_mode)?;
    put_str(&mut block, &meta.source)?;
    if version >= 2 {
        for v in t.direction.iter().flatten() {
            block.extend_from_slice(&v.to_le_bytes());
        }
    }
    block.extend_from_slice(extra);
    if block.len() > MAX_META_BYTES {
        return Err(Error::InvalidArgument(format!(
            "metadata of {} bytes exceeds the {MAX_META_BYTES} allowed",
            block.len()
        )));
    }
    Ok(block)
}

/// The fixed header's fields (docs/btv-format.md).
pub(super) struct Header {
    pub version: u32,
    pub flags: u32,
    pub cubes: [usize; 3],
    pub refinement: u32,
    pub prec_code: u32,
    pub macrocell: u32,
    pub transform: WorldTransform,
    pub window: [f64; 2],
    pub threshold: f64,
    pub payload_len: usize,
    pub stored: usize,
    pub flat: usize,
}

/// The fixed header, the metadata block and the header CRC, in a buffer with room for
/// the payload and its CRC. The kernel-error flag comes from `meta`.
pub(super) fn write_header(h: &Header, meta: &BtvMeta, meta_block: &[u8]) -> Result<Vec<u8>> {
    let flags = h.flags
        | if meta.kernel_error.is_some() {
            FLAG_KERNEL_ERROR
        } else {
            0
        };
    let mut out = try_with_capacity(
        FIXED_HEADER_BYTES + meta_block.len() + 8 + h.payload_len,
        "the .btv file",
    )?;
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&h.version.to_le_bytes());
    out.extend_from_slice(&flags.to_le_bytes());
    for v in h.cubes {
        out.extend_from_slice(&(v as u64).to_le_bytes());
    }
    out.extend_from_slice(&h.refinement.to_le_bytes());
    out.extend_from_slice(&h.prec_code.to_le_bytes());
    out.extend_from_slice(&h.macrocell.to_le_bytes());
    out.extend_from_slice(&(meta_block.len() as u32).to_le_bytes());
    let t = &h.transform;
    for v in t.origin.iter().chain(t.spacing.iter()) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in [h.window[0], h.window[1], h.threshold] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in [h.payload_len, h.stored, h.flat] {
        out.extend_from_slice(&(v as u64).to_le_bytes());
    }
    debug_assert_eq!(out.len(), FIXED_HEADER_BYTES);
    out.extend_from_slice(meta_block);
    let hcrc = crc32fast::hash(&out);
    out.extend_from_slice(&hcrc.to_le_bytes());
    Ok(out)
}

/// Parses the metadata block `m` of a file of `version`: the metadata, with the
/// direction matrix (version 2) set in `transform`, and where the block's fixed part
/// ends (a samples file's recipe follows).
pub(super) fn parse_meta(
    m: &[u8],
    version: u32,
    flags: u32,
    transform: &mut WorldTransform,
) -> Result<(BtvMeta, usize)> {
    if m.len() < 24 {
        return Err(fmt_err("metadata block too short"));
    }
    let mut mr = Rd { b: m, at: 0 };
    let ke = KernelError {
        max_abs: mr.f64(),
        rms: mr.f64(),
        peak: mr.f64(),
    };
    let mut at = 24;
    let kernel = get_str(m, &mut at, "kernel")?;
    let fit_mode = get_str(m, &mut at, "fit mode")?;
    let source = get_str(m, &mut at, "source")?;
    if version >= 2 {
        if m.len() < at + DIRECTION_BYTES {
            return Err(fmt_err("metadata block ends before the direction matrix"));
        }
        let mut dr = Rd { b: m, at };
        transform.direction = std::array::from_fn(|_| std::array::from_fn(|_| dr.f64()));
        at += DIRECTION_BYTES;
        transform.validate().map_err(fmt_err)?;
    }
    let meta = BtvMeta {
        kernel,
        fit_mode,
        kernel_error: (flags & FLAG_KERNEL_ERROR != 0).then_some(ke),
        source,
    };
    Ok((meta, at))
}

/// Encodes a BT Volume as `.btv` bytes.
pub fn encode(bt: &BtVolume, meta: &BtvMeta, opts: &SaveOptions) -> Result<Vec<u8>> {
    if let Some(w) = opts.cull {
        if !(w.lo.is_finite() && w.hi.is_finite() && w.lo <= w.hi) {
            return Err(Error::InvalidArgument(format!(
                "cull window [{}, {}] must be finite with lo <= hi",
                w.lo, w.hi
            )));
        }
    }
    if let Some(t) = opts.flat_threshold {
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "flat threshold {t} must be finite and positive"
            )));
        }
    }
    // A volume loaded from a culled file keeps its culling: the window narrows to what
    // both allow, and flat-culled levels cannot be stored as exact ones.
    let mut opts = *opts;
    if let Some([lo, hi]) = bt.kept_levels().window {
        let w = opts.cull.map_or(CullWindow { lo, hi }, |w| CullWindow {
            lo: w.lo.max(lo),
            hi: w.hi.min(hi),
        });
        if w.lo > w.hi {
            return Err(Error::InvalidArgument(format!(
                "cull window [{}, {}] does not overlap [{lo}, {hi}], the levels this culled BT \
                 Volume keeps",
                opts.cull.map_or(lo, |c| c.lo),
                opts.cull.map_or(hi, |c| c.hi)
            )));
        }
        opts.cull = Some(w);
    }
    if !bt.kept_levels().flat.is_empty() && opts.flat_threshold.is_none() {
        return Err(Error::InvalidArgument(
            "this BT Volume was loaded from a flat-culled file; save it with a flat threshold \
             again, or make it again from its volume"
                .into(),
        ));
    }
    let opts = &opts;
    // Files hold the whole lattice: an on-demand volume is made whole first.
    let bt: Cow<BtVolume> = match opts.precision {
        Some(p) if p != bt.precision() => Cow::Owned(bt.with_precision(p)?),
        _ if bt.is_on_demand() => Cow::Owned(bt.to_lattice()?),
        _ => Cow::Borrowed(bt),
    };
    let dims = bt.dims();
    let c = dims.cubes;
    let ncubes = dims.cube_count();
    let npoints = dims.len();
    let culled = opts.cull.is_some() || opts.flat_threshold.is_some();
    let (Some(ord), Some(ranges)) = (bt.ordinates(), bt.cube_ranges()) else {
        return Err(Error::Unsupported(
            "an on-demand volume was not made whole".into(),
        ));
    };

    // Classes, the keep mask, the flat means and the stored-point mask.
    let mut keep = vec![0u8; if culled { ncubes.div_ceil(8) } else { 0 }];
    let mut means = Vec::new();
    let mut stored = try_filled(npoints, !culled, "the stored-point mask")?;
    if culled {
        for (i, &r) in ranges.iter().enumerate() {
            match cull_class(r, opts.cull, opts.flat_threshold) {
                None => {
                    keep[i / 8] |= 1 << (i % 8);
                    for_cube_points(&dims, cube_of(i, c), |p| stored[p] = true);
                }
                Some(Class::Flat) => {
                    let mut s = 0f64;
                    for_cube_points(&dims, cube_of(i, c), |p| s += ord.get(p));
                    means.push((s / 64.0) as f32);
                }
                Some(_) => {}
            }
        }
    }
    let nstored = stored.iter().filter(|&&s| s).count();
    let (prec_code, ord_bytes) = match ord.precision() {
        Precision::F32 => (0u32, 4usize),
        Precision::F16 => (1u32, 2usize),
    };

    let version = version_for(&bt.transform(), false);
    let meta_block = meta_block(meta, &bt.transform(), version, &[])?;

    let macro_ranges = bt.macro_ranges();
    let payload_len =
        8 * macro_ranges.len() + 8 * ncubes + keep.len() + 4 * means.len() + ord_bytes * nstored;
    let mut flags = 0;
    if opts.cull.is_some() {
        flags |= FLAG_WINDOW;
    }
    if opts.flat_threshold.is_some() {
        flags |= FLAG_FLAT;
    }
    let w = opts.cull.unwrap_or(CullWindow { lo: 0.0, hi: 0.0 });
    let mut out = write_header(
        &Header {
            version,
            flags,
            cubes: c,
            refinement: bt.refinement() as u32,
            prec_code,
            macrocell: bt.macrocell_size() as u32,
            transform: bt.transform(),
            window: [w.lo, w.hi],
            threshold: opts.flat_threshold.unwrap_or(0.0) as f64,
            payload_len,
            stored: nstored,
            flat: means.len(),
        },
        meta,
        &meta_block,
    )?;

    let pstart = out.len();
    for r in macro_ranges.iter().chain(ranges.iter()) {
        out.extend_from_slice(&r[0].to_le_bytes());
        out.extend_from_slice(&r[1].to_le_bytes());
    }
    out.extend_from_slice(&keep);
    for m in &means {
        out.extend_from_slice(&m.to_le_bytes());
    }
    match ord {
        Ordinates::F32(v) => {
            for (x, _) in v.iter().zip(&stored).filter(|(_, &s)| s) {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        Ordinates::F16(v) => {
            for (x, _) in v.iter().zip(&stored).filter(|(_, &s)| s) {
                out.extend_from_slice(&x.to_bits().to_le_bytes());
            }
        }
    }
    debug_assert_eq!(out.len() - pstart, payload_len);
    let pcrc = crc32fast::hash(&out[pstart..]);
    out.extend_from_slice(&pcrc.to_le_bytes());
    Ok(out)
}

/// Little-endian field reader over a validated slice.
pub(super) struct Rd<'a> {
    pub b: &'a [u8],
    pub at: usize,
}

impl Rd<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        if let Some(s) = self.b.get(self.at..self.at + N) {
            a.copy_from_slice(s);
        }
        self.at += N;
        a
    }
    pub(super) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(super) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub(super) fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    pub(super) fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
}

pub(super) fn fmt_err(msg: impl std::fmt::Display) -> Error {
    Error::Format(escape(&format!(".btv: {msg}")))
}

/// Reads a length-prefixed UTF-8 string of the metadata block.
fn get_str(m: &[u8], at: &mut usize, what: &str) -> Result<String> {
    let n = m
        .get(*at..*at + 4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .ok_or_else(|| fmt_err(format!("metadata ends before the length of '{what}'")))?;
    *at += 4;
    let s = m
        .get(*at..)
        .filter(|r| r.len() >= n)
        .map(|r| &r[..n])
        .ok_or_else(|| fmt_err(format!("metadata string '{what}' runs past the block")))?;
    *at += n;
    String::from_utf8(s.to_vec()).map_err(|_| fmt_err(format!("metadata '{what}' is not UTF-8")))
}

/// The payload of a file whose header CRC ends at `hend + 4`, once the file's length
/// is the header's plus `payload_len` plus its CRC, and that CRC matches.
pub(super) fn check_payload(bytes: &[u8], hend: usize, payload_len: u64) -> Result<&[u8]> {
    let len = bytes.len();
    let pstart = hend + 4;
    let total = usize::try_from(payload_len)
        .ok()
        .and_then(|p| pstart.checked_add(p))
        .and_then(|v| v.checked_add(4));
    if total != Some(len) {
        return Err(fmt_err(format!(
            "file has {len} bytes, the header implies {}",
            total.map_or("too many".into(), |t| t.to_string())
        )));
    }
    let pe = len - 4;
    let payload = &bytes[pstart..pe];
    let pcrc = u32::from_le_bytes([bytes[pe], bytes[pe + 1], bytes[pe + 2], bytes[pe + 3]]);
    if crc32fast::hash(payload) != pcrc {
        return Err(fmt_err("payload checksum mismatch (corrupt file)"));
    }
    Ok(payload)
}

/// Decodes `.btv` bytes. Every malformed input gives [`Error::Format`] or
/// [`Error::TooLarge`]; sizes are checked against `bytes.len()` before allocating.
pub fn decode(bytes: &[u8]) -> Result<(BtVolume, BtvMeta)> {
    let len = bytes.len();
    if len < MAGIC.len() || bytes[..8] != MAGIC {
        return Err(fmt_err("not a .btv file (bad magic)"));
    }
    if len < 12 {
        return Err(fmt_err(format!("truncated: {len} bytes")));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version != VERSION && version != 1 {
        return Err(fmt_err(if version > VERSION {
            format!("format version {version} is newer than this btvol reads ({VERSION}); upgrade btvol")
        } else {
            format!("format version {version} is not valid")
        }));
    }
    if len < FIXED_HEADER_BYTES + 4 {
        return Err(fmt_err(format!(
            "truncated: {len} bytes, the header needs {}",
            FIXED_HEADER_BYTES + 4
        )));
    }
    let mut r = Rd { b: bytes, at: 12 };
    let flags = r.u32();
    let cubes_u64 = [r.u64(), r.u64(), r.u64()];
    let refinement = r.u32();
    let prec_code = r.u32();
    let macrocell = r.u32() as usize;
    let meta_len = r.u32() as usize;
    let origin = [r.f64(), r.f64(), r.f64()];
    let spacing = [r.f64(), r.f64(), r.f64()];
    let (lo, hi, threshold) = (r.f64(), r.f64(), r.f64());
    let payload_len = r.u64();
    let nstored_decl = r.u64();
    let nflat_decl = r.u64();
    debug_assert_eq!(r.at, FIXED_HEADER_BYTES);
    if meta_len > MAX_META_BYTES || FIXED_HEADER_BYTES + meta_len + 4 > len {
        return Err(fmt_err(format!(
            "metadata length {meta_len} does not fit the file of {len} bytes"
        )));
    }
    let hend = FIXED_HEADER_BYTES + meta_len;
    let hcrc = u32::from_le_bytes([
        bytes[hend],
        bytes[hend + 1],
        bytes[hend + 2],
        bytes[hend + 3],
    ]);
    if crc32fast::hash(&bytes[..hend]) != hcrc {
        return Err(fmt_err("header checksum mismatch (corrupt file)"));
    }
    if flags & !KNOWN_FLAGS != 0 {
        return Err(fmt_err(format!("unknown flags {flags:#x}")));
    }

    // Sizes, all checked before anything is allocated.
    let mut cubes = [0usize; 3];
    for d in 0..3 {
        cubes[d] = usize::try_from(cubes_u64[d])
            .ok()
            .filter(|&v| v >= 1)
            .ok_or_else(|| {
                fmt_err(format!(
                    "cube count {} on axis {d} is invalid",
                    cubes_u64[d]
                ))
            })?;
    }
    let dims = LatticeDims { cubes };
    let points = [
        cubes[0].checked_mul(3).and_then(|v| v.checked_add(1)),
        cubes[1].checked_mul(3).and_then(|v| v.checked_add(1)),
        cubes[2].checked_mul(3).and_then(|v| v.checked_add(1)),
    ];
    let [Some(px), Some(py), Some(pz)] = points else {
        return Err(Error::TooLarge(format!(
            ".btv: cube counts {cubes:?} overflow"
        )));
    };
    // A samples file's BT Volume is made on demand, whose lattice may be larger.
    let limit = if flags & FLAG_SAMPLES != 0 {
        crate::ondemand::MAX_POINTS
    } else {
        MAX_LATTICE_VALUES
    };
    let npoints = checked_product(&[px, py, pz], limit, ".btv lattice")?;
    let ncubes = cubes[0] * cubes[1] * cubes[2];
    if !(1..=16).contains(&refinement) {
        return Err(fmt_err(format!("refinement {refinement} is not in 1..=16")));
    }
    let (precision, ord_bytes) = match prec_code {
        0 => (Precision::F32, 4usize),
        1 => (Precision::F16, 2usize),
        p => return Err(fmt_err(format!("unknown precision code {p}"))),
    };
    if !(1..=MAX_MACROCELL).contains(&macrocell) {
        return Err(fmt_err(format!(
            "macrocell size {macrocell} is not in 1..={MAX_MACROCELL}"
        )));
    }
    let mut transform = WorldTransform::axis_aligned(origin, spacing);
    transform.validate().map_err(fmt_err)?;
    if flags & FLAG_WINDOW == 0 && (lo != 0.0 || hi != 0.0) {
        return Err(fmt_err(format!(
            "cull window [{lo}, {hi}] is set but its flag bit is clear"
        )));
    }
    if flags & FLAG_FLAT == 0 && threshold != 0.0 {
        return Err(fmt_err(format!(
            "flat threshold {threshold} is set but its flag bit is clear"
        )));
    }
    let window = if flags & FLAG_WINDOW != 0 {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(fmt_err(format!("cull window [{lo}, {hi}] is invalid")));
        }
        Some(CullWindow { lo, hi })
    } else {
        None
    };
    let flat = if flags & FLAG_FLAT != 0 {
        let t = threshold as f32;
        if !(threshold.is_finite() && t.is_finite() && t > 0.0 && t as f64 == threshold) {
            return Err(fmt_err(format!("flat threshold {threshold} is invalid")));
        }
        Some(t)
    } else {
        None
    };
    let culled = window.is_some() || flat.is_some();
    if flags & FLAG_SAMPLES != 0 {
        if version < 2 || culled {
            return Err(fmt_err(
                "a samples file (flag bit 3) must be version 2 and not culled",
            ));
        }
        return super::btv_samples::decode_samples(
            bytes,
            super::btv_samples::SamplesHeader {
                version,
                flags,
                cubes,
                refinement: refinement as usize,
                precision,
                transform,
                hend,
                payload_len,
                stored: nstored_decl,
                flat: nflat_decl,
            },
        );
    }
    let md = [
        cubes[0].div_ceil(macrocell),
        cubes[1].div_ceil(macrocell),
        cubes[2].div_ceil(macrocell),
    ];
    let nmacro = md[0] * md[1] * md[2];
    let mask_len = if culled { ncubes.div_ceil(8) } else { 0 };
    let (Ok(nstored), Ok(nflat)) = (usize::try_from(nstored_decl), usize::try_from(nflat_decl))
    else {
        return Err(fmt_err("declared counts overflow"));
    };
    if nstored > npoints || nflat > ncubes || (!culled && (nstored != npoints || nflat != 0)) {
        return Err(fmt_err(format!(
            "declared {nstored} stored points and {nflat} flat cubes do not fit {npoints} points, \
             {ncubes} cubes"
        )));
    }
    let expect = [
        nmacro.checked_mul(8),
        ncubes.checked_mul(8),
        Some(mask_len),
        nflat.checked_mul(4),
        nstored.checked_mul(ord_bytes),
    ]
    .iter()
    .try_fold(0usize, |a, b| b.and_then(|b| a.checked_add(b)));
    if expect.map(|e| e as u64) != Some(payload_len) {
        return Err(fmt_err(format!(
            "payload length {payload_len} does not match the {} bytes the header implies",
            expect.map_or("overflowing".into(), |e| e.to_string())
        )));
    }
    let payload = check_payload(bytes, hend, payload_len)?;

    // Metadata.
    let m = &bytes[FIXED_HEADER_BYTES..hend];
    let (meta, at) = parse_meta(m, version, flags, &mut transform)?;
    if at != m.len() {
        return Err(fmt_err(format!(
            "{} stray bytes after the metadata",
            m.len() - at
        )));
    }

    // Range tables.
    let mut pr = Rd { b: payload, at: 0 };
    let mut read_ranges = |n: usize, what: &str| -> Result<Vec<[f32; 2]>> {
        let mut v = Vec::with_capacity(n);
        for i in 0..n {
            let a = [pr.f32(), pr.f32()];
            if !(a[0].is_finite() && a[1].is_finite() && a[0] <= a[1]) {
                return Err(fmt_err(format!("{what} range {i} {a:?} is invalid")));
            }
            v.push(a);
        }
        Ok(v)
    };
    let macro_stored = read_ranges(nmacro, "macrocell")?;
    let cube_stored = read_ranges(ncubes, "cube")?;
    let mask = &payload[pr.at..pr.at + mask_len];
    let mut at = pr.at + mask_len;

    let ordinates = if !culled {
        let raw = &payload[at..];
        read_ordinates(raw, npoints, precision)?
    } else {
        // Classes and the stored-point mask.
        let mut classes = Vec::with_capacity(ncubes);
        // 0 unset, 1 stored, 2 window, 3.. flat count + 2
        let mut state = try_filled(npoints, 0u8, "the lattice point classes")?;
        for (i, &r) in cube_stored.iter().enumerate() {
            let kept = mask[i / 8] & (1 << (i % 8)) != 0;
            let class = if kept {
                for_cube_points(&dims, cube_of(i, cubes), |p| state[p] = 1);
                Class::Kept
            } else {
                cull_class(r, window, flat).ok_or_else(|| {
                    fmt_err(format!(
                        "cube {:?} is not stored, yet its range {r:?} is neither outside the \
                         window nor flat",
                        cube_of(i, cubes)
                    ))
                })?
            };
            classes.push(class);
        }
        if ncubes % 8 != 0 && mask[mask_len - 1] >> (ncubes % 8) != 0 {
            return Err(fmt_err("padding bits of the keep mask are set"));
        }
        let counted = state.iter().filter(|&&s| s == 1).count();
        let nflat_counted = classes.iter().filter(|&&c| c == Class::Flat).count();
        if counted != nstored || nflat_counted != nflat {
            return Err(fmt_err(format!(
                "keep mask implies {counted} stored points and {nflat_counted} flat cubes, the \
                 header declares {nstored} and {nflat}"
            )));
        }
        let mut means = Vec::with_capacity(nflat);
        for i in 0..nflat {
            let b = &payload[at + 4 * i..at + 4 * i + 4];
            let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            if !v.is_finite() {
                return Err(fmt_err(format!("flat-cube mean {i} is not finite")));
            }
            means.push(v);
        }
        at += 4 * nflat;
        let stored_vals = read_ordinates(&payload[at..], nstored, precision)?;
        let mut vals = try_zeroed(npoints, "the ordinates")?;
        let mut next = 0;
        for (v, s) in vals.iter_mut().zip(&state) {
            if *s == 1 {
                *v = stored_vals.get(next) as f32;
                next += 1;
            }
        }
        for (i, &class) in classes.iter().enumerate() {
            let r = cube_stored[i];
            let (below, fill) = match class {
                Class::Below => (true, r[0]),
                Class::Above => (false, r[1]),
                _ => continue,
            };
            for_cube_points(&dims, cube_of(i, cubes), |p| match state[p] {
                1 => {}
                2 => {
                    vals[p] = if below {
                        vals[p].min(fill)
                    } else {
                        vals[p].max(fill)
                    }
                }
                _ => {
                    vals[p] = fill;
                    state[p] = 2;
                }
            });
        }
        let mut fi = 0;
        for (i, &class) in classes.iter().enumerate() {
            if class != Class::Flat {
                continue;
            }
            let m = means[fi];
            fi += 1;
            for_cube_points(&dims, cube_of(i, cubes), |p| match state[p] {
                1 | 2 => {}
                0 => {
                    vals[p] = m;
                    state[p] = 3;
                }
                s => {
                    vals[p] += m;
                    state[p] = s.saturating_add(1);
                }
            });
        }
        for (v, &s) in vals.iter_mut().zip(&state) {
            if s >= 4 {
                *v /= (s - 2) as f32;
            }
        }
        if state.contains(&0) {
            return Err(fmt_err("a lattice point belongs to no cube"));
        }
        match precision {
            Precision::F32 => Ordinates::F32(vals),
            Precision::F16 => {
                let mut h = try_with_capacity(npoints, "the f16 ordinates")?;
                h.extend(vals.iter().map(|&v| f16::from_f32(v)));
                if h.iter().any(|v| !v.is_finite()) {
                    return Err(fmt_err("a filled ordinate does not fit f16"));
                }
                Ordinates::F16(h)
            }
        }
    };

    let mut bt =
        BtVolume::from_ordinates(dims, refinement as usize, transform, ordinates, macrocell)?;

    // The stored range tables must agree with the ordinates.
    for (i, (s, c)) in cube_stored
        .iter()
        .zip(bt.cube_ranges().unwrap_or_default())
        .enumerate()
    {
        let ok = match culled
            .then(|| cull_class(*s, window, flat))
            .flatten()
            .filter(|_| mask[i / 8] & (1 << (i % 8)) == 0)
        {
            None => s == c,
            Some(Class::Below) => (c[1] as f64) < lo,
            Some(Class::Above) => (c[0] as f64) > hi,
            Some(_) => true,
        };
        if !ok {
            return Err(fmt_err(format!(
                "cube {:?}: stored range {s:?} does not agree with its ordinates {c:?}",
                cube_of(i, cubes)
            )));
        }
    }
    if !culled && macro_stored.as_slice() != bt.macro_ranges() {
        return Err(fmt_err(
            "stored macrocell ranges do not agree with the ordinates",
        ));
    }
    if culled {
        let flat_ranges = (0..ncubes)
            .filter(|&i| {
                mask[i / 8] & (1 << (i % 8)) == 0
                    && cull_class(cube_stored[i], window, flat) == Some(Class::Flat)
            })
            .map(|i| cube_stored[i])
            .collect();
        bt.set_kept_levels(KeptLevels {
            window: window.map(|w| [w.lo, w.hi]),
            flat: KeptLevels::merge_flat(flat_ranges),
        });
    }
    Ok((bt, meta))
}

/// Reads `n` ordinates of `precision` from `raw` (which holds exactly them).
fn read_ordinates(raw: &[u8], n: usize, precision: Precision) -> Result<Ordinates> {
    match precision {
        Precision::F32 => {
            let mut v: Vec<f32> = try_with_capacity(n, "the ordinates")?;
            v.extend(
                raw[..4 * n]
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            );
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(fmt_err(format!("stored ordinate {i} is not finite")));
            }
            Ok(Ordinates::F32(v))
        }
        Precision::F16 => {
            let mut v: Vec<f16> = try_with_capacity(n, "the ordinates")?;
            v.extend(
                raw[..2 * n]
                    .chunks_exact(2)
                    .map(|b| f16::from_bits(u16::from_le_bytes([b[0], b[1]]))),
            );
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(fmt_err(format!("stored ordinate {i} is not finite")));
            }
            Ok(Ordinates::F16(v))
        }
    }
}

/// Saves a BT Volume as a `.btv` file, atomically (temporary file in the same
/// directory, fsync, rename): a failed save leaves an existing file intact.
pub fn save_btv(
    path: impl AsRef<Path>,
    bt: &BtVolume,
    meta: &BtvMeta,
    opts: &SaveOptions,
) -> Result<()> {
    let path = path.as_ref();
    let bytes = encode(bt, meta, opts)?;
    write_atomic(path, |w: &mut dyn Write| {
        w.write_all(&bytes).map_err(|e| io_err(path, e))
    })
}

/// Loads a `.btv` file (one read of the whole file, then [`decode`]).
pub fn load_btv(path: impl AsRef<Path>) -> Result<(BtVolume, BtvMeta)> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    decode(&bytes).map_err(|e| match e {
        Error::Format(m) => Error::Format(escape(&format!("{}: {m}", path.display()))),
        Error::TooLarge(m) => Error::TooLarge(escape(&format!("{}: {m}", path.display()))),
        e => e,
    })
}
