//! VTK's legacy `.vtk` files with `DATASET STRUCTURED_POINTS`, ASCII or BINARY (big
//! endian, as VTK writes them): `DIMENSIONS`, `SPACING` (or `ASPECT_RATIO`), `ORIGIN`,
//! an optional `DIRECTION` (flipped or permuted axes reordered, a rotation kept as the
//! direction matrix: see [`super::place`]) and the first one-component `SCALARS` array of `POINT_DATA`
//! (`unsigned_char`, `char`, `unsigned_short`, `short`, `unsigned_int`, `int`,
//! `float`, `double`) or one-component `COLOR_SCALARS` (as VTK writes unsigned char
//! data). Other datasets, cell data and vectors are refused.

use std::path::Path;

use super::{
    axis_steps, bad, byte_count, check_samples_memory, check_spacing, decode_samples,
    finish_placed_volume, parse_f64_token, read_file, sample_count, unsupported, DType, Endian,
};
use crate::error::{try_with_capacity, Result};
use crate::volume::SampledVolume;

/// Reads a legacy `.vtk` structured-points file.
pub fn read_vtk(path: &Path) -> Result<SampledVolume> {
    let bytes = read_file(path)?;
    decode_vtk(&path.display().to_string(), &bytes)
}

/// The sample type of a `SCALARS` type word.
fn scalar_type(name: &str, t: &str) -> Result<DType> {
    Ok(match t {
        "unsigned_char" => DType::U8,
        "char" | "signed_char" => DType::I8,
        "unsigned_short" => DType::U16,
        "short" => DType::I16,
        "unsigned_int" => DType::U32,
        "int" => DType::I32,
        "float" => DType::F32,
        "double" => DType::F64,
        t => {
            return Err(unsupported(
                name,
                format!("SCALARS of type '{t}' are not supported"),
            ))
        }
    })
}

/// Parses three numbers of a header line's words after the keyword.
fn three(name: &str, w: &[&str], what: &str) -> Result<[f64; 3]> {
    if w.len() != 4 {
        return Err(bad(
            name,
            format!("{what} needs 3 values, not {}", w.len() - 1),
        ));
    }
    let mut out = [0.0; 3];
    for (o, t) in out.iter_mut().zip(&w[1..]) {
        *o = parse_f64_token(name, t.as_bytes())?;
    }
    Ok(out)
}

