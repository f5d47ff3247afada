//! NRRD (teem's "nearly raw raster data"): `.nrrd` with the data attached after the
//! header's blank line, or `.nhdr` naming a `data file`. Encodings raw, gzip and
//! ascii; every scalar type of [`DType`]; `spacings` (positive) or `space
//! directions` (axis-aligned, possibly flipped or permuted: the samples are reordered
//! so that every voxel keeps its place; rotated grids get a direction matrix); `space origin`;
//! `endian`; `line skip` and `byte skip` (-1 for raw). Three dimensions only. World
//! coordinates are the file's `space` (for `left-posterior-superior`, LPS as in ITK and
//! Slicer's files; for `right-anterior-superior`, RAS), unchanged.

use std::io::Write;
use std::path::Path;

use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;

use super::{
    axis_steps, bad, byte_count, check_spacing, decode_samples, encode_samples,
    finish_placed_volume, inflate_bounded, io_err, parse_ascii_samples, parse_numbers, raw_samples,
    read_detached, read_file, sample_count, sibling, split_field, unsupported, write_atomic,
    write_atomic_pair, DType, Endian, ReadOptions, Span, WriteOptions,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// Data encodings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Raw,
    Gzip,
    Ascii,
}

/// The fields of a NRRD header that matter here.
#[derive(Debug)]
struct Header {
    dtype: DType,
    dims: [usize; 3],
    /// World step along each index axis (`space directions`, or `spacings` on the axes).
    steps: [[f64; 3]; 3],
    origin: [f64; 3],
    encoding: Encoding,
    endian: Option<Endian>,
    data_file: Option<String>,
    line_skip: usize,
    byte_skip: i64,
    /// Offset of the attached data (after the blank line), if any.
    data_start: Option<usize>,
}

/// Maps a NRRD type name to a sample type.
fn parse_type(name: &str, t: &str) -> Result<DType> {
    Ok(match t {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => DType::U8,
        "signed char" | "int8" | "int8_t" => DType::I8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            DType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => DType::U16,
        "int" | "signed int" | "int32" | "int32_t" => DType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => DType::U32,
        "float" => DType::F32,
        "double" => DType::F64,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t"
        | "block" => {
            return Err(unsupported(
                name,
                format!("NRRD type '{t}' is not supported"),
            ))
        }
        _ => return Err(bad(name, format!("unknown NRRD type '{t}'"))),
    })
}

fn type_name(d: DType) -> &'static str {
    match d {
        DType::U8 => "uchar",
        DType::I8 => "signed char",
        DType::U16 => "ushort",
        DType::I16 => "short",
        DType::U32 => "uint",
        DType::I32 => "int",
        DType::F32 => "float",
        DType::F64 => "double",
    }
}

/// Parses `(a,b,c)` vectors and `none` entries of `space directions` / `space origin`.
fn parse_vectors(name: &str, field: &str, v: &str) -> Result<Vec<Option<Vec<f64>>>> {
    let mut out = Vec::new();
    let mut rest = v.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else if let Some(r) = rest.strip_prefix('(') {
            let Some(end) = r.find(')') else {
                return Err(bad(name, format!("field '{field}': unclosed '(' in '{v}'")));
            };
            let nums = r[..end]
                .split(',')
                .map(|t| {
                    t.trim().parse::<f64>().map_err(|_| {
                        bad(
                            name,
                            format!("field '{field}': '{}' is not a number", t.trim()),
                        )
                    })
                })
                .collect::<Result<Vec<f64>>>()?;
            out.push(Some(nums));
            rest = r[end + 1..].trim_start();
        } else {
            return Err(bad(name, format!("field '{field}': cannot parse '{v}'")));
        }
    }
    Ok(out)
}

