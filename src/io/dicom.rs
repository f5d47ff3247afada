//! DICOM series (CT, MR, ...: one single-frame image per file), read with dicom-rs.
//!
//! The input is a directory (its one series; several series are an error that lists
//! them) or one file of a series (the files of that series in its directory). Files
//! that are not DICOM images (DICOMDIR, reports, other files) are skipped; symbolic
//! links leading out of the directory are skipped unless
//! [`ReadOptions::allow_outside_dir`], and only regular files are opened.
//!
//! Slices are sorted by their Image Position (Patient) along the slice normal (the
//! cross product of the Image Orientation (Patient) row and column directions), never
//! by file name or Instance Number. They must share rows, columns, Pixel Spacing and
//! orientation, lie on one line and be evenly spaced (within 1% of the gap): a
//! missing slice, two acquisitions in one series or a gantry-tilted stack is an error
//! that says so. Pixel values go through the Modality LUT (Rescale Slope and
//! Intercept: Hounsfield units for CT). The world is DICOM's patient coordinates (LPS:
//! x towards the patient's left, y posterior, z superior, in mm); the placement is
//! [`super::finish_placed_volume`]'s (flipped and permuted axes reordered, oblique
//! slices kept with a direction matrix). Transfer syntaxes: native (implicit and explicit VR, either
//! endian), RLE lossless, JPEG baseline, extended and lossless; JPEG 2000, JPEG-LS and
//! deflated data sets are refused with their names.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use dicom_dictionary_std::tags;
use dicom_object::file::ReadPreamble;
use dicom_object::{DefaultDicomObject, OpenFileOptions, Tag};
use dicom_pixeldata::PixelDecoder;
use rayon::prelude::*;

use super::{bad, check_samples_memory, finish_placed_volume, io_err, sample_count, ReadOptions};
use crate::error::{try_with_capacity, Error, Result};
use crate::volume::SampledVolume;

/// Relative tolerance of the slice gaps (and of the slices' offsets from their line).
const GAP_TOLERANCE: f64 = 0.01;

/// Tolerance of the orientation cosines (unit length, orthogonality, equal in every
/// slice): headers round them to a few digits.
const COSINE_TOLERANCE: f64 = 1e-3;

/// Whether `path` starts like a DICOM Part 10 file (the `DICM` magic after the
/// 128-byte preamble): how files without the `.dcm` extension are recognised.
pub(crate) fn is_dicom_file(path: &Path) -> bool {
    use std::io::Read;
    let Ok((mut f, len)) = super::open_regular(path) else {
        return false;
    };
    let mut head = [0u8; 132];
    len >= 132 && f.read_exact(&mut head).is_ok() && &head[128..] == b"DICM"
}

/// One slice's header: what sorting, checking and placing need.
#[derive(Debug)]
struct Slice {
    path: PathBuf,
    series: String,
    description: String,
    rows: usize,
    columns: usize,
    /// Row spacing (between rows, along the column direction), column spacing.
    pixel_spacing: [f64; 2],
    /// Row direction (increasing column index), column direction (increasing row).
    orientation: [[f64; 3]; 2],
    position: [f64; 3],
}

