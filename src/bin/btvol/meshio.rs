//! Triangle mesh writers: binary little-endian PLY, Wavefront OBJ with normals, binary
//! STL and VTK XML PolyData (.vtp, zlib-compressed appended binary, as VTK's own
//! writer makes it). Every writer orients the surface as VTK's contour filters do
//! (vtkFlyingEdges3D, vtkMarchingCubes, the VTK filter `vtkBTIsosurface`): normals
//! towards lower values, triangles counter-clockwise around them. btvol's meshes point
//! the other way (towards higher values), so the writers flip both.

use std::io::Write;
use std::path::Path;

use btvol::mesh::Mesh;
use flate2::{write::ZlibEncoder, Compression};

use crate::common::Res;

/// Mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary little-endian PLY: float positions and normals, int triangles; a float
    /// `iso` per vertex when there are several surfaces.
    Ply,
    /// Wavefront OBJ with `vn` normals, a group per surface.
    Obj,
    /// Binary STL: facet normals, no shared vertices.
    Stl,
    /// VTK XML PolyData, compressed appended binary; an `Iso` point array when there
    /// are several surfaces.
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
            Some("stl") => Ok(MeshFormat::Stl),
            Some("vtp") => Ok(MeshFormat::Vtp),
            _ => Err(format!(
                "{}: unknown mesh file extension (known: .ply .obj .stl .vtp)",
                path.display()
            )
            .into()),
        }
    }
}

/// The surfaces of one file, joined and oriented as VTK orients them.
struct Joined {
    positions: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Per vertex, the iso level of its surface.
    iso: Vec<f64>,
    /// Per surface: iso level and first triangle.
    parts: Vec<(f64, usize)>,
}

fn join(parts: &[(f64, Mesh)]) -> Res<Joined> {
    let mut j = Joined {
        positions: vec![],
        normals: vec![],
        triangles: vec![],
        iso: vec![],
        parts: vec![],
    };
    for (iso, m) in parts {
        let base = u32::try_from(j.positions.len())
            .ok()
            .filter(|b| b.checked_add(m.positions.len() as u32).is_some())
            .ok_or("the surfaces have more than 2^32 vertices together")?;
        j.parts.push((*iso, j.triangles.len()));
        j.positions.extend_from_slice(&m.positions);
        j.normals
            .extend(m.normals.iter().map(|n| [-n[0], -n[1], -n[2]]));
        j.triangles.extend(
            m.triangles
                .iter()
                .map(|t| [base + t[0], base + t[2], base + t[1]]),
        );
        j.iso.extend(std::iter::repeat_n(*iso, m.positions.len()));
    }
    Ok(j)
}