/// Parses the header text; `bytes` is the whole (header or attached) file.
fn parse_header(name: &str, bytes: &[u8]) -> Result<Header> {
    let mut pos = 0usize;
    let next_line = |pos: &mut usize| -> Option<(String, bool)> {
        if *pos >= bytes.len() {
            return None;
        }
        let rest = &bytes[*pos..];
        let (line, ended) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => {
                *pos += i + 1;
                (&rest[..i], true)
            }
            None => {
                *pos = bytes.len();
                (rest, false)
            }
        };
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        Some((String::from_utf8_lossy(line).into_owned(), ended))
    };
    let Some((magic, _)) = next_line(&mut pos) else {
        return Err(bad(name, "empty file, not a NRRD"));
    };
    let version = magic
        .strip_prefix("NRRD000")
        .and_then(|v| v.parse::<u32>().ok())
        .filter(|_| magic.len() == 8);
    match version {
        Some(1..=5) => {}
        Some(v) => {
            return Err(unsupported(
                name,
                format!("NRRD format version {v} is newer than the 1..5 btvol reads"),
            ))
        }
        None => {
            return Err(bad(
                name,
                format!(
                    "not a NRRD file (first line '{}' is not NRRD000N)",
                    magic.chars().take(40).collect::<String>()
                ),
            ))
        }
    }
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut data_start = None;
    while let Some((line, ended)) = next_line(&mut pos) {
        if line.is_empty() {
            if ended {
                data_start = Some(pos);
            }
            break;
        }
        if line.starts_with('#') {
            continue;
        }
        if let Some((k, _)) = split_field(&line, ":=") {
            if !k.contains(':') {
                continue; // key/value pair: ignored
            }
        }
        let Some((k, v)) = split_field(&line, ": ").or_else(|| {
            // "key:" with an empty value
            line.strip_suffix(':').map(|k| (k.trim(), ""))
        }) else {
            return Err(bad(
                name,
                format!(
                    "header line '{}' is not a 'field: value' line",
                    line.chars().take(60).collect::<String>()
                ),
            ));
        };
        let k = k.to_ascii_lowercase();
        if fields.iter().any(|(f, _)| *f == k) {
            return Err(bad(name, format!("field '{k}' appears twice")));
        }
        fields.push((k, v.to_string()));
    }
    let get = |k: &str| fields.iter().find(|(f, _)| f == k).map(|(_, v)| v.as_str());
    let get2 = |a: &str, b: &str| get(a).or_else(|| get(b));
    let need = |k: &str| get(k).ok_or_else(|| bad(name, format!("required field '{k}' missing")));

    let dtype = parse_type(name, need("type")?)?;
    let dim: usize = need("dimension")?
        .parse()
        .map_err(|_| bad(name, "field 'dimension' is not a number"))?;
    if dim != 3 {
        return Err(unsupported(
            name,
            format!("dimension {dim}: btvol reads 3-dimensional NRRDs"),
        ));
    }
    let sizes = parse_numbers::<usize>(name, "sizes", need("sizes")?)?;
    let dims: [usize; 3] = sizes.as_slice().try_into().map_err(|_| {
        bad(
            name,
            format!("'sizes' has {} values for dimension 3", sizes.len()),
        )
    })?;

    let mut steps = axis_steps([1.0; 3]);
    let mut origin = [0.0f64; 3];
    if let Some(sd) = get("space dimension") {
        if sd.trim() != "3" {
            return Err(unsupported(
                name,
                format!("space dimension {sd} (btvol needs 3)"),
            ));
        }
    }
    if let Some(s) = get("spacings") {
        if get("space directions").is_some() {
            return Err(bad(name, "both 'spacings' and 'space directions' given"));
        }
        let v: Vec<&str> = s.split_whitespace().collect();
        if v.len() != 3 {
            return Err(bad(
                name,
                format!("'spacings' has {} values for dimension 3", v.len()),
            ));
        }
        let mut spacing = [1.0f64; 3];
        for (d, t) in v.iter().enumerate() {
            let x: f64 = t
                .parse()
                .map_err(|_| bad(name, format!("field 'spacings': '{t}' is not a number")))?;
            spacing[d] = x;
        }
        check_spacing(name, "field 'spacings':", spacing)?;
        steps = axis_steps(spacing);
    }
    if let Some(s) = get("space directions") {
        let v = parse_vectors(name, "space directions", s)?;
        if v.len() != 3 {
            return Err(bad(
                name,
                format!("'space directions' has {} entries for dimension 3", v.len()),
            ));
        }
        for (d, e) in v.iter().enumerate() {
            let Some(e) = e else {
                return Err(unsupported(
                    name,
                    format!("axis {d} has no space direction ('none')"),
                ));
            };
            if e.len() != 3 {
                return Err(bad(
                    name,
                    format!("space direction {d} has {} components", e.len()),
                ));
            }
            steps[d] = [e[0], e[1], e[2]];
        }
    }
    if let Some(s) = get("space origin") {
        let v = parse_vectors(name, "space origin", s)?;
        match v.as_slice() {
            [Some(o)] if o.len() == 3 => origin = [o[0], o[1], o[2]],
            _ => {
                return Err(bad(
                    name,
                    format!("'space origin' '{s}' is not one 3-vector"),
                ))
            }
        }
    }
    let encoding = match need("encoding")? {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        "ascii" | "text" | "txt" => Encoding::Ascii,
        e @ ("bzip2" | "bz2" | "hex" | "zrl") => {
            return Err(unsupported(
                name,
                format!("NRRD encoding '{e}' is not supported"),
            ))
        }
        e => return Err(bad(name, format!("unknown NRRD encoding '{e}'"))),
    };
    let endian = match get("endian") {
        None => None,
        Some("little") => Some(Endian::Little),
        Some("big") => Some(Endian::Big),
        Some(e) => return Err(bad(name, format!("unknown endian '{e}'"))),
    };
    let line_skip = match get2("line skip", "lineskip") {
        None => 0,
        Some(v) => v
            .parse::<usize>()
            .map_err(|_| bad(name, format!("'line skip' '{v}' is not a count")))?,
    };
    let byte_skip = match get2("byte skip", "byteskip") {
        None => 0,
        Some(v) => v
            .parse::<i64>()
            .ok()
            .filter(|&b| b >= -1)
            .ok_or_else(|| bad(name, format!("'byte skip' '{v}' must be -1 or a count")))?,
    };
    let data_file = get2("data file", "datafile").map(str::to_string);
    Ok(Header {
        dtype,
        dims,
        steps,
        origin,
        encoding,
        endian,
        data_file,
        line_skip,
        byte_skip,
        data_start,
    })
}