/// Reads the DICOM series at `path` (a directory or one file of the series).
pub(crate) fn read_dicom(path: &Path, opts: &ReadOptions) -> Result<SampledVolume> {
    let name = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| io_err(path, e))?;
    let (dir, wanted) = if meta.is_dir() {
        (path.to_path_buf(), None)
    } else {
        let first = read_header(path)?.ok_or_else(|| {
            bad(
                &name,
                "not a DICOM image (no Rows, Columns or pixel geometry)",
            )
        })?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        (dir, Some(first.series))
    };
    let mut slices = Vec::new();
    // DICOM files whose header btvol could not use: named in any error that follows
    // (a slice of the series among them would explain a gap).
    let mut skipped: Vec<Error> = Vec::new();
    for file in series_candidates(&dir, opts)? {
        // A file that is not DICOM, or not an image, is not part of any series.
        match read_header(&file) {
            Ok(Some(s)) if wanted.as_ref().is_none_or(|w| *w == s.series) => slices.push(s),
            Ok(_) => {}
            Err(e) if is_dicom_file(&file) => skipped.push(e),
            Err(_) => {}
        }
    }
    let result = if slices.is_empty() {
        Err(bad(&name, "no DICOM images found"))
    } else if wanted.is_none() {
        one_series(&name, &slices).and_then(|()| read_slices(&name, slices))
    } else {
        read_slices(&name, slices)
    };
    result.map_err(|e| match skipped.first() {
        None => e,
        Some(first) => with_note(
            e,
            &format!(
                " ({} DICOM file{} skipped, e.g. {first})",
                skipped.len(),
                if skipped.len() == 1 { "" } else { "s" }
            ),
        ),
    })
}

/// `e` with `note` appended to its message (same kind).
fn with_note(e: Error, note: &str) -> Error {
    match e {
        Error::InvalidArgument(m) => Error::InvalidArgument(m + note),
        Error::Format(m) => Error::Format(m + note),
        Error::Unsupported(m) => Error::Unsupported(m + note),
        other => other,
    }
}

/// The regular files of `dir` that may be slices, in name order.
fn series_candidates(dir: &Path, opts: &ReadOptions) -> Result<Vec<PathBuf>> {
    let canonical_dir = dir.canonicalize().map_err(|e| io_err(dir, e))?;
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| io_err(dir, e))? {
        let entry = entry.map_err(|e| io_err(dir, e))?;
        let p = entry.path();
        // Follows symbolic links; FIFOs, devices and directories are never opened.
        let Ok(meta) = std::fs::metadata(&p) else {
            continue;
        };
        if !meta.is_file() {
            continue;
        }
        if !opts.allow_outside_dir {
            let inside = p
                .canonicalize()
                .ok()
                .and_then(|c| c.parent().map(|d| d == canonical_dir))
                .unwrap_or(false);
            if !inside {
                continue;
            }
        }
        files.push(p);
    }
    files.sort();
    Ok(files)
}

/// Fails, listing the series, unless `slices` are of one series.
fn one_series(name: &str, slices: &[Slice]) -> Result<()> {
    let mut series: Vec<(&str, &str, usize)> = Vec::new();
    for s in slices {
        match series.iter_mut().find(|(uid, _, _)| *uid == s.series) {
            Some(entry) => entry.2 += 1,
            None => series.push((&s.series, &s.description, 1)),
        }
    }
    if series.len() == 1 {
        return Ok(());
    }
    let list: Vec<String> = series
        .iter()
        .map(|(uid, desc, n)| {
            let desc = if desc.is_empty() {
                "no description"
            } else {
                desc
            };
            format!("{uid} ({desc}, {n} files)")
        })
        .collect();
    Err(Error::InvalidArgument(super::escape(&format!(
        "{name}: {} series in this directory: {}; give one file of the series to read it",
        series.len(),
        list.join(", ")
    ))))
}

/// Parses a DICOM Part 10 file (up to its pixel data when `header_only`) from its bytes,
/// after [`check_lengths`], without panicking on hostile input.
fn parse(path: &Path, header_only: bool) -> Result<DefaultDicomObject> {
    let name = path.display().to_string();
    // 132 bytes first: a large file beside the series is not read to be refused.
    if !is_dicom_file(path) {
        return Err(bad(
            &name,
            "not a DICOM file (no DICM after the 128-byte preamble)",
        ));
    }
    let bytes = super::read_file(path)?;
    let body = match bytes.get(128..132) {
        Some(b"DICM") => &bytes[128..],
        _ => {
            return Err(bad(
                &name,
                "not a DICOM file (no DICM after the 128-byte preamble)",
            ))
        }
    };
    check_lengths(&name, body)?;
    let opened = catch_unwind(AssertUnwindSafe(|| {
        let opts = OpenFileOptions::new().read_preamble(ReadPreamble::Never);
        let opts = if header_only {
            opts.read_until(tags::PIXEL_DATA)
        } else {
            opts
        };
        opts.from_reader(body)
    }));
    match opened {
        Ok(Ok(obj)) => Ok(obj),
        Ok(Err(e)) => Err(bad(&name, format!("not a DICOM file btvol can read: {e}"))),
        Err(_) => Err(bad(&name, "malformed DICOM file (the parser gave up)")),
    }
}

