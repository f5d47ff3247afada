//! Triangle mesh writers: binary little-endian PLY, Wavefront OBJ with normals, and
//! VTK XML PolyData (.vtp, base64 binary inline data, readable by VTK and ParaView).

use std::io::Write;
use std::path::Path;

use btvol::mesh::Mesh;

use crate::common::Res;

/// Mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary little-endian PLY: float positions and normals, int triangles.
    Ply,
    /// Wavefront OBJ with `vn` normals.
    Obj,
    /// VTK XML PolyData.
    Vtp,
}

impl MeshFormat {
    /// The format a file name's extension names.
    pub fn from_path(path: &Path) -> Res<MeshFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("ply") => Ok(MeshFormat::Ply),
            Some("obj") => Ok(MeshFormat::Obj),
            Some("vtp") => Ok(MeshFormat::Vtp),
            _ => Err(format!(
                "{}: unknown mesh file extension (known: .ply .obj .vtp)",
                path.display()
            )
            .into()),
        }
    }
}

/// Writes `mesh` to `path` in `format`, atomically (see `btvol::io::write_atomic`).
pub fn write_mesh(path: &Path, mesh: &Mesh, format: MeshFormat) -> Res<()> {
    btvol::io::write_atomic(path, |mut w: &mut dyn Write| {
        match format {
            MeshFormat::Ply => write_ply(&mut w, mesh),
            MeshFormat::Obj => write_obj(&mut w, mesh),
            MeshFormat::Vtp => write_vtp(&mut w, mesh),
        }
        .map_err(|e| {
            btvol::Error::Io(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })
    })?;
    Ok(())
}

fn write_ply(w: &mut impl Write, m: &Mesh) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment btvol exact BT Volume isosurface\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.positions.len(),
        m.triangles.len()
    )?;
    for (p, n) in m.positions.iter().zip(&m.normals) {
        for v in p.iter().chain(n) {
            w.write_all(&(*v as f32).to_le_bytes())?;
        }
    }
    for t in &m.triangles {
        w.write_all(&[3])?;
        for &i in t {
            w.write_all(&(i as i32).to_le_bytes())?;
        }
    }
    Ok(())
}

fn write_obj(w: &mut impl Write, m: &Mesh) -> std::io::Result<()> {
    writeln!(w, "# btvol exact BT Volume isosurface")?;
    for p in &m.positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for n in &m.normals {
        writeln!(w, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    Ok(())
}

/// One `<DataArray>` in VTK's inline binary encoding: base64 of a UInt64 byte count
/// followed by the little-endian values.
fn data_array(
    w: &mut impl Write,
    vtk_type: &str,
    name: &str,
    components: usize,
    bytes: &[u8],
) -> std::io::Result<()> {
    let mut block = (bytes.len() as u64).to_le_bytes().to_vec();
    block.extend_from_slice(bytes);
    let name = if name.is_empty() {
        String::new()
    } else {
        format!(" Name=\"{name}\"")
    };
    writeln!(
        w,
        "        <DataArray type=\"{vtk_type}\"{name} NumberOfComponents=\"{components}\" format=\"binary\">"
    )?;
    w.write_all(base64(&block).as_bytes())?;
    writeln!(w, "\n        </DataArray>")
}

fn write_vtp(w: &mut impl Write, m: &Mesh) -> std::io::Result<()> {
    let f32s = |v: &[[f64; 3]]| -> Vec<u8> {
        v.iter()
            .flat_map(|p| p.iter().flat_map(|&x| (x as f32).to_le_bytes()))
            .collect()
    };
    let conn: Vec<u8> = m
        .triangles
        .iter()
        .flat_map(|t| t.iter().flat_map(|&i| (i as i64).to_le_bytes()))
        .collect();
    let offsets: Vec<u8> = (1..=m.triangles.len() as i64)
        .flat_map(|k| (3 * k).to_le_bytes())
        .collect();
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <PolyData>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        m.positions.len(),
        m.triangles.len()
    )?;
    writeln!(w, "      <PointData Normals=\"Normals\">")?;
    data_array(w, "Float32", "Normals", 3, &f32s(&m.normals))?;
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <Points>")?;
    data_array(w, "Float32", "Points", 3, &f32s(&m.positions))?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Polys>")?;
    data_array(w, "Int64", "connectivity", 1, &conn)?;
    data_array(w, "Int64", "offsets", 1, &offsets)?;
    writeln!(w, "      </Polys>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </PolyData>")?;
    writeln!(w, "</VTKFile>")
}

/// Standard base64 with padding.
fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }
}