/// Reads a `.nrrd` or `.nhdr` file.
pub fn read_nrrd(path: &Path, opts: &ReadOptions) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode(
        &path.display().to_string(),
        &bytes,
        Some(path),
        opts.allow_outside_dir,
    )
}

/// Decodes NRRD bytes. `header_path` resolves a detached `data file` (which must lie
/// in its directory); with None a header that names one is an error. `name` names the
/// file in messages.
pub fn decode_nrrd(name: &str, bytes: &[u8], header_path: Option<&Path>) -> Result<SampledVolume> {
    decode(name, bytes, header_path, false)
}

fn decode(
    name: &str,
    bytes: &[u8],
    header_path: Option<&Path>,
    allow_outside_dir: bool,
) -> Result<SampledVolume> {
    let h = parse_header(name, bytes)?;
    let n = sample_count(name, h.dims)?;
    let need = byte_count(name, n, h.dtype)?;
    let external;
    let (data, dname): (&[u8], String) = match &h.data_file {
        Some(f) => {
            // Raw data without skipped lines: only the bytes the header needs.
            let span = match (h.encoding, h.line_skip, h.byte_skip) {
                (Encoding::Raw, 0, -1) => Span::Tail(need as u64),
                (Encoding::Raw, 0, s) => Span::Head((s as u64).saturating_add(need as u64)),
                _ => Span::All,
            };
            let (bytes, dname) =
                read_detached(name, header_path, ("data file", f), span, allow_outside_dir)?;
            external = bytes;
            (&external, dname)
        }
        None => match h.data_start {
            Some(s) => (&bytes[s..], name.to_string()),
            None => {
                return Err(bad(
                    name,
                    "header does not end with a blank line and names no data file",
                ))
            }
        },
    };
    let dn = dname.as_str();
    let mut data = data;
    for _ in 0..h.line_skip {
        match data.iter().position(|&b| b == b'\n') {
            Some(i) => data = &data[i + 1..],
            None => {
                return Err(bad(
                    dn,
                    format!("data ends within the {} lines to skip", h.line_skip),
                ))
            }
        }
    }
    let endian = match (h.endian, h.dtype.size(), h.encoding) {
        (Some(e), _, _) => e,
        (None, 1, _) | (None, _, Encoding::Ascii) => Endian::Little,
        (None, _, _) => {
            return Err(bad(name, "field 'endian' is required for multi-byte types"));
        }
    };
    let values = match h.encoding {
        Encoding::Raw => raw_samples(
            dn,
            data,
            ("byte skip", h.byte_skip),
            h.dims,
            h.dtype,
            endian,
        )?,
        Encoding::Gzip => {
            if h.byte_skip < 0 {
                return Err(bad(name, "'byte skip: -1' is only valid with raw encoding"));
            }
            let skip =
                usize::try_from(h.byte_skip).map_err(|_| bad(name, "'byte skip' too large"))?;
            let total = skip
                .checked_add(need)
                .ok_or_else(|| bad(name, "'byte skip' too large"))?;
            let raw = inflate_bounded(dn, MultiGzDecoder::new(data), data.len(), total)?;
            decode_samples(dn, &raw[skip..], n, h.dtype, endian)?
        }
        Encoding::Ascii => parse_ascii_samples(dn, data, n)?,
    };
    finish_placed_volume(name, "space directions", values, h.dims, h.steps, h.origin)
}

