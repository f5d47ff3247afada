//! Triangle meshes of the exact BT isosurface, every vertex on it: error-driven meshes
//! ([`adaptive`], the default: marching-cubes-sized triangles, refined where they leave
//! the surface by more than a tolerance) or uniform ones ([`tetrahedra`]: marching
//! tetrahedra on a grid `s` times finer than the BT grid).

mod adaptive;
mod tetrahedra;

use rayon::prelude::*;

use crate::bezier;
use crate::btvolume::{ActiveCubes, BtVolume};
use crate::error::{invalid, memory_limit, Result};
use crate::lattice::barycentric;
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
        let mut edges = self.sorted_edges();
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

    /// Edges not shared by exactly two triangles that run along them in opposite
    /// directions: 0 for a closed, consistently oriented surface (a surface cut by the
    /// volume's boundary has its rim here).
    #[must_use]
    pub fn open_edges(&self) -> usize {
        self.open_edge_list().len()
    }

    /// The directed edges `(a, b)` of [`Self::open_edges`]: those whose triangle has no
    /// neighbour with the edge `(b, a)`, or that more than one triangle has, sorted.
    #[must_use]
    pub fn open_edge_list(&self) -> Vec<(u32, u32)> {
        let mut directed: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .collect();
        directed.par_sort_unstable();
        let has = |e: (u32, u32)| directed.binary_search(&e).is_ok();
        directed
            .par_chunk_by(|a, b| a == b)
            .filter(|run| run.len() != 1 || !has((run[0].1, run[0].0)))
            .map(|run| run[0])
            .collect()
    }

    /// Edges with more than two triangles (counted among [`Self::open_edges`] too).
    #[must_use]
    pub fn nonmanifold_edges(&self) -> usize {
        self.sorted_edges()
            .par_chunk_by(|a, b| a == b)
            .filter(|run| run.len() > 2)
            .count()
    }

    /// Every triangle's three edges as (lower, upper) vertex pairs, sorted (an edge
    /// once per triangle).
    fn sorted_edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.par_sort_unstable();
        edges
    }
}

/// How far a mesh's flat triangles lie from the exact isosurface, in voxels (the
/// smallest sample spacing), measured at 10 points per triangle (the centre, the edge
/// midpoints and 6 points between): each point's distance to the nearer of two points
/// of the surface, the nearest along the triangle's normal and its projection along
/// the gradient (Newton), an upper bound of its distance to the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurfaceDistance {
    /// Largest distance.
    pub max: f64,
    /// Mean distance.
    pub mean: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Points whose normal line meets no surface within the triangle's longest edge (or
    /// a voxel), and points of triangles without area: left out of the figures.
    pub unreached: usize,
}

