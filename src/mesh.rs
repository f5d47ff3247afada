//! Triangle meshes of the exact BT isosurface: marching tetrahedra on a Kuhn grid `s`
//! times finer than the BT grid (its tetrahedra nest inside the BT tetrahedra, so every
//! fine edge lies in one Bezier tetrahedron), with every vertex placed at the exact root
//! of the cubic along its edge.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::bezier;
use crate::btvolume::{ActiveCubes, BtVolume};
use crate::error::{invalid, memory_limit, Error, Result};
use crate::lattice::{barycentric, tet_vertices};
use crate::progress::Progress;
use crate::reconstruction::Normals;
use crate::render::camera::{cross, dot, normalize, sub};
use crate::roots;

/// A triangle mesh in world coordinates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Unit normals (the field gradient's direction, towards higher values).
    pub normals: Vec<[f64; 3]>,
    /// Vertex indices, counter-clockwise seen from the side the normals point to.
    pub triangles: Vec<[u32; 3]>,
    /// The iso value it was extracted at (None for meshes made otherwise).
    pub iso: Option<f64>,
}

impl Mesh {
    /// Total area.
    #[must_use]
    pub fn area(&self) -> f64 {
        self.triangles.iter().map(|t| triangle_area(self, t)).sum()
    }

    /// Normal turning rate (radians per world unit): over the mesh's edges, the sum of
    /// the angles between the two end points' normals over the sum of the edge lengths.
    /// A measure of how rough the shading looks: ripples and seams in the normals raise
    /// it, a smooth surface of the same shape keeps it at its curvature. 0 for a mesh
    /// without edges.
    #[must_use]
    pub fn normal_turning_rate(&self) -> f64 {
        let mut edges: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.par_sort_unstable();
        edges.dedup();
        // Fixed chunks summed in order: the same bits for any thread count.
        let sums: Vec<(f64, f64)> = edges
            .par_chunks(4096)
            .map(|chunk| {
                chunk.iter().fold((0.0, 0.0), |acc, &(a, b)| {
                    let (na, nb) = (self.normals[a as usize], self.normals[b as usize]);
                    let d = sub(self.positions[a as usize], self.positions[b as usize]);
                    (
                        acc.0 + dot(na, nb).clamp(-1.0, 1.0).acos(),
                        acc.1 + dot(d, d).sqrt(),
                    )
                })
            })
            .collect();
        let (angle, length) = sums.iter().fold((0.0, 0.0), |x, y| (x.0 + y.0, x.1 + y.1));
        if length > 0.0 {
            angle / length
        } else {
            0.0
        }
    }
}

fn triangle_area(m: &Mesh, t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| m.positions[i as usize]);
    let n = cross(sub(b, a), sub(c, a));
    0.5 * dot(n, n).sqrt()
}

/// Options of [`extract_mesh`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshOptions {
    /// Fine cells per BT cube edge (1..=8); more gives smaller triangles.
    pub subdivisions: usize,
    /// Which gradient gives the vertex normals (default: the kernel reconstruction's,
    /// continuous across faces, where the BT Volume knows it).
    pub normals: Normals,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            subdivisions: crate::defaults::MESH_SUBDIVISIONS,
            normals: Normals::default(),
        }
    }
}

/// Field value at a fine-grid point given in integer fine units: computed from the
/// point alone, so every fine cube that shares the point sees the same value.
#[inline]
fn fine_value(bt: &BtVolume, view: &ActiveCubes<'_>, s: usize, p: [usize; 3]) -> f64 {
    let q = [
        p[0] as f64 / s as f64,
        p[1] as f64 / s as f64,
        p[2] as f64 / s as f64,
    ];
    let (c, h, f) = bt.dims().locate(q);
    bezier::eval(&view.tet_coefficients(&bt.dims(), c, h), barycentric(f, h))
}

/// Peak bytes per triangle while a mesh is extracted: the per-cube triangle lists
/// (48), the indexed triangles (12) and, for about one vertex per triangle, the edge
/// map and the positions and normals (about 100).
const MESH_BYTES_PER_TRIANGLE: usize = 160;

/// The most triangles one mesh may have: vertex indices are u32 (a mesh has at most
/// 3 vertices per triangle), and the memory limit.
fn max_triangles() -> usize {
    (u32::MAX as usize / 3).min(memory_limit() / MESH_BYTES_PER_TRIANGLE)
}

/// Extracts the isosurface `iso` as a triangle mesh. Fails with [`Error::TooLarge`]
/// (without finishing the work) once the mesh would exceed `u32::MAX / 3` triangles
/// or, at about 160 bytes per triangle, the memory limit
/// ([`memory_limit`](crate::error::memory_limit)).
pub fn extract_mesh(bt: &BtVolume, iso: f64, opts: &MeshOptions) -> Result<Mesh> {
    extract_mesh_box(bt, iso, opts, [0; 3], bt.dims().cubes)
}