/// The header text for `volume` (ends with the blank line when attached).
fn header_text(volume: &SampledVolume, opts: &WriteOptions, data_file: Option<&str>) -> String {
    let [nx, ny, nz] = volume.dims();
    let t = volume.transform();
    let s = t.spacing;
    let o = t.origin;
    let mut h = String::from("NRRD0004\n# written by btvol\n");
    h += &format!("type: {}\n", type_name(opts.dtype));
    h += "dimension: 3\nspace dimension: 3\n";
    h += &format!("sizes: {nx} {ny} {nz}\n");
    if t.is_axis_aligned() {
        h += &format!(
            "space directions: ({:?},0,0) (0,{:?},0) (0,0,{:?})\n",
            s[0], s[1], s[2]
        );
    } else {
        // Column a of the direction matrix times the spacing along index axis a.
        let d = t.direction;
        let v: Vec<String> = (0..3)
            .map(|a| {
                let c = [d[0][a] * s[a], d[1][a] * s[a], d[2][a] * s[a]];
                format!("({:?},{:?},{:?})", c[0], c[1], c[2])
            })
            .collect();
        h += &format!("space directions: {}\n", v.join(" "));
    }
    h += &format!("space origin: ({:?},{:?},{:?})\n", o[0], o[1], o[2]);
    h += "kinds: space space space\n";
    h += match opts.endian {
        Endian::Little => "endian: little\n",
        Endian::Big => "endian: big\n",
    };
    h += if opts.compress {
        "encoding: gzip\n"
    } else {
        "encoding: raw\n"
    };
    match data_file {
        Some(f) => h += &format!("data file: {f}\n"),
        None => h += "\n",
    }
    h
}

/// The data bytes as written (gzip-compressed when asked).
fn data_bytes(volume: &SampledVolume, opts: &WriteOptions) -> Result<Vec<u8>> {
    let raw = encode_samples(volume, opts.dtype, opts.endian)?;
    if !opts.compress {
        return Ok(raw);
    }
    let mut e = GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(&raw)?;
    Ok(e.finish()?)
}

/// Writes `volume` as NRRD: attached data for `.nrrd`; for any other name (`.nhdr`)
/// a detached header naming `<stem>.raw` (or `<stem>.raw.gz`) beside it.
pub fn write_nrrd(path: &Path, volume: &SampledVolume, opts: &WriteOptions) -> Result<()> {
    let data = data_bytes(volume, opts)?;
    let attached = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("nrrd"));
    if attached {
        let h = header_text(volume, opts, None);
        return write_atomic(path, |w: &mut dyn Write| {
            w.write_all(h.as_bytes())
                .and_then(|_| w.write_all(&data))
                .map_err(|e| io_err(path, e))
        });
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "data".into());
    let file = format!("{stem}.{}", if opts.compress { "raw.gz" } else { "raw" });
    let dpath = sibling(path, &file);
    let h = header_text(volume, opts, Some(&file));
    write_atomic_pair((&dpath, &data), (path, h.as_bytes()))
}
