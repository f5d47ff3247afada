//! VTK XML image data (`.vti`), as `vtkXMLImageDataWriter` writes it: `ImageData`
//! with `WholeExtent`, `Origin`, `Spacing` and an optional `Direction` (flipped or
//! permuted axes reordered, a rotation kept as the direction matrix: see
//! [`super::place`]), one `Piece`, and a
//! one-component point `DataArray` of any numeric type, its data `ascii`, inline
//! `binary` (base64) or `appended` (raw or base64), uncompressed or compressed with
//! `vtkZLibDataCompressor`, with `UInt32` or `UInt64` headers, in either byte order.
//! The array read is the one named (`ReadOptions::npz_array`), else the active
//! `Scalars` of `PointData`, else the first one-component point array.
//!
//! The writer puts the samples as `Float32` in a raw appended block (zlib-compressed
//! when asked), with `UInt64` headers, as VTK does by default.

use std::borrow::Cow;
use std::io::Write;
use std::path::Path;

use base64::engine::general_purpose::STANDARD;
use base64::Engine as _;
use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};

use super::{
    bad, byte_count, check_samples_memory, decode_samples, finish_placed_volume, inflate_bounded,
    parse_ascii_samples, read_file, sample_count, unsupported, write_atomic, DType, Endian,
    WriteOptions,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// Reads a `.vti` file; `array` names the point array (see the module).
pub fn read_vti(path: &Path, array: Option<&str>) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_vti(&path.display().to_string(), &bytes, array)
}

/// One `DataArray` element of `PointData`.
#[derive(Debug, Default)]
struct ArrayDesc {
    name: String,
    dtype: Option<DType>,
    components: usize,
    /// `ascii`, `binary` or `appended`.
    format: String,
    offset: usize,
    /// The element's text (ascii and inline binary data).
    text: String,
}

/// What the XML part of the file says.
#[derive(Debug, Default)]
struct Header {
    big_endian: bool,
    header_u64: bool,
    compressed: bool,
    extent: Option<[i64; 6]>,
    origin: [f64; 3],
    spacing: [f64; 3],
    direction: [f64; 9],
    active: Option<String>,
    arrays: Vec<ArrayDesc>,
    /// `raw` or `base64`, and where the appended data starts (after the `_`).
    appended: Option<(String, usize)>,
}

/// The sample type of a `DataArray` `type`.
fn data_type(t: &str) -> Option<DType> {
    Some(match t {
        "Int8" | "Char" => DType::I8,
        "UInt8" | "UnsignedChar" => DType::U8,
        "Int16" | "Short" => DType::I16,
        "UInt16" | "UnsignedShort" => DType::U16,
        "Int32" | "Int" => DType::I32,
        "UInt32" | "UnsignedInt" => DType::U32,
        "Float32" | "Float" => DType::F32,
        "Float64" | "Double" => DType::F64,
        _ => return None,
    })
}

/// The attributes of an element, unescaped.
fn attributes<'a>(name: &str, e: &'a BytesStart<'_>) -> Result<Vec<(String, Cow<'a, str>)>> {
    e.attributes()
        .map(|a| {
            let a = a.map_err(|err| bad(name, format!("malformed XML attribute: {err}")))?;
            let key = a.key.as_ref().to_string();
            let value = a
                .normalized_value(XmlVersion::default())
                .map_err(|err| bad(name, format!("malformed XML attribute {key}: {err}")))?;
            Ok((key, value))
        })
        .collect()
}

/// `n` numbers of attribute `what`.
fn numbers<T: std::str::FromStr, const N: usize>(
    name: &str,
    what: &str,
    v: &str,
) -> Result<[T; N]> {
    let parts: Vec<T> = v
        .split_ascii_whitespace()
        .map(|t| t.parse::<T>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad(name, format!("{what} '{v}' is not {N} numbers")))?;
    parts
        .try_into()
        .map_err(|_| bad(name, format!("{what} '{v}' is not {N} numbers")))
}

