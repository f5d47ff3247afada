//! OpenDX regular grids (`.dx`), ASCII data or binary data in the same file (`msb` /
//! `lsb` `ieee` `data N`: N bytes after the `end` line): a `class gridpositions counts n0 n1 n2`
//! object with `origin` and three `delta` lines, and a scalar `class
//! array ... items N data follows` object, tied together by a `class field` object
//! (components "positions" and "data") or, without a field, the first of each.
//!
//! DX stores grid data with the **last** count varying fastest (`n2`, i.e. z); the
//! reader reorders it to x fastest. Counts are taken as (x, y, z); each delta is the
//! world step along its count's axis: axis-aligned, possibly flipped or permuted (the
//! samples are reordered so that every voxel keeps its place), or rotated (kept with
//! a direction matrix).

use std::path::Path;

use super::{
    bad, byte_count, decode_samples, finish_placed_volume, parse_f64_token, read_file,
    sample_count, unsupported, DType, Endian,
};
use crate::error::Result;
use crate::volume::SampledVolume;

/// One parsed DX object.
#[derive(Debug, Default)]
struct Object {
    id: String,
    class: String,
    counts: Vec<usize>,
    origin: Option<Vec<f64>>,
    deltas: Vec<Vec<f64>>,
    items: usize,
    rank: usize,
    shape: usize,
    data: Option<Vec<f32>>,
    /// Binary data in this file: the byte offset after the `end` line and the sample
    /// type (big-endian when `msb`).
    binary_at: Option<(usize, DType)>,
    /// The `type` word (float, double, int, ...).
    type_name: Option<String>,
    msb: bool,
    /// Why the data could not be read, when it could not.
    data_problem: Option<String>,
    dep: Option<String>,
    components: Vec<(String, String)>,
}

/// The sample type of a binary DX array's `type` word.
fn binary_type(t: &str) -> Option<DType> {
    Some(match t {
        "float" => DType::F32,
        "double" => DType::F64,
        "int" | "signed int" => DType::I32,
        "uint" | "unsigned int" => DType::U32,
        "short" | "signed short" => DType::I16,
        "ushort" | "unsigned short" => DType::U16,
        "byte" | "signed byte" => DType::I8,
        "ubyte" | "unsigned byte" => DType::U8,
        _ => return None,
    })
}

/// `items` binary samples at byte `at` after the `end` line (`start`), as f32.
fn binary_data(
    name: &str,
    bytes: &[u8],
    start: Option<usize>,
    at: usize,
    items: usize,
    dtype: DType,
    msb: bool,
) -> Result<Vec<f32>> {
    let Some(start) = start else {
        return Err(bad(
            name,
            "binary data ('data N') but no 'end' line before the data",
        ));
    };
    let need = byte_count(name, items, dtype)?;
    let from = start.saturating_add(at);
    let have = bytes.len().saturating_sub(from);
    if have < need {
        return Err(bad(
            name,
            format!(
                "{items} binary {} samples at byte {at} after 'end' need {need} bytes, {have} follow",
                dtype.name()
            ),
        ));
    }
    let endian = if msb { Endian::Big } else { Endian::Little };
    decode_samples(name, &bytes[from..], items, dtype, endian)
}

/// Splits a header line into words, keeping quoted strings whole (quotes removed).
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut it = line.chars().peekable();
    while let Some(&c) = it.peek() {
        if c.is_whitespace() {
            it.next();
        } else if c == '"' {
            it.next();
            let mut w = String::new();
            for c in it.by_ref() {
                if c == '"' {
                    break;
                }
                w.push(c);
            }
            out.push(w);
        } else {
            let mut w = String::new();
            while let Some(&c) = it.peek() {
                if c.is_whitespace() {
                    break;
                }
                w.push(c);
                it.next();
            }
            out.push(w);
        }
    }
    out
}

fn num<T: std::str::FromStr>(name: &str, line: usize, w: Option<&String>, what: &str) -> Result<T> {
    w.and_then(|s| s.parse::<T>().ok())
        .ok_or_else(|| bad(name, format!("line {line}: '{what}' needs a number")))
}

/// Reads `n` numbers starting at `pos`; returns them and the position after them.
fn read_numbers(name: &str, bytes: &[u8], mut pos: usize, n: usize) -> Result<(Vec<f32>, usize)> {
    let rest = bytes.len() - pos;
    if n > rest / 2 + 1 {
        return Err(bad(
            name,
            format!("declares {n} data items but only {rest} bytes follow"),
        ));
    }
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if pos >= bytes.len() {
            return Err(bad(
                name,
                format!("data ends after {} of the {n} items declared", out.len()),
            ));
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        out.push(parse_f64_token(name, &bytes[start..pos])? as f32);
    }
    Ok((out, pos))
}

/// Reads a `.dx` file.
pub fn read_dx(path: &Path) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_dx(&path.display().to_string(), &bytes)
}