/// Extracts the part of the isosurface `iso` inside the cubes `lo <= c < hi` (BT cube
/// indices per axis). Every triangle lies in one cube, so boxes that tile the volume
/// give meshes whose triangles add up to [`extract_mesh`]'s; vertices on a shared face
/// appear in both meshes, at the same position. With `lo = 0`, `hi = cubes` it is
/// [`extract_mesh`], vertex for vertex.
pub fn extract_mesh_box(
    bt: &BtVolume,
    iso: f64,
    opts: &MeshOptions,
    lo: [usize; 3],
    hi: [usize; 3],
) -> Result<Mesh> {
    extract_mesh_box_with_progress(bt, iso, opts, lo, hi, &Progress::none())
}

/// [`extract_mesh_box`] reporting to `progress`; [`Error::Cancelled`] when it is
/// cancelled. (`lo = 0`, `hi = cubes` for the whole surface.)
pub fn extract_mesh_box_with_progress(
    bt: &BtVolume,
    iso: f64,
    opts: &MeshOptions,
    lo: [usize; 3],
    hi: [usize; 3],
    progress: &Progress,
) -> Result<Mesh> {
    let stage = progress.stage();
    let cubes = bt.dims().cubes;
    if (0..3).any(|a| lo[a] > hi[a] || hi[a] > cubes[a]) {
        return Err(invalid(format!(
            "cube box {lo:?}..{hi:?} is not inside the {cubes:?} cubes"
        )));
    }
    if !iso.is_finite() {
        return Err(invalid(format!("iso value {iso} is not finite")));
    }
    bt.check_isos([iso])?;
    if !(1..=8).contains(&opts.subdivisions) {
        return Err(invalid("subdivisions must be in 1..=8"));
    }
    stage.report(0.0)?;
    let s = opts.subdivisions;
    let view = bt.active_in(&[iso], stage.sub(0.0, 0.3))?;
    // PASS 1: the cubes of the box whose range contains the iso value.
    let active: Vec<[usize; 3]> = (lo[2]..hi[2])
        .flat_map(|z| (lo[1]..hi[1]).flat_map(move |y| (lo[0]..hi[0]).map(move |x| [x, y, z])))
        .filter(|&c| {
            let r = view.cube_range(c, c[0] + cubes[0] * (c[1] + cubes[1] * c[2]));
            r[0] as f64 <= iso && iso <= r[1] as f64
        })
        .collect();
    // PASS 2: per active cube, marching tetrahedra on its fine cells. Edges are keyed by
    // their fine end points so neighbouring cubes produce the same vertex.
    type Edge = (u64, u64);
    let fp = [s * cubes[0] + 1, s * cubes[1] + 1, s * cubes[2] + 1];
    let key = |p: [usize; 3]| (p[0] + fp[0] * (p[1] + fp[1] * p[2])) as u64;
    let cap = max_triangles();
    let made = AtomicUsize::new(0);
    let done = stage.sub(0.3, 0.8).counter(active.len());
    let per_cube: Vec<Vec<[Edge; 3]>> = active
        .par_iter()
        .map(|&c| {
            done.add(1)?;
            if made.load(Ordering::Relaxed) > cap {
                return Ok(Vec::new());
            }
            let base = [c[0] * s, c[1] * s, c[2] * s];
            let n = s + 1;
            let mut vals = vec![0.0; n * n * n];
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        vals[i + n * (j + n * k)] =
                            fine_value(bt, &view, s, [base[0] + i, base[1] + j, base[2] + k]) - iso;
                    }
                }
            }
            let mut tris = Vec::new();
            for k in 0..s {
                for j in 0..s {
                    for i in 0..s {
                        for h in 0..6 {
                            let vs = tet_vertices(h)
                                .map(|v| [i + v[0] as usize, j + v[1] as usize, k + v[2] as usize]);
                            let f = vs.map(|v| vals[v[0] + n * (v[1] + n * v[2])]);
                            let g =
                                vs.map(|v| key([base[0] + v[0], base[1] + v[1], base[2] + v[2]]));
                            march_tet(&f, &g, &mut tris);
                        }
                    }
                }
            }
            made.fetch_add(tris.len(), Ordering::Relaxed);
            Ok(tris)
        })
        .collect::<Result<_>>()?;
    let made = made.into_inner();
    if made > cap {
        return Err(Error::TooLarge(format!(
            "the isosurface {iso} at {s} subdivisions has more than {cap} triangles \
             (the u32 index and memory limits); use fewer subdivisions"
        )));
    }
    // PASS 3: one vertex per cut edge, at the exact root along the edge.
    let mut index: HashMap<Edge, u32> = HashMap::new();
    let mut edges: Vec<Edge> = Vec::new();
    let mut triangles = Vec::new();
    for tris in &per_cube {
        for t in tris {
            let ids = t.map(|e| {
                *index.entry(e).or_insert_with(|| {
                    edges.push(e);
                    (edges.len() - 1) as u32
                })
            });
            triangles.push(ids);
        }
    }
    let unkey = |k: u64| {
        let k = k as usize;
        [k % fp[0], (k / fp[0]) % fp[1], k / (fp[0] * fp[1])]
    };
    stage.report(0.85)?;
    let done = stage.sub(0.85, 1.0).counter(edges.len());
    let verts: Vec<([f64; 3], [f64; 3])> = edges
        .par_iter()
        .map(|&(a, b)| {
            done.add(1)?;
            Ok(edge_vertex(
                bt,
                &view,
                s,
                unkey(a),
                unkey(b),
                iso,
                opts.normals,
            ))
        })
        .collect::<Result<_>>()?;
    let mut mesh = Mesh {
        positions: verts.iter().map(|v| v.0).collect(),
        normals: verts.iter().map(|v| v.1).collect(),
        triangles,
        iso: Some(iso),
    };
    orient(&mut mesh);
    Ok(mesh)
}