/// Parses the XML up to the appended data (if any).
fn parse_header(name: &str, bytes: &[u8]) -> Result<Header> {
    // The XML ends where raw appended data starts: parse only what comes before it.
    let xml_end = find(bytes, b"<AppendedData")
        .and_then(|at| find(&bytes[at..], b">").map(|e| at + e + 1))
        .unwrap_or(bytes.len());
    let xml = std::str::from_utf8(&bytes[..xml_end])
        .map_err(|_| bad(name, "the XML part is not UTF-8 text"))?;
    let mut reader = Reader::from_str(xml);
    let mut h = Header {
        spacing: [1.0; 3],
        direction: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        ..Header::default()
    };
    let (mut saw_file, mut in_point_data, mut in_array, mut pieces) = (false, false, false, 0);
    loop {
        let event = reader
            .read_event()
            .map_err(|e| bad(name, format!("malformed XML: {e}")))?;
        let (start, empty) = match &event {
            Event::Start(e) => (Some(e), false),
            Event::Empty(e) => (Some(e), true),
            _ => (None, false),
        };
        if let Some(e) = start {
            let tag = e.name().as_ref().to_string();
            let attrs = attributes(name, e)?;
            let get = |k: &str| {
                attrs
                    .iter()
                    .find(|(key, _)| key == k)
                    .map(|(_, v)| v.as_ref())
            };
            match tag.as_str() {
                "VTKFile" => {
                    saw_file = true;
                    if get("type") != Some("ImageData") {
                        return Err(unsupported(
                            name,
                            format!(
                                "VTKFile type '{}' (only ImageData is read)",
                                get("type").unwrap_or("")
                            ),
                        ));
                    }
                    h.big_endian = match get("byte_order").unwrap_or("LittleEndian") {
                        "LittleEndian" => false,
                        "BigEndian" => true,
                        o => return Err(bad(name, format!("byte_order '{o}'"))),
                    };
                    h.header_u64 = match get("header_type").unwrap_or("UInt32") {
                        "UInt32" => false,
                        "UInt64" => true,
                        t => return Err(bad(name, format!("header_type '{t}'"))),
                    };
                    h.compressed = match get("compressor") {
                        None | Some("") => false,
                        Some("vtkZLibDataCompressor") => true,
                        Some(c) => {
                            return Err(unsupported(
                                name,
                                format!("compressor '{c}' (vtkZLibDataCompressor is read)"),
                            ))
                        }
                    };
                }
                "ImageData" => {
                    let extent = get("WholeExtent")
                        .ok_or_else(|| bad(name, "ImageData has no WholeExtent"))?;
                    h.extent = Some(numbers(name, "WholeExtent", extent)?);
                    if let Some(o) = get("Origin") {
                        h.origin = numbers(name, "Origin", o)?;
                    }
                    if let Some(s) = get("Spacing") {
                        h.spacing = numbers(name, "Spacing", s)?;
                    }
                    if let Some(d) = get("Direction") {
                        h.direction = numbers(name, "Direction", d)?;
                    }
                }
                "Piece" => {
                    pieces += 1;
                    if pieces > 1 {
                        return Err(unsupported(name, "more than one Piece"));
                    }
                    if let (Some(p), Some(w)) = (get("Extent"), h.extent) {
                        let p: [i64; 6] = numbers(name, "Piece Extent", p)?;
                        if p != w {
                            return Err(unsupported(
                                name,
                                format!("a Piece Extent {p:?} other than the WholeExtent {w:?}"),
                            ));
                        }
                    }
                }
                "PointData" => {
                    in_point_data = !empty;
                    h.active = get("Scalars").map(str::to_string);
                }
                "DataArray" if in_point_data => {
                    let a = ArrayDesc {
                        name: get("Name").unwrap_or("").to_string(),
                        dtype: get("type").and_then(data_type),
                        components: get("NumberOfComponents")
                            .map(|c| c.trim().parse::<usize>())
                            .transpose()
                            .map_err(|_| bad(name, "NumberOfComponents is not a number"))?
                            .unwrap_or(1),
                        format: get("format").unwrap_or("ascii").to_string(),
                        offset: get("offset")
                            .map(|o| o.trim().parse::<usize>())
                            .transpose()
                            .map_err(|_| bad(name, "a DataArray offset is not a number"))?
                            .unwrap_or(0),
                        text: String::new(),
                    };
                    h.arrays.push(a);
                    in_array = !empty;
                }
                "AppendedData" => {
                    let encoding = get("encoding").unwrap_or("raw").to_string();
                    let underscore = find(&bytes[xml_end..], b"_")
                        .ok_or_else(|| bad(name, "AppendedData without its '_' marker"))?;
                    h.appended = Some((encoding, xml_end + underscore + 1));
                    break;
                }
                _ => {}
            }
            continue;
        }
        match event {
            Event::Text(t) if in_array => {
                if let Some(a) = h.arrays.last_mut() {
                    a.text.push_str(&t);
                }
            }
            Event::End(e) => match e.name().as_ref() {
                "DataArray" => in_array = false,
                "PointData" => in_point_data = false,
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    if !saw_file {
        return Err(bad(name, "not a VTK XML file (no VTKFile element)"));
    }
    if h.extent.is_none() {
        return Err(bad(name, "no ImageData element"));
    }
    Ok(h)
}

/// Position of `needle` in `hay`.
fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Decodes a `.vti` file's bytes (`name` for messages).
pub fn decode_vti(name: &str, bytes: &[u8], array: Option<&str>) -> Result<SampledVolume> {
    let h = parse_header(name, bytes)?;
    let e = h.extent.unwrap_or_default();
    let mut dims = [0usize; 3];
    for a in 0..3 {
        let n = e[2 * a + 1]
            .checked_sub(e[2 * a])
            .and_then(|d| d.checked_add(1))
            .filter(|&d| d >= 1)
            .ok_or_else(|| bad(name, format!("WholeExtent {e:?} is empty on axis {a}")))?;
        dims[a] = usize::try_from(n).map_err(|_| bad(name, "WholeExtent too large"))?;
    }
    let n = sample_count(name, dims)?;
    let pick = match array {
        Some(want) => h.arrays.iter().find(|a| a.name == want).ok_or_else(|| {
            let names: Vec<&str> = h.arrays.iter().map(|a| a.name.as_str()).collect();
            bad(name, format!("no point array '{want}' (it has {names:?})"))
        })?,
        None => h
            .active
            .as_deref()
            .and_then(|s| h.arrays.iter().find(|a| a.name == s))
            .or_else(|| h.arrays.iter().find(|a| a.components == 1))
            .ok_or_else(|| bad(name, "no one-component point array"))?,
    };
    if pick.components != 1 {
        return Err(unsupported(
            name,
            format!(
                "point array '{}' has {} components (one is read)",
                pick.name, pick.components
            ),
        ));
    }
    let dtype = pick
        .dtype
        .ok_or_else(|| unsupported(name, format!("the type of point array '{}'", pick.name)))?;
    let what = format!("point array '{}'", pick.name);
    let values = match pick.format.as_str() {
        "ascii" => parse_ascii_samples(name, pick.text.as_bytes(), n)?,
        "binary" => {
            let blob = Blob::Base64(pick.text.trim());
            let data = h.read_block(name, &what, blob, n, dtype)?;
            decode_samples(name, &data, n, dtype, h.endian())?
        }
        "appended" => {
            let (encoding, start) = h.appended.as_ref().ok_or_else(|| {
                bad(
                    name,
                    format!("{what} is appended but there is no AppendedData"),
                )
            })?;
            let rest = &bytes[*start..];
            let at = pick.offset.min(rest.len());
            let blob = match encoding.as_str() {
                "raw" => Blob::Raw(&rest[at..]),
                "base64" => Blob::Base64(
                    std::str::from_utf8(&rest[at..])
                        .map_err(|_| bad(name, "base64 AppendedData is not text"))?
                        .split('<')
                        .next()
                        .unwrap_or("")
                        .trim_end(),
                ),
                other => return Err(bad(name, format!("AppendedData encoding '{other}'"))),
            };
            let data = h.read_block(name, &what, blob, n, dtype)?;
            decode_samples(name, &data, n, dtype, h.endian())?
        }
        other => return Err(bad(name, format!("{what}: format '{other}'"))),
    };
    super::check_spacing(name, "Spacing", h.spacing)?;
    let steps: [[f64; 3]; 3] = std::array::from_fn(|a| {
        // Direction is row-major: column a is the world direction of index axis a.
        std::array::from_fn(|k| h.direction[3 * k + a] * h.spacing[a])
    });
    // Index (0, 0, 0) is the extent's start: Origin is where index 0 would lie.
    let origin: [f64; 3] = std::array::from_fn(|k| {
        h.origin[k] + (0..3).map(|a| steps[a][k] * e[2 * a] as f64).sum::<f64>()
    });
    finish_placed_volume(name, "Direction", values, dims, steps, origin)
}

/// A binary block as stored: raw bytes, or base64 text (its header encoded apart
/// from its data, as VTK writes it).
enum Blob<'a> {
    Raw(&'a [u8]),
    Base64(&'a str),
}

impl Header {
    fn endian(&self) -> Endian {
        if self.big_endian {
            Endian::Big
        } else {
            Endian::Little
        }
    }

    /// Bytes of one header integer.
    fn word(&self) -> usize {
        if self.header_u64 {
            8
        } else {
            4
        }
    }

    /// Header integer `i` of `bytes`.
    fn header_int(&self, bytes: &[u8], i: usize) -> u64 {
        let w = self.word();
        let b = &bytes[i * w..(i + 1) * w];
        let mut v = [0u8; 8];
        if self.big_endian {
            v[8 - w..].copy_from_slice(b);
            u64::from_be_bytes(v)
        } else {
            v[..w].copy_from_slice(b);
            u64::from_le_bytes(v)
        }
    }

    /// Header integers of a block: 1 (its byte count), or 3 + the number of blocks
    /// (blocks, block size, last block size, compressed sizes) when compressed.
    fn header_words(&self, first: u64) -> usize {
        if self.compressed {
            3usize.saturating_add(usize::try_from(first).unwrap_or(usize::MAX))
        } else {
            1
        }
    }

    /// Bytes of stored data the header `head` announces.
    fn stored_bytes(&self, name: &str, what: &str, head: &[u8]) -> Result<usize> {
        if !self.compressed {
            return usize::try_from(self.header_int(head, 0))
                .map_err(|_| bad(name, format!("{what}: its byte count is too large")));
        }
        let blocks = head.len() / self.word() - 3;
        (0..blocks).try_fold(0usize, |sum, k| {
            usize::try_from(self.header_int(head, 3 + k))
                .ok()
                .and_then(|c| sum.checked_add(c))
                .ok_or_else(|| bad(name, format!("{what}: compressed sizes overflow")))
        })
    }

    /// The data of a block holding `n` samples of `dtype` (decompressed).
    fn read_block(
        &self,
        name: &str,
        what: &str,
        blob: Blob<'_>,
        n: usize,
        dtype: DType,
    ) -> Result<Vec<u8>> {
        let want = byte_count(name, n, dtype)?;
        check_samples_memory(name, n)?;
        let w = self.word();
        let short = |got: usize, need: usize| {
            bad(
                name,
                format!("{what}: the data ends after {got} of {need} bytes"),
            )
        };
        let (head, body): (Vec<u8>, Cow<'_, [u8]>) = match blob {
            Blob::Raw(b) => {
                if b.len() < w {
                    return Err(short(b.len(), w));
                }
                let hb = self.header_words(self.header_int(b, 0)).saturating_mul(w);
                if b.len() < hb {
                    return Err(short(b.len(), hb));
                }
                (b[..hb].to_vec(), Cow::Borrowed(&b[hb..]))
            }
            Blob::Base64(text) => {
                let text: String = text.split_ascii_whitespace().collect();
                let decode = |s: &str| {
                    STANDARD
                        .decode(s)
                        .map_err(|e| bad(name, format!("{what}: bad base64: {e}")))
                };
                // A header encoded apart from its data (as VTK does for appended and
                // compressed data) ends in base64 padding unless its length is a
                // multiple of 3, where both ways give the same characters; inline
                // uncompressed data has header and data encoded together.
                let chars = |bytes: usize| bytes.div_ceil(3).saturating_mul(4);
                let first = text
                    .get(..chars(w))
                    .ok_or_else(|| short(text.len() * 3 / 4, w))?;
                let first = decode(first)?;
                if first.len() < w {
                    return Err(short(first.len(), w));
                }
                let hb = self
                    .header_words(self.header_int(&first, 0))
                    .saturating_mul(w);
                let hc = chars(hb);
                let head_text = text
                    .get(..hc)
                    .ok_or_else(|| short(text.len() * 3 / 4, hb))?;
                let apart = hb.is_multiple_of(3) || head_text.ends_with('=');
                let mut head = decode(head_text)?;
                if head.len() < hb {
                    return Err(short(head.len(), hb));
                }
                head.truncate(hb);
                let stored = self.stored_bytes(name, what, &head)?;
                let body = if apart {
                    let t = text
                        .get(hc..hc.saturating_add(chars(stored)))
                        .ok_or_else(|| short(text.len().saturating_sub(hc) * 3 / 4, stored))?;
                    decode(t)?
                } else {
                    let all = hb.saturating_add(stored);
                    let t = text
                        .get(..chars(all))
                        .ok_or_else(|| short(text.len() * 3 / 4, all))?;
                    let mut b = decode(t)?;
                    b.drain(..hb.min(b.len()));
                    b
                };
                (head, Cow::Owned(body))
            }
        };
        if !self.compressed {
            let declared = self.header_int(&head, 0);
            if declared != want as u64 {
                return Err(bad(
                    name,
                    format!("{what}: its header declares {declared} bytes, {want} expected"),
                ));
            }
            if body.len() < want {
                return Err(short(body.len(), want));
            }
            return Ok(body[..want].to_vec());
        }
        let blocks = head.len() / w - 3;
        let block_size = self.header_int(&head, 1);
        let last = self.header_int(&head, 2);
        let total = if blocks == 0 {
            0
        } else {
            block_size
                .saturating_mul(blocks as u64 - 1)
                .saturating_add(if last == 0 { block_size } else { last })
        };
        if total != want as u64 {
            return Err(bad(
                name,
                format!("{what}: its compression header declares {total} bytes, {want} expected"),
            ));
        }
        let mut out = crate::error::try_with_capacity(want, "the samples")?;
        let mut at = 0usize;
        for k in 0..blocks {
            let c = usize::try_from(self.header_int(&head, 3 + k)).unwrap_or(usize::MAX);
            let end = at
                .checked_add(c)
                .filter(|&e| e <= body.len())
                .ok_or_else(|| {
                    bad(
                        name,
                        format!("{what}: compressed block {k} runs past the data"),
                    )
                })?;
            let size = if k + 1 == blocks && last != 0 {
                last
            } else {
                block_size
            };
            let decoder = flate2::read::ZlibDecoder::new(&body[at..end]);
            out.extend_from_slice(&inflate_bounded(name, decoder, c, size as usize)?);
            at = end;
        }
        Ok(out)
    }
}

/// VTK's `Direction` attribute: the matrix row-major, `1 0 0 0 1 0 0 0 1` for the
/// identity.
fn direction_text(d: &[[f64; 3]; 3]) -> String {
    let words: Vec<String> = d.iter().flatten().map(|v| fmt_entry(*v)).collect();
    words.join(" ")
}

/// A direction entry: `0`, `1`, `-1` as integers (as VTK writes them), else in full.
pub(crate) fn fmt_entry(v: f64) -> String {
    if v == v.trunc() && v.abs() <= 1.0 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

/// Writes `volume` as a `.vti` file: `Float32` samples (or `opts.dtype`) in one raw
/// appended block, zlib-compressed when `opts.compress`, little endian unless
/// `opts.endian` says otherwise; `UInt64` headers, and the volume's direction matrix.
pub fn write_vti(path: &Path, volume: &SampledVolume, opts: &WriteOptions) -> Result<()> {
    let t = volume.transform();
    let [nx, ny, nz] = volume.dims();
    let data = super::encode_samples(volume, opts.dtype, opts.endian)?;
    let word = |v: u64| match opts.endian {
        Endian::Little => v.to_le_bytes(),
        Endian::Big => v.to_be_bytes(),
    };
    let mut block = Vec::new();
    if opts.compress {
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&data)?;
        let compressed = z.finish()?;
        for v in [
            1,
            data.len() as u64,
            data.len() as u64,
            compressed.len() as u64,
        ] {
            block.extend_from_slice(&word(v));
        }
        block.extend_from_slice(&compressed);
    } else {
        block.extend_from_slice(&word(data.len() as u64));
        block.extend_from_slice(&data);
    }
    let type_name = match opts.dtype {
        DType::U8 => "UInt8",
        DType::I8 => "Int8",
        DType::U16 => "UInt16",
        DType::I16 => "Int16",
        DType::U32 => "UInt32",
        DType::I32 => "Int32",
        DType::F32 => "Float32",
        DType::F64 => "Float64",
    };
    let (lo, hi) = volume
        .data()
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let header = format!(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"{}\" header_type=\"UInt64\"{}>\n\
         \x20 <ImageData WholeExtent=\"0 {} 0 {} 0 {}\" Origin=\"{:?} {:?} {:?}\" Spacing=\"{:?} {:?} {:?}\" \
         Direction=\"{}\">\n\
         \x20   <Piece Extent=\"0 {} 0 {} 0 {}\">\n\
         \x20     <PointData Scalars=\"samples\">\n\
         \x20       <DataArray type=\"{type_name}\" Name=\"samples\" format=\"appended\" \
         RangeMin=\"{lo:?}\" RangeMax=\"{hi:?}\" offset=\"0\"/>\n\
         \x20     </PointData>\n\
         \x20     <CellData>\n\
         \x20     </CellData>\n\
         \x20   </Piece>\n\
         \x20 </ImageData>\n\
         \x20 <AppendedData encoding=\"raw\">\n   _",
        if opts.endian == Endian::Big { "BigEndian" } else { "LittleEndian" },
        if opts.compress { " compressor=\"vtkZLibDataCompressor\"" } else { "" },
        nx - 1,
        ny - 1,
        nz - 1,
        t.origin[0],
        t.origin[1],
        t.origin[2],
        t.spacing[0],
        t.spacing[1],
        t.spacing[2],
        direction_text(&t.direction),
        nx - 1,
        ny - 1,
        nz - 1,
    );
    write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        w.write_all(&block)?;
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")?;
        Ok(())
    })
}