/// Decodes the bytes of a `.dx` file; `name` names it in messages.
pub fn decode_dx(name: &str, bytes: &[u8]) -> Result<SampledVolume> {
    let mut objects: Vec<Object> = Vec::new();
    // Where the bytes after the `end` line start (binary `data N` counts from here).
    let mut binary_start = None;
    let mut pos = 0usize;
    let mut lineno = 0usize;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        let line = String::from_utf8_lossy(&rest[..end]).into_owned();
        pos += (end + 1).min(rest.len());
        lineno += 1;
        let line = match line.find('#') {
            Some(i) => &line[..i],
            None => &line[..],
        };
        let w = words(line);
        let Some(first) = w.first() else { continue };
        match first.as_str() {
            "object" => {
                let mut o = Object {
                    id: w.get(1).cloned().unwrap_or_default(),
                    shape: 1,
                    ..Object::default()
                };
                let mut i = 2;
                let mut follows = false;
                let mut binary = false;
                let mut external = false;
                let mut binary_offset = None;
                while i < w.len() {
                    match w[i].as_str() {
                        "class" => {
                            o.class = w.get(i + 1).cloned().unwrap_or_default();
                            i += 1;
                        }
                        "counts" => {
                            let mut j = i + 1;
                            while let Some(c) = w.get(j).and_then(|s| s.parse::<usize>().ok()) {
                                o.counts.push(c);
                                j += 1;
                            }
                            i = j - 1;
                        }
                        "items" => {
                            o.items = num(name, lineno, w.get(i + 1), "items")?;
                            i += 1;
                        }
                        "rank" => {
                            o.rank = num(name, lineno, w.get(i + 1), "rank")?;
                            i += 1;
                        }
                        "shape" => {
                            o.shape = num(name, lineno, w.get(i + 1), "shape")?;
                            i += 1;
                        }
                        "binary" | "ieee" | "xdr" => binary = true,
                        "msb" => o.msb = true,
                        "lsb" => o.msb = false,
                        "type" => {
                            let t = w.get(i + 1).cloned().unwrap_or_default();
                            // "unsigned byte" / "signed int": two words.
                            o.type_name = Some(if t == "unsigned" || t == "signed" {
                                i += 1;
                                format!("{t} {}", w.get(i + 1).cloned().unwrap_or_default())
                            } else {
                                t
                            });
                            i += 1;
                        }
                        "data" => match w.get(i + 1).map(String::as_str) {
                            Some("follows") => {
                                follows = true;
                                i += 1;
                            }
                            // `data N`: binary, N bytes after the `end` line of this file.
                            Some(n) if n.parse::<usize>().is_ok() => {
                                binary_offset = n.parse::<usize>().ok();
                                i += 1;
                            }
                            _ => external = true,
                        },
                        _ => {}
                    }
                    i += 1;
                }
                if let Some(at) = binary_offset {
                    let t = o.type_name.as_deref().unwrap_or("float");
                    match binary_type(t) {
                        Some(dt) => o.binary_at = Some((at, dt)),
                        None => o.data_problem = Some(format!("binary '{t}' data")),
                    }
                }
                if follows && !binary {
                    let per = if o.rank == 0 { 1 } else { o.shape.max(1) };
                    let n = o
                        .items
                        .checked_mul(per)
                        .ok_or_else(|| bad(name, format!("line {lineno}: item count overflows")))?;
                    let (v, p) = read_numbers(name, bytes, pos, n)?;
                    lineno += bytes[pos..p].iter().filter(|&&b| b == b'\n').count();
                    pos = p;
                    let eol = bytes[pos..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(bytes.len(), |i| pos + i);
                    let tail = bytes[pos..eol].split(|&b| b == b'#').next().unwrap_or(&[]);
                    if !tail.iter().all(u8::is_ascii_whitespace) {
                        return Err(bad(
                            name,
                            format!(
                                "line {}: more values than the {n} items declared",
                                lineno + 1
                            ),
                        ));
                    }
                    o.data = Some(v);
                } else if follows {
                    o.data_problem = Some("binary data".into());
                    // Binary bytes follow; nothing after them can be parsed as text.
                    objects.push(o);
                    break;
                } else if external {
                    o.data_problem = Some("data in another file".into());
                }
                objects.push(o);
            }
            "origin" | "delta" => {
                let Some(o) = objects.last_mut() else {
                    return Err(bad(
                        name,
                        format!("line {lineno}: '{first}' outside an object"),
                    ));
                };
                let v = w[1..]
                    .iter()
                    .map(|t| parse_f64_token(name, t.as_bytes()))
                    .collect::<Result<Vec<f64>>>()?;
                if first == "origin" {
                    o.origin = Some(v);
                } else {
                    o.deltas.push(v);
                }
            }
            "attribute" => {
                if let (Some(o), Some("dep"), Some(v)) =
                    (objects.last_mut(), w.get(1).map(String::as_str), w.get(3))
                {
                    o.dep = Some(v.clone());
                }
            }
            "component" => {
                // component "name" [value] id
                if let (Some(o), Some(k), Some(v), true) =
                    (objects.last_mut(), w.get(1), w.last(), w.len() >= 3)
                {
                    o.components.push((k.clone(), v.clone()));
                }
            }
            "end" => {
                binary_start = Some(pos);
                break;
            }
            w if parse_f64_token(name, w.as_bytes()).is_ok() => {
                return Err(bad(
                    name,
                    format!(
                        "line {lineno}: numbers outside a data block (more values than items?)"
                    ),
                ));
            }
            _ => {}
        }
    }
    let find = |id: &str| objects.iter().find(|o| o.id == id);
    let field = objects.iter().find(|o| o.class == "field");
    let (pos_obj, data_obj) = match field {
        Some(f) => {
            let comp = |k: &str| {
                f.components
                    .iter()
                    .find(|(c, _)| c == k)
                    .map(|(_, v)| v.as_str())
                    .ok_or_else(|| bad(name, format!("field '{}' has no '{k}' component", f.id)))
            };
            let (p, d) = (comp("positions")?, comp("data")?);
            (
                find(p).ok_or_else(|| bad(name, format!("positions object '{p}' not found")))?,
                find(d).ok_or_else(|| bad(name, format!("data object '{d}' not found")))?,
            )
        }
        None => (
            objects
                .iter()
                .find(|o| o.class == "gridpositions")
                .ok_or_else(|| bad(name, "no 'class gridpositions' object"))?,
            objects
                .iter()
                .find(|o| o.class == "array" && (o.data.is_some() || o.data_problem.is_some()))
                .ok_or_else(|| bad(name, "no 'class array' data object"))?,
        ),
    };
    if pos_obj.class != "gridpositions" {
        return Err(unsupported(
            name,
            format!(
                "positions are a '{}' object; btvol reads regular grids (gridpositions)",
                pos_obj.class
            ),
        ));
    }
    let counts: [usize; 3] = pos_obj.counts.as_slice().try_into().map_err(|_| {
        unsupported(
            name,
            format!(
                "gridpositions has {} counts; btvol reads 3-D grids",
                pos_obj.counts.len()
            ),
        )
    })?;
    let origin = match &pos_obj.origin {
        Some(o) if o.len() == 3 => [o[0], o[1], o[2]],
        Some(o) => {
            return Err(bad(
                name,
                format!("origin has {} components, not 3", o.len()),
            ))
        }
        None => [0.0; 3],
    };
    if pos_obj.deltas.len() != 3 {
        return Err(bad(
            name,
            format!(
                "gridpositions has {} delta lines, not 3",
                pos_obj.deltas.len()
            ),
        ));
    }
    let mut steps = [[0.0f64; 3]; 3];
    for (d, v) in pos_obj.deltas.iter().enumerate() {
        if v.len() != 3 {
            return Err(bad(
                name,
                format!("delta {d} {v:?} has {} components, not 3", v.len()),
            ));
        }
        steps[d] = [v[0], v[1], v[2]];
    }
    if data_obj.class != "array" {
        return Err(unsupported(
            name,
            format!("data is a '{}' object, not an array", data_obj.class),
        ));
    }
    if let Some(p) = &data_obj.data_problem {
        return Err(unsupported(
            name,
            format!("data object '{}': {p} is not supported", data_obj.id),
        ));
    }
    if data_obj.rank > 1 || (data_obj.rank == 1 && data_obj.shape != 1) {
        return Err(unsupported(name, "data is not scalar (rank 0)"));
    }
    if data_obj.dep.as_deref() == Some("connections") {
        return Err(unsupported(name, "cell-centred data (dep connections)"));
    }
    let n = sample_count(name, counts)?;
    let binary;
    let data = match (&data_obj.data, data_obj.binary_at) {
        (Some(d), _) => d,
        (None, Some((at, dtype))) => {
            let msb = data_obj.msb;
            binary = binary_data(name, bytes, binary_start, at, data_obj.items, dtype, msb)?;
            &binary
        }
        (None, None) => return Err(bad(name, "data object holds no data")),
    };
    if data.len() != n {
        return Err(bad(
            name,
            format!(
                "data has {} items, the {counts:?} grid needs {n}",
                data.len()
            ),
        ));
    }
    // DX: index = i2 + n2 * (i1 + n1 * i0) (last count fastest) -> x fastest.
    let [nx, ny, nz] = counts;
    let mut values = crate::error::try_zeroed(n, "the samples")?;
    for x in 0..nx {
        for y in 0..ny {
            let src = nz * (y + ny * x);
            for z in 0..nz {
                values[x + nx * (y + ny * z)] = data[src + z];
            }
        }
    }
    finish_placed_volume(name, "delta", values, counts, steps, origin)
}