/// Value lengths above this mean "undefined" (sequences, items, encapsulated pixels).
const UNDEFINED: u32 = 0xFFFF_FFFF;

/// Fails unless every length a DICOM file declares (from `DICM` on) fits in the bytes
/// after it. dicom-rs allocates a value's declared length before reading it, so this
/// keeps a corrupt 1 kB file from asking for 4 GB. Walks every element, into
/// sequences and items; skips encapsulated pixel fragments; VRs of implicit-VR data
/// come from the standard dictionary (sequences are walked into, as the parser does).
fn check_lengths(name: &str, b: &[u8]) -> Result<()> {
    use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry};
    let truncated = |at: usize| bad(name, format!("truncated at byte {at} of the data set"));
    let u16_at = |p: usize, little: bool| -> Result<u16> {
        let w: [u8; 2] = b
            .get(p..p + 2)
            .ok_or_else(|| truncated(p))?
            .try_into()
            .unwrap();
        Ok(if little {
            u16::from_le_bytes(w)
        } else {
            u16::from_be_bytes(w)
        })
    };
    let u32_at = |p: usize, little: bool| -> Result<u32> {
        let w: [u8; 4] = b
            .get(p..p + 4)
            .ok_or_else(|| truncated(p))?
            .try_into()
            .unwrap();
        Ok(if little {
            u32::from_le_bytes(w)
        } else {
            u32::from_be_bytes(w)
        })
    };
    // Meta group 0002: explicit VR little endian, whatever the data set's syntax.
    let mut pos = 4;
    let mut syntax = String::new();
    let (mut explicit, mut little) = (true, true);
    let mut in_pixels = false;
    let mut in_meta = true;
    while pos < b.len() {
        let group = u16_at(pos, little)?;
        if in_meta && group != 0x0002 {
            in_meta = false;
            let ts = syntax.trim_end_matches(['\0', ' ']);
            match ts {
                "1.2.840.10008.1.2" => (explicit, little) = (false, true),
                "1.2.840.10008.1.2.2" => (explicit, little) = (true, false),
                "1.2.840.10008.1.2.1.99" => {
                    return Err(super::unsupported(
                        name,
                        "a deflated DICOM data set (transfer syntax 1.2.840.10008.1.2.1.99)",
                    ))
                }
                _ => {}
            }
            continue;
        }
        let element = u16_at(pos + 2, little)?;
        if group == 0xFFFE {
            // Item, item delimiter, sequence delimiter: tag and a 4-byte length.
            let len = u32_at(pos + 4, little)?;
            pos += 8;
            match element {
                0xE000 if in_pixels => {
                    let rest = b.len() - pos;
                    if len == UNDEFINED || len as usize > rest {
                        return Err(bad(
                            name,
                            format!("a pixel data fragment declares {len} bytes, {rest} remain"),
                        ));
                    }
                    pos += len as usize;
                }
                0xE0DD => in_pixels = false,
                _ => {} // items: walked into
            }
            continue;
        }
        let (len, header, sequence) = if explicit {
            // PS3.5 7.1.2: these VRs have a 2-byte length; every other, an unknown
            // one too (read as UN, as dicom-rs does), a 4-byte length after 2 reserved.
            let vr = b.get(pos + 4..pos + 6).ok_or_else(|| truncated(pos))?;
            const SHORT: [&[u8; 2]; 21] = [
                b"AE", b"AS", b"AT", b"CS", b"DA", b"DS", b"DT", b"FL", b"FD", b"IS", b"LO", b"LT",
                b"PN", b"SH", b"SL", b"SS", b"ST", b"TM", b"UI", b"UL", b"US",
            ];
            if SHORT.iter().any(|s| &s[..] == vr) {
                (u32::from(u16_at(pos + 6, little)?), 8, false)
            } else {
                // An undefined length on another VR (UN after anonymisation, say) is
                // a sequence to dicom-rs, read on in the same syntax: walked into below.
                let len = u32_at(pos + 8, little)?;
                (len, 12, vr == b"SQ")
            }
        } else {
            let tag = Tag(group, element);
            let sq = dicom_dictionary_std::StandardDataDictionary
                .by_tag(tag)
                .is_some_and(|e| e.vr().relaxed() == dicom_core::VR::SQ);
            (u32_at(pos + 4, little)?, 8, sq)
        };
        pos += header;
        if len == UNDEFINED {
            // A sequence (walked into) or encapsulated pixel data (fragments skipped).
            in_pixels = (group, element) == (0x7FE0, 0x0010);
            continue;
        }
        if sequence {
            continue; // a sequence of defined length: its items are walked into
        }
        let rest = b.len() - pos.min(b.len());
        if len as usize > rest {
            return Err(bad(
                name,
                format!(
                    "element ({group:04X},{element:04X}) declares {len} bytes, {rest} remain \
                     (truncated or corrupt)"
                ),
            ));
        }
        if in_meta && (group, element) == (0x0002, 0x0010) {
            syntax = String::from_utf8_lossy(&b[pos..pos + len as usize]).into_owned();
        }
        pos += len as usize;
    }
    Ok(())
}