/// Marching tetrahedra on one fine tetrahedron: `f` are values minus iso at its 4
/// vertices (>= 0 counts as inside), `g` their keys. Emits cut edges per triangle.
fn march_tet(f: &[f64; 4], g: &[u64; 4], out: &mut Vec<[(u64, u64); 3]>) {
    let e = |a: usize, b: usize| {
        if g[a] < g[b] {
            (g[a], g[b])
        } else {
            (g[b], g[a])
        }
    };
    let inside: Vec<usize> = (0..4).filter(|&i| f[i] >= 0.0).collect();
    let outside: Vec<usize> = (0..4).filter(|&i| f[i] < 0.0).collect();
    match inside.len() {
        1 | 3 => {
            let (lone, others) = if inside.len() == 1 {
                (inside[0], &outside)
            } else {
                (outside[0], &inside)
            };
            out.push([e(lone, others[0]), e(lone, others[1]), e(lone, others[2])]);
        }
        2 => {
            let (a, b) = (inside[0], inside[1]);
            let (c, d) = (outside[0], outside[1]);
            out.push([e(a, c), e(a, d), e(b, d)]);
            out.push([e(a, c), e(b, d), e(b, c)]);
        }
        _ => {}
    }
}

/// Vertex on the fine edge `a-b` (fine units): the root of the exact cubic along it,
/// and the unit shading normal there.
fn edge_vertex(
    bt: &BtVolume,
    view: &ActiveCubes<'_>,
    s: usize,
    a: [usize; 3],
    b: [usize; 3],
    iso: f64,
    normals: Normals,
) -> ([f64; 3], [f64; 3]) {
    let to_cube = |p: [usize; 3]| {
        [
            p[0] as f64 / s as f64,
            p[1] as f64 / s as f64,
            p[2] as f64 / s as f64,
        ]
    };
    let (pa, pb) = (to_cube(a), to_cube(b));
    let mid = [
        0.5 * (pa[0] + pb[0]),
        0.5 * (pa[1] + pb[1]),
        0.5 * (pa[2] + pb[2]),
    ];
    let (c, h, _) = bt.dims().locate(mid);
    let local = |p: [f64; 3]| [p[0] - c[0] as f64, p[1] - c[1] as f64, p[2] - c[2] as f64];
    let (la, lb) = (barycentric(local(pa), h), barycentric(local(pb), h));
    let coeffs = view.tet_coefficients(&bt.dims(), c, h);
    let cubic = bezier::restrict_to_segment(&coeffs, la, lb);
    let shifted = [
        cubic[0] - iso,
        cubic[1] - iso,
        cubic[2] - iso,
        cubic[3] - iso,
    ];
    let rs = roots::roots(&shifted);
    let lin = shifted[0] / (shifted[0] - shifted[3]);
    let t = if rs.is_empty() {
        // Rounding put both ends on one side: take the end nearer the surface.
        if shifted[0].abs() <= shifted[3].abs() {
            0.0
        } else {
            1.0
        }
    } else {
        // Of several roots, the one nearest the linear estimate.
        *rs.as_slice()
            .iter()
            .min_by(|x, y| (*x - lin).abs().total_cmp(&(*y - lin).abs()))
            .unwrap_or(&0.5)
    };
    let l: [f64; 4] = std::array::from_fn(|i| la[i] + t * (lb[i] - la[i]));
    let (_, g) = bezier::eval_with_gradient(&coeffs, h, l);
    let tr = bt.transform();
    let r = bt.refinement() as f64;
    let cube_pt = [
        pa[0] + t * (pb[0] - pa[0]),
        pa[1] + t * (pb[1] - pa[1]),
        pa[2] + t * (pb[2] - pa[2]),
    ];
    let world = tr.to_world([cube_pt[0] / r, cube_pt[1] / r, cube_pt[2] / r]);
    let gw = tr.gradient_to_world(g.map(|v| v * r));
    (world, normalize(bt.shading_gradient(world, gw, normals)))
}

/// Orders each triangle counter-clockwise around the mean vertex normal.
fn orient(m: &mut Mesh) {
    let (pos, nor) = (&m.positions, &m.normals);
    m.triangles.par_iter_mut().for_each(|t| {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let face = cross(sub(b, a), sub(c, a));
        let n = [0, 1, 2].iter().fold([0.0; 3], |acc, &k| {
            let v = nor[t[k] as usize];
            [acc[0] + v[0], acc[1] + v[1], acc[2] + v[2]]
        });
        if dot(face, n) < 0.0 {
            t.swap(1, 2);
        }
    });
}
