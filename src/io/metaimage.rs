//! MetaImage (ITK's MetaIO): `.mha` with the data after `ElementDataFile = LOCAL`,
//! or `.mhd` naming a data file. `NDims = 3`, `DimSize`, `ElementSpacing` (or
//! `ElementSize`), `Offset` (or `Origin`, `Position`), `ElementType` (`MET_CHAR`,
//! `MET_UCHAR`, `MET_SHORT`, `MET_USHORT`, `MET_INT`, `MET_UINT`, `MET_FLOAT`,
//! `MET_DOUBLE`), `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`, `CompressedData`
//! (zlib), `HeaderSize` (-1: data at the end of the data file), `BinaryData = False`
//! (ASCII samples). `TransformMatrix` (the direction of index axis `a` as values
//! `3a..3a+3`, as ITK writes it) may flip or permute the axes: the samples are
//! reordered so that every voxel keeps its place; rotated grids get a direction matrix. World
//! coordinates are the file's (LPS for ITK's files; `AnatomicalOrientation` is not
//! read).

use std::io::Write;
use std::path::Path;

use flate2::read::ZlibDecoder;
use flate2::write::ZlibEncoder;

use super::{
    axis_steps, bad, byte_count, check_spacing, decode_samples, encode_samples,
    finish_placed_volume, inflate_bounded, io_err, parse_ascii_samples, parse_numbers, parse_three,
    raw_samples, read_detached, read_file, sample_count, sibling, split_field, unsupported,
    write_atomic, write_atomic_pair, DType, Endian, ReadOptions, Span, WriteOptions,
};
use crate::error::Result;
use crate::volume::SampledVolume;

fn parse_type(name: &str, t: &str) -> Result<DType> {
    Ok(match t {
        "MET_UCHAR" => DType::U8,
        "MET_CHAR" => DType::I8,
        "MET_USHORT" => DType::U16,
        "MET_SHORT" => DType::I16,
        "MET_UINT" => DType::U32,
        "MET_INT" => DType::I32,
        "MET_FLOAT" => DType::F32,
        "MET_DOUBLE" => DType::F64,
        t if t.starts_with("MET_") => {
            return Err(unsupported(
                name,
                format!("ElementType {t} is not supported"),
            ))
        }
        t => return Err(bad(name, format!("unknown ElementType '{t}'"))),
    })
}

fn type_name(d: DType) -> &'static str {
    match d {
        DType::U8 => "MET_UCHAR",
        DType::I8 => "MET_CHAR",
        DType::U16 => "MET_USHORT",
        DType::I16 => "MET_SHORT",
        DType::U32 => "MET_UINT",
        DType::I32 => "MET_INT",
        DType::F32 => "MET_FLOAT",
        DType::F64 => "MET_DOUBLE",
    }
}

fn parse_bool(name: &str, k: &str, v: &str) -> Result<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(bad(
            name,
            format!("field '{k}': '{v}' is not True or False"),
        )),
    }
}

/// Reads a `.mha` or `.mhd` file.
pub fn read_metaimage(path: &Path, opts: &ReadOptions) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode(
        &path.display().to_string(),
        &bytes,
        Some(path),
        opts.allow_outside_dir,
    )
}

/// Decodes MetaImage bytes. `header_path` resolves a detached data file (which must
/// lie in its directory); with None a header that names one is an error. `name` names
/// the file in messages.
pub fn decode_metaimage(
    name: &str,
    bytes: &[u8],
    header_path: Option<&Path>,
) -> Result<SampledVolume> {
    decode(name, bytes, header_path, false)
}