/// The slice header of an image file; `None` for a DICOM file that is not an image.
fn read_header(path: &Path) -> Result<Option<Slice>> {
    let name = path.display().to_string();
    let obj = parse(path, true)?;
    let has = |t: Tag| obj.element_opt(t).ok().flatten().is_some();
    if !has(tags::ROWS) || !has(tags::COLUMNS) {
        return Ok(None);
    }
    let text = |t: Tag| {
        obj.element_opt(t)
            .ok()
            .flatten()
            .and_then(|e| e.to_str().ok())
            .map(|s| s.trim().to_string())
            .unwrap_or_default()
    };
    let numbers = |t: Tag, what: &str, n: usize| -> Result<Vec<f64>> {
        let e = obj
            .element_opt(t)
            .ok()
            .flatten()
            .ok_or_else(|| bad(&name, format!("no {what}: btvol cannot place the slice")))?;
        let v = e
            .to_multi_float64()
            .map_err(|err| bad(&name, format!("{what}: {err}")))?;
        if v.len() != n || v.iter().any(|x| !x.is_finite()) {
            return Err(bad(
                &name,
                format!("{what} must be {n} finite numbers, got {v:?}"),
            ));
        }
        Ok(v)
    };
    let int = |t: Tag, what: &str| -> Result<usize> {
        obj.element(t)
            .ok()
            .and_then(|e| e.to_int::<u32>().ok())
            .map(|v| v as usize)
            .ok_or_else(|| bad(&name, format!("{what} is not a number")))
    };
    let rows = int(tags::ROWS, "Rows")?;
    let columns = int(tags::COLUMNS, "Columns")?;
    if rows == 0 || columns == 0 {
        return Err(bad(&name, format!("an image of {columns} x {rows} pixels")));
    }
    if has(tags::NUMBER_OF_FRAMES) && int(tags::NUMBER_OF_FRAMES, "Number of Frames")? > 1 {
        return Err(super::unsupported(
            &name,
            "a multi-frame DICOM image (enhanced CT/MR): btvol reads series of single-frame \
             images",
        ));
    }
    if has(tags::SAMPLES_PER_PIXEL) && int(tags::SAMPLES_PER_PIXEL, "Samples per Pixel")? != 1 {
        return Err(super::unsupported(
            &name,
            "a colour DICOM image: btvol reads one sample per pixel",
        ));
    }
    // What the pixel decoder trusts (its lookup table has 2^Bits Stored entries):
    // 8 or 16 bits per sample, the stored bits within them, signed or unsigned.
    let allocated = int(tags::BITS_ALLOCATED, "Bits Allocated")?;
    let stored = int(tags::BITS_STORED, "Bits Stored")?;
    let high = int(tags::HIGH_BIT, "High Bit")?;
    let representation = int(tags::PIXEL_REPRESENTATION, "Pixel Representation")?;
    if !matches!(allocated, 8 | 16) {
        return Err(super::unsupported(
            &name,
            format!("{allocated} bits per sample (btvol reads 8 and 16)"),
        ));
    }
    if stored == 0 || stored > allocated || high >= allocated || high + 1 < stored {
        return Err(bad(
            &name,
            format!(
                "Bits Stored {stored} and High Bit {high} do not fit Bits Allocated {allocated}"
            ),
        ));
    }
    if representation > 1 {
        return Err(bad(
            &name,
            format!("Pixel Representation {representation} (0 unsigned, 1 signed)"),
        ));
    }
    let ps = numbers(tags::PIXEL_SPACING, "Pixel Spacing", 2)?;
    let iop = numbers(
        tags::IMAGE_ORIENTATION_PATIENT,
        "Image Orientation (Patient)",
        6,
    )?;
    let ipp = numbers(tags::IMAGE_POSITION_PATIENT, "Image Position (Patient)", 3)?;
    let r = [iop[0], iop[1], iop[2]];
    let c = [iop[3], iop[4], iop[5]];
    if (norm(r) - 1.0).abs() > COSINE_TOLERANCE
        || (norm(c) - 1.0).abs() > COSINE_TOLERANCE
        || dot(r, c).abs() > COSINE_TOLERANCE
    {
        return Err(bad(
            &name,
            format!("Image Orientation (Patient) {iop:?} is not two orthogonal unit directions"),
        ));
    }
    super::check_spacing(&name, "Pixel Spacing", [ps[0], ps[1], 1.0])?;
    Ok(Some(Slice {
        path: path.to_path_buf(),
        series: text(tags::SERIES_INSTANCE_UID),
        description: text(tags::SERIES_DESCRIPTION),
        rows,
        columns,
        pixel_spacing: [ps[0], ps[1]],
        orientation: [r, c],
        position: [ipp[0], ipp[1], ipp[2]],
    }))
}

