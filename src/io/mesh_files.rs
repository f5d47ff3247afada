//! Triangle mesh writers: binary little-endian PLY, Wavefront OBJ with normals, binary
//! STL and VTK XML PolyData (.vtp, zlib-compressed appended binary, as VTK's own
//! writer makes it). Every writer orients the surface as VTK's contour filters do
//! (vtkFlyingEdges3D, vtkMarchingCubes, the VTK filter `vtkBTIsosurface`): normals
//! towards lower values, triangles counter-clockwise around them. btvol's meshes point
//! the other way (towards higher values), so the writers flip both.

use std::io::Write;
use std::path::Path;

use flate2::{write::ZlibEncoder, Compression};

use crate::error::{Error, Result};
use crate::mesh::Mesh;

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
    /// Every format, in the order of [`MESH_EXTENSIONS`] (a function: cbindgen would
    /// export the type into the C header for an associated constant).
    #[must_use]
    pub fn all() -> [MeshFormat; 4] {
        [
            MeshFormat::Ply,
            MeshFormat::Obj,
            MeshFormat::Stl,
            MeshFormat::Vtp,
        ]
    }

    /// The format a file name's extension names (case-insensitive), if any.
    #[must_use]
    pub fn from_path(path: &Path) -> Option<MeshFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("ply") => Some(MeshFormat::Ply),
            Some("obj") => Some(MeshFormat::Obj),
            Some("stl") => Some(MeshFormat::Stl),
            Some("vtp") => Some(MeshFormat::Vtp),
            _ => None,
        }
    }

    /// The file name extension, without the dot.
    #[must_use]
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Ply => "ply",
            MeshFormat::Obj => "obj",
            MeshFormat::Stl => "stl",
            MeshFormat::Vtp => "vtp",
        }
    }
}

/// The mesh file extensions, as listed in messages.
pub const MESH_EXTENSIONS: &str = ".ply .obj .stl .vtp";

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

fn join(parts: &[(f64, Mesh)]) -> Result<Joined> {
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
            .ok_or_else(|| {
                Error::TooLarge("the surfaces have more than 2^32 vertices together".into())
            })?;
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
/// ([`write_atomic`](super::write_atomic)).
pub fn write_mesh(path: &Path, parts: &[(f64, Mesh)], format: MeshFormat) -> Result<()> {
    let j = join(parts)?;
    super::write_atomic(path, |mut w: &mut dyn Write| {
        match format {
            MeshFormat::Ply => write_ply(&mut w, &j),
            MeshFormat::Obj => write_obj(&mut w, &j),
            MeshFormat::Stl => write_stl(&mut w, &j),
            MeshFormat::Vtp => write_vtp(&mut w, &j),
        }
        .map_err(|e| {
            Error::Io(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })
    })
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

    /// The isosurface 2.5 of |p - c| on a 6^3 grid (a small closed sphere).
    fn sphere() -> Mesh {
        let bt = crate::fit::fit(
            &|p| ((p[0] - 3.0).powi(2) + (p[1] - 3.1).powi(2) + (p[2] - 2.9).powi(2)).sqrt(),
            &crate::fit::Grid {
                transform: crate::WorldTransform::default(),
                voxels: [6, 6, 6],
            },
            &crate::fit::FitOptions::default(),
        )
        .unwrap();
        crate::mesh::extract_mesh(&bt, 2.5, &crate::mesh::MeshOptions::default()).unwrap()
    }

    #[test]
    fn every_format_round_trips_counts_and_positions() {
        let m = sphere();
        let (nv, nt) = (m.positions.len(), m.triangles.len());
        assert!(nt > 100, "{nt} triangles");
        let dir = tempfile::tempdir().unwrap();
        for format in MeshFormat::all() {
            let path = dir.path().join(format!("s.{}", format.extension()));
            assert_eq!(MeshFormat::from_path(&path), Some(format));
            write_mesh(&path, &[(2.5, m.clone())], format).unwrap();
            let b = std::fs::read(&path).unwrap();
            let f = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
            match format {
                MeshFormat::Ply => {
                    let end = b"end_header\n";
                    let h = b.windows(end.len()).position(|w| w == end).unwrap() + end.len();
                    let header = std::str::from_utf8(&b[..h]).unwrap();
                    assert!(header.contains(&format!("element vertex {nv}\n")));
                    assert!(header.contains(&format!("element face {nt}\n")));
                    assert_eq!(b.len(), h + 24 * nv + 13 * nt);
                    for (k, p) in m.positions.iter().enumerate() {
                        let o = h + 24 * k;
                        assert_eq!([f(o), f(o + 4), f(o + 8)], p.map(|v| v as f32));
                    }
                    // The first triangle, flipped to VTK's orientation.
                    let t = m.triangles[0];
                    let o = h + 24 * nv;
                    let i = |o: usize| i32::from_le_bytes(b[o..o + 4].try_into().unwrap());
                    assert_eq!(b[o], 3);
                    assert_eq!(
                        [i(o + 1), i(o + 5), i(o + 9)],
                        [t[0], t[2], t[1]].map(|v| v as i32)
                    );
                }
                MeshFormat::Obj => {
                    let text = String::from_utf8(b).unwrap();
                    let count = |p: &str| text.lines().filter(|l| l.starts_with(p)).count();
                    assert_eq!((count("v "), count("vn "), count("f ")), (nv, nv, nt));
                    let first: Vec<f64> = text.lines().find(|l| l.starts_with("v ")).unwrap()[2..]
                        .split(' ')
                        .map(|v| v.parse().unwrap())
                        .collect();
                    assert_eq!(first, m.positions[0]);
                }
                MeshFormat::Stl => {
                    let n = u32::from_le_bytes(b[80..84].try_into().unwrap()) as usize;
                    assert_eq!((n, b.len()), (nt, 84 + 50 * nt));
                    let a = m.positions[m.triangles[0][0] as usize];
                    assert_eq!([f(96), f(100), f(104)], a.map(|v| v as f32));
                }
                MeshFormat::Vtp => {
                    let text = String::from_utf8_lossy(&b);
                    assert!(text.contains(&format!(
                        "NumberOfPoints=\"{nv}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" \
                         NumberOfStrips=\"0\" NumberOfPolys=\"{nt}\""
                    )));
                    // The first array (normals) decompresses to 3 floats per point.
                    let start = text.find("<AppendedData encoding=\"raw\">\n   _").unwrap() + 34;
                    let u = |k: usize| {
                        u64::from_le_bytes(b[start + 8 * k..start + 8 * k + 8].try_into().unwrap())
                    };
                    let blocks = u(0) as usize;
                    let mut out = Vec::new();
                    let mut at = start + 8 * (3 + blocks);
                    for k in 0..blocks {
                        let len = u(3 + k) as usize;
                        let mut z = flate2::read::ZlibDecoder::new(&b[at..at + len]);
                        std::io::Read::read_to_end(&mut z, &mut out).unwrap();
                        at += len;
                    }
                    assert_eq!(out.len(), 12 * nv);
                    let n0 = f32::from_le_bytes(out[0..4].try_into().unwrap());
                    assert_eq!(n0, -m.normals[0][0] as f32);
                }
            }
        }
        // An unknown extension names no format; an unwritable path is an error.
        assert_eq!(MeshFormat::from_path(Path::new("a.xyz")), None);
        let bad = dir.path().join("missing").join("s.ply");
        assert!(write_mesh(&bad, &[(2.5, m)], MeshFormat::Ply).is_err());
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