fn decode(
    name: &str,
    bytes: &[u8],
    header_path: Option<&Path>,
    allow_outside_dir: bool,
) -> Result<SampledVolume> {
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut pos = 0usize;
    let mut data_start = None;
    let mut data_file = None;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        let (line, ended) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], true),
            None => (rest, false),
        };
        pos += line.len() + usize::from(ended);
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        let line = String::from_utf8_lossy(line);
        if line.trim().is_empty() {
            continue;
        }
        let Some((k, v)) = split_field(&line, "=") else {
            return Err(bad(
                name,
                format!(
                    "header line '{}' is not a 'Key = Value' line",
                    line.chars().take(60).collect::<String>()
                ),
            ));
        };
        if fields.is_empty()
            && !k.eq_ignore_ascii_case("ObjectType")
            && !k.eq_ignore_ascii_case("NDims")
        {
            return Err(bad(
                name,
                format!("not a MetaImage header (starts with '{k}', not ObjectType or NDims)"),
            ));
        }
        let k = k.to_ascii_lowercase();
        if fields.iter().any(|(f, _)| *f == k) {
            return Err(bad(name, format!("field '{k}' appears twice")));
        }
        if k == "elementdatafile" {
            data_file = Some(v.to_string());
            if ended {
                data_start = Some(pos);
            }
            break;
        }
        fields.push((k, v.to_string()));
    }
    let get = |k: &str| fields.iter().find(|(f, _)| f == k).map(|(_, v)| v.as_str());
    let need = |k: &str| get(k).ok_or_else(|| bad(name, format!("required field '{k}' missing")));
    let Some(data_file) = data_file else {
        return Err(bad(name, "header has no ElementDataFile line"));
    };
    if let Some(o) = get("objecttype") {
        if !o.eq_ignore_ascii_case("Image") {
            return Err(unsupported(
                name,
                format!("ObjectType '{o}' is not an Image"),
            ));
        }
    }
    let ndims: usize = need("ndims")?
        .parse()
        .map_err(|_| bad(name, "field 'NDims' is not a number"))?;
    if ndims != 3 {
        return Err(unsupported(
            name,
            format!("NDims = {ndims}: btvol reads 3-D images"),
        ));
    }
    let dims = parse_three::<usize>(name, "DimSize", need("dimsize")?)?;
    let dtype = parse_type(name, need("elementtype")?)?;
    if let Some(c) = get("elementnumberofchannels") {
        if c.trim() != "1" {
            return Err(unsupported(
                name,
                format!("{c} channels per element (btvol reads 1)"),
            ));
        }
    }
    let spacing = match get("elementspacing").or_else(|| get("elementsize")) {
        Some(v) => parse_three::<f64>(name, "ElementSpacing", v)?,
        None => [1.0; 3],
    };
    check_spacing(name, "ElementSpacing", spacing)?;
    let origin = match get("offset")
        .or_else(|| get("origin"))
        .or_else(|| get("position"))
    {
        Some(v) => parse_three::<f64>(name, "Offset", v)?,
        None => [0.0; 3],
    };
    // ITK writes the direction of index axis a as values 3a..3a+3.
    let mut steps = axis_steps(spacing);
    if let Some(m) = get("transformmatrix") {
        let m = parse_numbers::<f64>(name, "TransformMatrix", m)?;
        if m.len() != 9 {
            return Err(bad(
                name,
                format!("TransformMatrix has {} values, not 9", m.len()),
            ));
        }
        steps = std::array::from_fn(|a| std::array::from_fn(|k| m[3 * a + k] * spacing[a]));
    }
    let msb = match get("binarydatabyteordermsb").or_else(|| get("elementbyteordermsb")) {
        Some(v) => parse_bool(name, "BinaryDataByteOrderMSB", v)?,
        None => false,
    };
    let endian = if msb { Endian::Big } else { Endian::Little };
    let binary = match get("binarydata") {
        Some(v) => parse_bool(name, "BinaryData", v)?,
        None => true,
    };
    let compressed = match get("compresseddata") {
        Some(v) => parse_bool(name, "CompressedData", v)?,
        None => false,
    };
    let compressed_size = match get("compresseddatasize") {
        Some(v) => Some(
            v.parse::<usize>()
                .map_err(|_| bad(name, format!("CompressedDataSize '{v}' is not a count")))?,
        ),
        None => None,
    };
    let header_size = match get("headersize") {
        Some(v) => v
            .parse::<i64>()
            .ok()
            .filter(|&b| b >= -1)
            .ok_or_else(|| bad(name, format!("HeaderSize '{v}' must be -1 or a count")))?,
        None => 0,
    };

    let n = sample_count(name, dims)?;
    let need_bytes = byte_count(name, n, dtype)?;
    let external;
    let (mut data, dname): (&[u8], String) = if data_file.eq_ignore_ascii_case("LOCAL") {
        match data_start {
            Some(s) => (&bytes[s..], name.to_string()),
            None => return Err(bad(name, "no data after 'ElementDataFile = LOCAL'")),
        }
    } else {
        // Only the bytes the header needs.
        let span = match (binary, compressed, compressed_size, header_size) {
            (true, false, _, -1) => Span::Tail(need_bytes as u64),
            (true, false, _, s) => Span::Head((s as u64).saturating_add(need_bytes as u64)),
            (true, true, Some(c), _) => Span::Head(c as u64),
            _ => Span::All,
        };
        let (bytes, dname) = read_detached(
            name,
            header_path,
            ("ElementDataFile", &data_file),
            span,
            allow_outside_dir,
        )?;
        external = bytes;
        (&external, dname)
    };
    let dn = dname.as_str();
    let values = if !binary {
        if compressed {
            return Err(unsupported(name, "compressed ASCII data"));
        }
        parse_ascii_samples(dn, data, n)?
    } else if compressed {
        if header_size != 0 {
            return Err(bad(name, "HeaderSize is not valid with CompressedData"));
        }
        if let Some(c) = compressed_size {
            if c > data.len() {
                return Err(bad(
                    dn,
                    format!(
                        "CompressedDataSize {c} exceeds the {} bytes present",
                        data.len()
                    ),
                ));
            }
            data = &data[..c];
        }
        let raw = inflate_bounded(dn, ZlibDecoder::new(data), data.len(), need_bytes)?;
        decode_samples(dn, &raw, n, dtype, endian)?
    } else {
        raw_samples(dn, data, ("HeaderSize", header_size), dims, dtype, endian)?
    };
    finish_placed_volume(name, "TransformMatrix", values, dims, steps, origin)
}