/// Checks, sorts and stacks the slices of one series into a placed volume.
fn read_slices(name: &str, mut slices: Vec<Slice>) -> Result<SampledVolume> {
    let first = &slices[0];
    let (rows, columns, ps, [r, c]) = (
        first.rows,
        first.columns,
        first.pixel_spacing,
        first.orientation,
    );
    for s in &slices {
        let same_orientation = (0..3).all(|a| {
            (s.orientation[0][a] - r[a]).abs() <= COSINE_TOLERANCE
                && (s.orientation[1][a] - c[a]).abs() <= COSINE_TOLERANCE
        });
        let same_spacing =
            (0..2).all(|a| (s.pixel_spacing[a] - ps[a]).abs() <= 1e-6 * ps[a].abs().max(1.0));
        if s.rows != rows || s.columns != columns || !same_orientation || !same_spacing {
            return Err(bad(
                name,
                format!(
                    "{} differs from {} in size, Pixel Spacing or orientation: one series is \
                     one grid",
                    s.path.display(),
                    first.path.display()
                ),
            ));
        }
    }
    if slices.len() < 2 {
        return Err(bad(
            name,
            "one slice: a volume needs at least 2 (is the rest of the series in this \
             directory?)",
        ));
    }
    let normal = cross(r, c);
    slices.sort_by(|a, b| dot(a.position, normal).total_cmp(&dot(b.position, normal)));
    let depth: Vec<f64> = slices.iter().map(|s| dot(s.position, normal)).collect();
    let n = slices.len();
    let mean_gap = (depth[n - 1] - depth[0]) / (n - 1) as f64;
    for (i, pair) in depth.windows(2).enumerate() {
        let gap = pair[1] - pair[0];
        if gap <= GAP_TOLERANCE * ps[0].min(ps[1]) {
            return Err(bad(
                name,
                format!(
                    "{} and {} lie at the same position: a series with several acquisitions, \
                     echoes or phases (btvol reads one volume; split the series)",
                    slices[i].path.display(),
                    slices[i + 1].path.display()
                ),
            ));
        }
        if (gap - mean_gap).abs() > GAP_TOLERANCE * mean_gap {
            return Err(bad(
                name,
                format!(
                    "slices are not evenly spaced: {gap:.4} mm between {} and {}, {mean_gap:.4} \
                     mm on average (a missing slice?)",
                    slices[i].path.display(),
                    slices[i + 1].path.display()
                ),
            ));
        }
    }
    // The slice step as a vector; every slice on the line through the first.
    let p0 = slices[0].position;
    let step: [f64; 3] =
        std::array::from_fn(|a| (slices[n - 1].position[a] - p0[a]) / (n - 1) as f64);
    // Along the normal: a stack sheared against its slices (gantry tilt) is no grid
    // btvol places.
    let sideways = norm(std::array::from_fn(|a| step[a] - mean_gap * normal[a]));
    if sideways > GAP_TOLERANCE * mean_gap {
        return Err(super::unsupported(
            name,
            format!(
                "the slices are sheared against their planes by {:.2} degrees (a gantry \
                 tilt): btvol reads stacks whose slices follow their normal (resample the \
                 series first)",
                sideways.atan2(mean_gap).to_degrees()
            ),
        ));
    }
    for (k, s) in slices.iter().enumerate() {
        let off = norm(std::array::from_fn(|a| {
            s.position[a] - (p0[a] + k as f64 * step[a])
        }));
        if off > GAP_TOLERANCE * mean_gap {
            return Err(bad(
                name,
                format!(
                    "{} lies {off:.4} mm off the line of the other slices' positions",
                    s.path.display()
                ),
            ));
        }
    }
    let dims = [columns, rows, n];
    let count = sample_count(name, dims)?;
    check_samples_memory(name, count)?;
    let mut values: Vec<f32> = try_with_capacity(count, "the DICOM samples")?;
    values.resize(count, 0.0);
    values
        .par_chunks_mut(rows * columns)
        .zip(slices.par_iter())
        .try_for_each(|(out, s)| decode_slice(s, out))?;
    let steps = [r.map(|x| x * ps[1]), c.map(|x| x * ps[0]), step];
    finish_placed_volume(name, "Image Orientation (Patient)", values, dims, steps, p0)
}

/// Decodes one slice's pixels, through the Modality LUT, into `out` (x fastest).
fn decode_slice(s: &Slice, out: &mut [f32]) -> Result<()> {
    let name = s.path.display().to_string();
    let obj = parse(&s.path, false)?;
    let decoded = catch_unwind(AssertUnwindSafe(|| -> Result<Vec<f32>> {
        let ts = obj
            .meta()
            .transfer_syntax()
            .trim_end_matches('\0')
            .to_string();
        let pixels = obj.decode_pixel_data().map_err(|e| {
            super::unsupported(
                &name,
                format!("cannot decode its pixel data (transfer syntax {ts}): {e}"),
            )
        })?;
        pixels
            .to_vec_frame::<f32>(0)
            .map_err(|e| bad(&name, format!("pixel data: {e}")))
    }));
    let v = match decoded {
        Ok(r) => r?,
        Err(_) => return Err(bad(&name, "malformed pixel data (the decoder gave up)")),
    };
    if v.len() != out.len() {
        return Err(bad(
            &name,
            format!(
                "{} pixels decoded, {} x {} = {} expected",
                v.len(),
                s.columns,
                s.rows,
                out.len()
            ),
        ));
    }
    out.copy_from_slice(&v);
    Ok(())
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