/// [`SurfaceDistance`] of `mesh` from the exact surface of its level in `bt`.
pub fn surface_distance(bt: &BtVolume, mesh: &Mesh) -> Result<SurfaceDistance> {
    let iso = mesh
        .iso
        .ok_or_else(|| invalid("the mesh has no iso level to measure against"))?;
    bt.check_isos([iso])?;
    crate::error::check_memory(mesh.triangles.len().saturating_mul(80), "the distances")?;
    let voxel = bt
        .transform()
        .spacing
        .iter()
        .fold(f64::INFINITY, |m, &v| m.min(v));
    let value = |p: [f64; 3]| bt.value(p);
    let field = &|p: [f64; 3]| bt.value_gradient(p);
    const POINTS: [[f64; 3]; 10] = [
        [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
        [0.5, 0.5, 0.0],
        [0.0, 0.5, 0.5],
        [0.5, 0.0, 0.5],
        [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
        [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
        [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
        [0.25, 0.75, 0.0],
        [0.0, 0.25, 0.75],
        [0.75, 0.0, 0.25],
    ];
    let mut d: Vec<f64> = mesh
        .triangles
        .par_iter()
        .flat_map_iter(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let reach = [sub(b, a), sub(c, b), sub(a, c)]
                .iter()
                .fold(voxel, |m, e| m.max(dot(*e, *e).sqrt()));
            let face = cross(sub(b, a), sub(c, a));
            let value = &value;
            POINTS.iter().map(move |w| {
                if dot(face, face) == 0.0 {
                    return f64::NAN;
                }
                let p = std::array::from_fn(|k| w[0] * a[k] + w[1] * b[k] + w[2] * c[k]);
                let along =
                    adaptive::root_along(value, p, normalize(face), iso, reach, 1e-9 * voxel, None)
                        .map(|t| t.abs());
                let newton =
                    crate::sampling::project_onto_level(field, p, iso, 1e-9 * voxel, reach)
                        .map(|q| dot(sub(q, p), sub(q, p)).sqrt());
                // Any point of the surface bounds the distance: the nearer of the two.
                match (along, newton) {
                    (Some(x), Some(y)) => x.min(y) / voxel,
                    (Some(x), None) | (None, Some(x)) => x / voxel,
                    (None, None) => f64::NAN,
                }
            })
        })
        .collect();
    let unreached = d.iter().filter(|v| v.is_nan()).count();
    d.retain(|v| !v.is_nan());
    d.par_sort_unstable_by(f64::total_cmp);
    let n = d.len();
    Ok(if n == 0 {
        SurfaceDistance {
            unreached,
            ..SurfaceDistance::default()
        }
    } else {
        SurfaceDistance {
            max: d[n - 1],
            mean: d.iter().sum::<f64>() / n as f64,
            p999: d[((n - 1) as f64 * 0.999) as usize],
            unreached,
        }
    })
}

fn triangle_area(m: &Mesh, t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| m.positions[i as usize]);
    let n = cross(sub(b, a), sub(c, a));
    0.5 * dot(n, n).sqrt()
}

/// Options of [`extract_mesh`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshOptions {
    /// 0 (the default): an error-driven mesh, refined to `tolerance`; 1..=8: a uniform
    /// mesh of marching tetrahedra on this many fine cells per BT cube edge (every
    /// triangle inside one fine tetrahedron; about `3 s^2` times marching cubes'
    /// triangles).
    pub subdivisions: usize,
    /// Error-driven meshes: how far, in voxels (the smallest sample spacing), the flat
    /// triangles may stay from the exact surface, measured at their edge midpoints and
    /// centres (> 0; default [`MESH_TOLERANCE`](crate::defaults::MESH_TOLERANCE)).
    pub tolerance: f64,
    /// Which gradient gives the vertex normals (default: the kernel reconstruction's,
    /// continuous across faces, where the BT Volume knows it).
    pub normals: Normals,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            subdivisions: crate::defaults::MESH_SUBDIVISIONS,
            tolerance: crate::defaults::MESH_TOLERANCE,
            normals: Normals::default(),
        }
    }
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

/// Extracts the isosurface `iso` as a triangle mesh. Fails with [`Error::TooLarge`](crate::Error::TooLarge)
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

/// [`extract_mesh_box`] reporting to `progress`; [`Error::Cancelled`](crate::Error::Cancelled) when it is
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
    if opts.subdivisions > 8 {
        return Err(invalid(
            "subdivisions must be 0 (error-driven) or in 1..=8 (uniform)",
        ));
    }
    if opts.subdivisions == 0 && !(opts.tolerance > 0.0 && opts.tolerance.is_finite()) {
        return Err(invalid(format!(
            "mesh tolerance {} is not a positive number of voxels",
            opts.tolerance
        )));
    }
    stage.report(0.0)?;
    let view = bt.active_in(&[iso], stage.sub(0.0, 0.3))?;
    // The cubes of the box whose range contains the iso value.
    let active: Vec<[usize; 3]> = (lo[2]..hi[2])
        .flat_map(|z| (lo[1]..hi[1]).flat_map(move |y| (lo[0]..hi[0]).map(move |x| [x, y, z])))
        .filter(|&c| {
            let r = view.cube_range(c, c[0] + cubes[0] * (c[1] + cubes[1] * c[2]));
            r[0] as f64 <= iso && iso <= r[1] as f64
        })
        .collect();
    let mesh = if opts.subdivisions == 0 {
        adaptive::mesh(
            bt,
            &view,
            iso,
            opts.tolerance,
            opts.normals,
            &active,
            stage.sub(0.3, 1.0),
        )?
    } else {
        tetrahedra::mesh(
            bt,
            &view,
            iso,
            opts.subdivisions,
            opts.normals,
            &active,
            stage.sub(0.3, 1.0),
        )?
    };
    Ok(mesh)
}

/// Vertex on the fine edge `a-b` (fine units): the root of the exact cubic along it,
/// and the BT field's world gradient there.
fn edge_vertex(
    bt: &BtVolume,
    view: &ActiveCubes<'_>,
    s: usize,
    a: [usize; 3],
    b: [usize; 3],
    iso: f64,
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
    (world, tr.gradient_to_world(g.map(|v| v * r)))
}