fn header_text(volume: &SampledVolume, opts: &WriteOptions, data: &str, csize: usize) -> String {
    let [nx, ny, nz] = volume.dims();
    let t = volume.transform();
    let (s, o) = (t.spacing, t.origin);
    let mut h = String::from("ObjectType = Image\nNDims = 3\n");
    h += &format!("DimSize = {nx} {ny} {nz}\n");
    h += &format!("ElementSpacing = {:?} {:?} {:?}\n", s[0], s[1], s[2]);
    h += &format!("Offset = {:?} {:?} {:?}\n", o[0], o[1], o[2]);
    // ITK's layout: the direction of index axis a as values 3a..3a+3.
    let d = t.direction;
    let m: Vec<String> = (0..3)
        .flat_map(|a| (0..3).map(move |r| super::vti::fmt_entry(d[r][a])))
        .collect();
    h += &format!("TransformMatrix = {}\n", m.join(" "));
    h += &format!("ElementType = {}\n", type_name(opts.dtype));
    h += &format!(
        "BinaryData = True\nBinaryDataByteOrderMSB = {}\n",
        if opts.endian == Endian::Big {
            "True"
        } else {
            "False"
        }
    );
    if opts.compress {
        h += &format!("CompressedData = True\nCompressedDataSize = {csize}\n");
    } else {
        h += "CompressedData = False\n";
    }
    h += &format!("ElementDataFile = {data}\n");
    h
}

/// Writes `volume` as MetaImage: attached data for `.mha`; for any other name
/// (`.mhd`) a detached header naming `<stem>.raw` (or `<stem>.zraw`) beside it.
pub fn write_metaimage(path: &Path, volume: &SampledVolume, opts: &WriteOptions) -> Result<()> {
    let mut data = encode_samples(volume, opts.dtype, opts.endian)?;
    if opts.compress {
        let mut e = ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&data)?;
        data = e.finish()?;
    }
    let attached = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mha"));
    if attached {
        let h = header_text(volume, opts, "LOCAL", data.len());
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
    let file = format!("{stem}.{}", if opts.compress { "zraw" } else { "raw" });
    let dpath = sibling(path, &file);
    let h = header_text(volume, opts, &file, data.len());
    write_atomic_pair((&dpath, &data), (path, h.as_bytes()))
}