/// Writes the surfaces `parts` (iso level, mesh) to `path` in `format`, atomically
/// (see `btvol::io::write_atomic`).
pub fn write_mesh(path: &Path, parts: &[(f64, Mesh)], format: MeshFormat) -> Res<()> {
    let j = join(parts)?;
    btvol::io::write_atomic(path, |mut w: &mut dyn Write| {
        match format {
            MeshFormat::Ply => write_ply(&mut w, &j),
            MeshFormat::Obj => write_obj(&mut w, &j),
            MeshFormat::Stl => write_stl(&mut w, &j),
            MeshFormat::Vtp => write_vtp(&mut w, &j),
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

fn write_ply(w: &mut impl Write, m: &Joined) -> std::io::Result<()> {
    let several = m.parts.len() > 1;
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment btvol exact BT Volume isosurface\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n{}\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.positions.len(),
        if several { "property float iso\n" } else { "" },
        m.triangles.len()
    )?;
    for ((p, n), iso) in m.positions.iter().zip(&m.normals).zip(&m.iso) {
        for v in p.iter().chain(n) {
            w.write_all(&(*v as f32).to_le_bytes())?;
        }
        if several {
            w.write_all(&(*iso as f32).to_le_bytes())?;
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

fn write_obj(w: &mut impl Write, m: &Joined) -> std::io::Result<()> {
    writeln!(w, "# btvol exact BT Volume isosurface")?;
    for p in &m.positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for n in &m.normals {
        writeln!(w, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    for (k, &(iso, first)) in m.parts.iter().enumerate() {
        if m.parts.len() > 1 {
            writeln!(w, "g iso_{iso}")?;
        }
        let end = m.parts.get(k + 1).map_or(m.triangles.len(), |p| p.1);
        for t in &m.triangles[first..end] {
            let [a, b, c] = t.map(|i| i + 1);
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
        }
    }
    Ok(())
}

fn write_stl(w: &mut impl Write, m: &Joined) -> std::io::Result<()> {
    let mut header = [0u8; 80];
    let text = b"btvol exact BT Volume isosurface";
    header[..text.len()].copy_from_slice(text);
    w.write_all(&header)?;
    let n = u32::try_from(m.triangles.len()).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "STL holds at most 2^32 triangles",
        )
    })?;
    w.write_all(&n.to_le_bytes())?;
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let (u, v) = (sub(b, a), sub(c, a));
        let mut nrm = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let l = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
        if l > 0.0 {
            nrm = nrm.map(|x| x / l);
        }
        for v in nrm.iter().chain(&a).chain(&b).chain(&c) {
            w.write_all(&(*v as f32).to_le_bytes())?;
        }
        w.write_all(&[0, 0])?;
    }
    Ok(())
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Uncompressed bytes per zlib block of an appended VTK array (VTK's default).
const VTK_BLOCK: usize = 1 << 15;

/// One array of VTK's appended data, compressed as `vtkZLibDataCompressor` does: a
/// UInt64 header (block count, block size, last block's size, each block's compressed
/// size) followed by the zlib blocks.
fn compressed_block(bytes: &[u8]) -> std::io::Result<Vec<u8>> {
    let blocks: Vec<Vec<u8>> = bytes
        .chunks(VTK_BLOCK)
        .map(|c| {
            let mut z = ZlibEncoder::new(Vec::new(), Compression::fast());
            z.write_all(c)?;
            z.finish()
        })
        .collect::<std::io::Result<_>>()?;
    let last = match bytes.len() % VTK_BLOCK {
        0 if !bytes.is_empty() => VTK_BLOCK,
        r => r,
    };
    let mut out = Vec::new();
    for v in [blocks.len(), VTK_BLOCK, last]
        .into_iter()
        .chain(blocks.iter().map(Vec::len))
    {
        out.extend_from_slice(&(v as u64).to_le_bytes());
    }
    for b in blocks {
        out.extend_from_slice(&b);
    }
    Ok(out)
}

fn write_vtp(w: &mut impl Write, m: &Joined) -> std::io::Result<()> {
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
    let several = m.parts.len() > 1;
    let iso: Vec<u8> = m
        .iso
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect();
    // (section, type, name, components, bytes), in file order.
    let mut arrays = vec![("PointData", "Float32", "Normals", 3, f32s(&m.normals))];
    if several {
        arrays.push(("PointData", "Float32", "Iso", 1, iso));
    }
    arrays.push(("Points", "Float32", "Points", 3, f32s(&m.positions)));
    arrays.push(("Polys", "Int64", "connectivity", 1, conn));
    arrays.push(("Polys", "Int64", "offsets", 1, offsets));
    let blocks: Vec<Vec<u8>> = arrays
        .iter()
        .map(|a| compressed_block(&a.4))
        .collect::<std::io::Result<_>>()?;
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">"
    )?;
    writeln!(w, "  <PolyData>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        m.positions.len(),
        m.triangles.len()
    )?;
    let mut offset = 0;
    let mut open: Option<&str> = None;
    for (a, b) in arrays.iter().zip(&blocks) {
        if open != Some(a.0) {
            if let Some(s) = open {
                writeln!(w, "      </{s}>")?;
            }
            if a.0 == "PointData" {
                let scalars = if several { " Scalars=\"Iso\"" } else { "" };
                writeln!(w, "      <PointData Normals=\"Normals\"{scalars}>")?;
            } else {
                writeln!(w, "      <{}>", a.0)?;
            }
            open = Some(a.0);
        }
        writeln!(
            w,
            "        <DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{offset}\"/>",
            a.1, a.2, a.3
        )?;
        offset += b.len();
    }
    if let Some(s) = open {
        writeln!(w, "      </{s}>")?;
    }
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </PolyData>")?;
    write!(w, "  <AppendedData encoding=\"raw\">\n   _")?;
    for b in &blocks {
        w.write_all(b)?;
    }
    writeln!(w, "\n  </AppendedData>")?;
    writeln!(w, "</VTKFile>")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joined_surfaces_flip_to_vtk_orientation() {
        let m = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            normals: vec![[0.0, 0.0, 1.0]; 3],
            triangles: vec![[0, 1, 2]],
            iso: None,
        };
        let j = join(&[(1.0, m.clone()), (2.0, m)]).unwrap();
        assert_eq!(j.triangles, [[0, 2, 1], [3, 5, 4]]);
        assert_eq!(j.normals[4], [0.0, 0.0, -1.0]);
        assert_eq!(j.iso, [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
        assert_eq!(j.parts, [(1.0, 0), (2.0, 1)]);
    }

    #[test]
    fn compressed_blocks_have_vtk_headers() {
        let data: Vec<u8> = (0..VTK_BLOCK + 10).map(|i| (i % 7) as u8).collect();
        let b = compressed_block(&data).unwrap();
        let u = |k: usize| u64::from_le_bytes(b[8 * k..8 * k + 8].try_into().unwrap());
        assert_eq!((u(0), u(1), u(2)), (2, VTK_BLOCK as u64, 10));
        assert_eq!(b.len() as u64, 40 + u(3) + u(4));
        let mut out = Vec::new();
        let mut z = flate2::read::ZlibDecoder::new(&b[40..40 + u(3) as usize]);
        std::io::Read::read_to_end(&mut z, &mut out).unwrap();
        assert_eq!(out, data[..VTK_BLOCK]);
    }
}