/// Decodes the bytes of a legacy `.vtk` file; `name` names it in messages.
pub fn decode_vtk(name: &str, bytes: &[u8]) -> Result<SampledVolume> {
    let mut pos = 0usize;
    let next_line = |pos: &mut usize| -> Option<String> {
        if *pos >= bytes.len() {
            return None;
        }
        let rest = &bytes[*pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        *pos += (end + 1).min(rest.len());
        Some(String::from_utf8_lossy(&rest[..end]).trim().to_string())
    };
    let magic = next_line(&mut pos).unwrap_or_default();
    if !magic.starts_with("# vtk DataFile Version") {
        return Err(bad(
            name,
            "not a legacy VTK file (no '# vtk DataFile Version' line)",
        ));
    }
    let _title = next_line(&mut pos);
    let binary = match next_line(&mut pos)
        .unwrap_or_default()
        .to_ascii_uppercase()
        .as_str()
    {
        "ASCII" => false,
        "BINARY" => true,
        m => {
            return Err(bad(
                name,
                format!("file type '{m}' is neither ASCII nor BINARY"),
            ))
        }
    };
    let (mut dims, mut spacing, mut origin) = (None, [1.0f64; 3], [0.0f64; 3]);
    let mut direction: Option<[f64; 9]> = None;
    let mut points = None;
    let mut scalars: Option<DType> = None;
    // COLOR_SCALARS (how VTK writes unsigned char scalars): bytes, or in ASCII, bytes
    // divided by 255.
    let mut color = false;
    while let Some(line) = next_line(&mut pos) {
        let w: Vec<&str> = line.split_whitespace().collect();
        let Some(&key) = w.first() else { continue };
        match key.to_ascii_uppercase().as_str() {
            "DATASET" => {
                let kind = w.get(1).copied().unwrap_or("");
                if !kind.eq_ignore_ascii_case("STRUCTURED_POINTS") {
                    return Err(unsupported(
                        name,
                        format!("DATASET {kind}: btvol reads STRUCTURED_POINTS (image data)"),
                    ));
                }
            }
            "DIMENSIONS" => {
                let d = three(name, &w, "DIMENSIONS")?;
                if d.iter()
                    .any(|&v| !(v >= 1.0 && v.fract() == 0.0 && v < 1e12))
                {
                    return Err(bad(name, format!("DIMENSIONS {d:?} are not counts")));
                }
                dims = Some(d.map(|v| v as usize));
            }
            "SPACING" | "ASPECT_RATIO" => spacing = three(name, &w, "SPACING")?,
            "ORIGIN" => origin = three(name, &w, "ORIGIN")?,
            "DIRECTION" => {
                if w.len() != 10 {
                    return Err(bad(name, "DIRECTION needs 9 values"));
                }
                let mut m = [0.0; 9];
                for (o, t) in m.iter_mut().zip(&w[1..]) {
                    *o = parse_f64_token(name, t.as_bytes())?;
                }
                direction = Some(m);
            }
            "POINT_DATA" => {
                let n = w.get(1).and_then(|t| t.parse::<usize>().ok());
                points = Some(n.ok_or_else(|| bad(name, "POINT_DATA needs a count"))?);
            }
            "CELL_DATA" if points.is_none() => {
                return Err(unsupported(
                    name,
                    "cell data (CELL_DATA) without point data",
                ));
            }
            "SCALARS" => {
                if points.is_none() {
                    return Err(unsupported(name, "SCALARS outside POINT_DATA (cell data)"));
                }
                let t = w.get(2).copied().unwrap_or("");
                let comps = w.get(3).map_or(Ok(1), |c| c.parse::<usize>());
                if comps != Ok(1) {
                    return Err(unsupported(name, "SCALARS with more than one component"));
                }
                scalars = Some(scalar_type(name, t)?);
                // An optional LOOKUP_TABLE line, then the data.
                let save = pos;
                match next_line(&mut pos) {
                    Some(l) if l.to_ascii_uppercase().starts_with("LOOKUP_TABLE") => {}
                    _ => pos = save,
                }
                break;
            }
            "COLOR_SCALARS" if points.is_some() => {
                if w.get(2).is_none_or(|c| *c != "1") {
                    return Err(unsupported(
                        name,
                        "COLOR_SCALARS with more than one component",
                    ));
                }
                scalars = Some(DType::U8);
                color = true;
                break;
            }
            "VECTORS"
            | "NORMALS"
            | "TENSORS"
            | "COLOR_SCALARS"
            | "TEXTURE_COORDINATES"
            | "FIELD" => {
                return Err(unsupported(
                    name,
                    format!("{key} before any SCALARS: btvol reads scalar point data"),
                ));
            }
            _ => {}
        }
    }
    let dims = dims.ok_or_else(|| bad(name, "no DIMENSIONS line"))?;
    let dtype = scalars.ok_or_else(|| bad(name, "no SCALARS array in POINT_DATA"))?;
    check_spacing(name, "SPACING", spacing)?;
    let n = sample_count(name, dims)?;
    if points != Some(n) {
        return Err(bad(
            name,
            format!("POINT_DATA {points:?} does not match DIMENSIONS {dims:?} ({n} points)"),
        ));
    }
    let values = if binary {
        let need = byte_count(name, n, dtype)?;
        let have = bytes.len() - pos.min(bytes.len());
        if have < need {
            return Err(bad(
                name,
                format!(
                    "{n} binary {} samples need {need} bytes, {have} follow",
                    dtype.name()
                ),
            ));
        }
        decode_samples(name, &bytes[pos..], n, dtype, Endian::Big)?
    } else {
        check_samples_memory(name, n)?;
        let mut out = try_with_capacity(n, "the samples")?;
        let tokens = bytes[pos..]
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        let scale = if color { 255.0 } else { 1.0 };
        for tok in tokens.take(n) {
            let v = parse_f64_token(name, tok)? * scale;
            out.push(if color { v.round() } else { v } as f32);
        }
        if out.len() < n {
            return Err(bad(
                name,
                format!("the data end after {} of the {n} samples", out.len()),
            ));
        }
        out
    };
    // VTK's DIRECTION lists the matrix row by row; column a is index axis a.
    let steps = match direction {
        Some(m) => std::array::from_fn(|a| std::array::from_fn(|k| m[3 * k + a] * spacing[a])),
        None => axis_steps(spacing),
    };
    finish_placed_volume(name, "DIRECTION", values, dims, steps, origin)
}
