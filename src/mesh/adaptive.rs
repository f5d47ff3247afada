//! Error-driven meshes: about marching cubes' triangles where they suffice, refined
//! where they leave the exact surface.
//!
//! **Base mesh.** Per active cube, the surface's boundary loops on the cube's faces,
//! with the faces split along the BT tetrahedra's own diagonals (from a face's lowest
//! corner to its highest). A loop keeps only its vertices on the cube's axis edges, at
//! the exact root of the cubic along the edge, and is triangulated as a fan with no
//! diagonal in a cube face (which the neighbour might take too), or, where every fan
//! has one (loops over ambiguous faces), as triangles to a surface point near its
//! centre. The case table (256 corner sign patterns) is made from that rule, so two
//! cubes that share a face see the same segments on it: the mesh is watertight and
//! manifold wherever marching tetrahedra's is, ambiguous faces included, with marching
//! cubes' triangle count.
//!
//! **Refinement.** An edge whose midpoint lies farther than 3/4 of the tolerance from
//! the surface is split at the surface point on the line through the midpoint along
//! the ends' mean normal, and each triangle is split into 2, 3 or 4 along its split
//! edges. A triangle with no split edge whose centre lies farther than the tolerance
//! has its longest edge off the rim (the cube-face edges) split too, both its triangles
//! being in the same cube and still refined, or, without such an edge, its centre's
//! surface point added. Repeated on the new triangles, at most [`MAX_LEVELS`] times. A rim edge's
//! decision depends only on its own ends, so neighbours (also in another box of
//! [`super::extract_mesh_box`]) split a shared edge alike and the mesh stays
//! watertight; every vertex is on the exact surface. Edges across a fold (end normals
//! a right angle or more apart) and edges of a few tolerances are left alone. The
//! refinement follows the BT field's own normals; the mesh gets the shading normals.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::{edge_vertex, max_triangles, Mesh};
use crate::btvolume::{ActiveCubes, BtVolume};
use crate::error::{Error, Result};
use crate::progress::Stage;
use crate::reconstruction::Normals;
use crate::render::camera::{cross, dot, normalize, sub};

/// Refinement rounds at most (each splits a triangle into at most 4).
const MAX_LEVELS: usize = 6;

/// The share of the tolerance an edge's midpoint may stay from the surface. Over a
/// curved patch a triangle's centre lies about 4/3 as far as its edges' midpoints (on
/// a sphere), so edges within 3/4 of the tolerance keep the whole triangle within it.
const EDGE_SHARE: f64 = 0.75;

/// Edges no longer than this many tolerances are not split.
const MIN_SPLIT: f64 = 4.0;

/// Fans whose worst cosine is within this of the best one count as equal.
const FAN_MARGIN: f64 = 1e-6;

/// Cubes per parallel job (results are joined in cube order, for any thread count).
const CHUNK: usize = 1024;

/// Corner `i` of the unit cube: bit 0 is x, bit 1 y, bit 2 z.
fn corner(i: u8) -> [usize; 3] {
    [
        (i & 1) as usize,
        (i >> 1 & 1) as usize,
        (i >> 2 & 1) as usize,
    ]
}

/// The cube's faces as 12 triangles of corner indices, counter-clockwise seen from
/// outside; each face split along its diagonal from its lowest to its highest corner
/// (the diagonal of the BT tetrahedra on that face).
fn face_triangles() -> [[u8; 3]; 12] {
    let mut out = [[0u8; 3]; 12];
    let mut n = 0;
    for a in 0..3 {
        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
        for side in 0..2u8 {
            let base = side << a;
            let (q00, q10, q11, q01) = (base, base | 1 << u, base | 1 << u | 1 << v, base | 1 << v);
            // e_u x e_v = e_a: (q00, q10, q11) is counter-clockwise around +e_a.
            let pair = if side == 1 {
                [[q00, q10, q11], [q00, q11, q01]]
            } else {
                [[q00, q11, q10], [q00, q01, q11]]
            };
            out[n] = pair[0];
            out[n + 1] = pair[1];
            n += 2;
        }
    }
    out
}

/// The cube's axis edge from corner `lo` along axis `a` (bit `a` of `lo` clear), as
/// `4 a + ` the other two bits of `lo`.
fn axis_edge(lo: u8, a: usize) -> u8 {
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    (4 * a as u8) | (lo >> u & 1) | (lo >> v & 1) << 1
}

/// Corner and axis of the cube's axis edge `e` (see [`axis_edge`]).
fn axis_edge_corner(e: u8) -> (u8, usize) {
    let a = (e / 4) as usize;
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    ((e & 1) << u | (e >> 1 & 1) << v, a)
}

/// The cube faces that hold axis edge `e` (see [`axis_edge`]), as bits `2 axis + side`.
fn axis_edge_faces(e: u8) -> u8 {
    let a = (e / 4) as usize;
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    1 << (2 * u + (e & 1) as usize) | 1 << (2 * v + (e >> 1 & 1) as usize)
}

/// Per corner sign pattern (bit `i` set where corner `i` is inside, value >= iso), the
/// surface's loops as axis edges in order: the inside lies on a loop's left seen from
/// outside the cube, so a fan over a loop turns counter-clockwise around the normal
/// that points to higher values.
fn loop_table() -> &'static [Vec<Vec<u8>>; 256] {
    static TABLE: OnceLock<[Vec<Vec<u8>>; 256]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let faces = face_triangles();
        std::array::from_fn(|mask| {
            let inside = |i: u8| mask >> i & 1 == 1;
            let pair = |p: u8, q: u8| (p.min(q), p.max(q));
            // next[edge] = the edge the contour goes to, crossing one face triangle.
            let mut next = std::collections::BTreeMap::new();
            for t in faces {
                for k in 0..3 {
                    let (p, q, r) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                    // Leave the inside across p-q, come back across r-p.
                    if inside(p) && !inside(q) {
                        let back = if inside(r) { pair(q, r) } else { pair(r, p) };
                        next.insert(pair(p, q), back);
                    }
                }
            }
            let mut loops = Vec::new();
            let mut seen = std::collections::BTreeSet::new();
            for &start in next.keys() {
                if seen.contains(&start) {
                    continue;
                }
                let mut lp = Vec::new();
                let mut e = start;
                while seen.insert(e) {
                    let (p, q) = e;
                    if (p ^ q).count_ones() == 1 {
                        lp.push(axis_edge(p, (p ^ q).trailing_zeros() as usize));
                    }
                    e = next[&e];
                }
                // A loop over fewer than 3 axis edges spans no area: its two
                // segments are the neighbours' shared edges, each used once there.
                if lp.len() >= 3 {
                    loops.push(lp);
                }
            }
            loops
        })
    })
}

/// A vertex: position and unit normal.
type Vertex = ([f64; 3], [f64; 3]);

/// Marks a base triangle's vertex as its chunk's loop centre `i & !FRESH` (cut edge
/// vertices are below `2^31`).
const FRESH: u32 = 1 << 31;

/// A loop of [`loop_table`]: the corner sign pattern and the loop's place in its list.
type LoopRef = (u8, u8);

/// The error-driven mesh of `iso` over the `active` cubes (see the module doc);
/// `tolerance` in voxels.
pub(super) fn mesh(
    bt: &BtVolume,
    view: &ActiveCubes<'_>,
    iso: f64,
    tolerance: f64,
    normals: Normals,
    active: &[[usize; 3]],
    stage: Stage<'_>,
) -> Result<Mesh> {
    let table = loop_table();
    let dims = bt.dims();
    let cubes = dims.cubes;
    let grid = [cubes[0] + 1, cubes[1] + 1, cubes[2] + 1];
    let corner_index = |p: [usize; 3]| (p[0] + grid[0] * (p[1] + grid[1] * p[2])) as u64;
    // Per cube: its loops as global axis edge keys (3 * corner + axis), and per loop
    // its table entry (sign pattern, loop).
    let done = stage.sub(0.0, 0.4).counter(active.len());
    let per_chunk: Vec<(Vec<u64>, Vec<LoopRef>)> = active
        .par_chunks(CHUNK)
        .map(|chunk| {
            let (mut keys, mut loops) = (Vec::new(), Vec::new());
            for &c in chunk {
                let f = view.corner_values(&dims, c);
                let mask = (0..8).filter(|&i| f[i] >= iso).fold(0, |m, i| m | 1 << i);
                for (j, lp) in table[mask].iter().enumerate() {
                    loops.push((mask as u8, j as u8));
                    keys.extend(lp.iter().map(|&e| {
                        let (lo, a) = axis_edge_corner(e);
                        let o = corner(lo);
                        3 * corner_index([c[0] + o[0], c[1] + o[1], c[2] + o[2]]) + a as u64
                    }));
                }
            }
            done.add(chunk.len())?;
            Ok((keys, loops))
        })
        .collect::<Result<_>>()?;
    // One vertex per cut axis edge, at the exact root along it.
    let mut edges: Vec<u64> = per_chunk.iter().flat_map(|c| c.0.iter().copied()).collect();
    edges.par_sort_unstable();
    edges.dedup();
    if edges.len() > u32::MAX as usize / 2 {
        return Err(too_large(iso));
    }
    let unkey = |k: u64| {
        let (ci, a) = ((k / 3) as usize, (k % 3) as usize);
        let p = [
            ci % grid[0],
            (ci / grid[0]) % grid[1],
            ci / (grid[0] * grid[1]),
        ];
        let mut q = p;
        q[a] += 1;
        (p, q)
    };
    stage.report(0.4)?;
    let done = stage.sub(0.4, 0.6).counter(edges.len());
    let verts: Vec<Vertex> = edges
        .par_iter()
        .map(|&k| {
            done.add(1)?;
            let (p, q) = unkey(k);
            let (world, g) = edge_vertex(bt, view, 1, p, q, iso);
            Ok((world, normalize(g)))
        })
        .collect::<Result<_>>()?;
    let (mut positions, mut vertex_normals): (Vec<_>, Vec<_>) = verts.into_iter().unzip();
    let mirrored = bt.transform().is_mirrored();
    let voxel = bt
        .transform()
        .spacing
        .iter()
        .fold(f64::INFINITY, |m, &v| m.min(v));
    let surface = Surface {
        bt,
        view,
        iso,
        tol: tolerance * voxel,
        exact: 1e-9 * voxel,
        extent: bt.extent_voxels(),
    };
    // Base triangles: a fan over each loop (see [`fan`]), or, where every fan has a
    // diagonal in a cube face, triangles to a surface point near the loop's centre. The
    // loops' edges are the rim, the edges on cube faces (shared with the neighbouring
    // cube).
    let base: Vec<(Vec<Todo>, Vec<Vertex>)> = per_chunk
        .par_iter()
        .map(|(keys, loops)| {
            let (mut tris, mut centres) = (Vec::new(), Vec::new());
            let mut at = 0;
            for &(mask, j) in loops {
                let lp = &table[mask as usize][j as usize];
                let mut ids: Vec<u32> = keys[at..at + lp.len()]
                    .iter()
                    .map(|k| edges.binary_search(k).unwrap_or(0) as u32)
                    .collect();
                let mut faces: Vec<u8> = lp.iter().map(|&e| axis_edge_faces(e)).collect();
                // A mirroring direction matrix turns the loops around in world space.
                if mirrored {
                    ids.reverse();
                    faces.reverse();
                }
                at += lp.len();
                if fan(&ids, &faces, &positions, &vertex_normals, &mut tris) {
                    continue;
                }
                let pts: Vec<[f64; 3]> = ids.iter().map(|&i| positions[i as usize]).collect();
                match surface.loop_centre(&pts) {
                    Some(v) => {
                        let c = FRESH | centres.len() as u32;
                        centres.push(v);
                        let n = ids.len();
                        tris.extend((0..n).map(|i| Todo {
                            v: [ids[i], ids[(i + 1) % n], c],
                            rim: 0b001,
                            fine: 0,
                        }));
                    }
                    // Without one, the fan from the loop's first vertex.
                    None => {
                        tris.extend((1..ids.len() - 1).map(|k| loop_triangle(&ids, 0, k, k + 1)))
                    }
                }
            }
            (tris, centres)
        })
        .collect();
    // The loop centres get the vertices after the cut edges', chunk by chunk.
    let mut todo: Vec<Todo> = Vec::new();
    for (tris, centres) in base {
        let first = positions.len() as u32;
        todo.extend(tris.into_iter().map(|t| Todo {
            v: t.v.map(|i| {
                if i & FRESH != 0 {
                    first + (i & !FRESH)
                } else {
                    i
                }
            }),
            ..t
        }));
        for (p, n) in centres {
            positions.push(p);
            vertex_normals.push(n);
        }
    }
    drop(per_chunk);
    // Refinement.
    let cap = max_triangles();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let levels = MAX_LEVELS;
    for level in 0..levels {
        stage.sub(0.6, 1.0).report(level as f64 / levels as f64)?;
        if todo.is_empty() {
            break;
        }
        if triangles.len() + todo.len() > cap {
            return Err(too_large(iso));
        }
        let level_edges = Edges::of(&todo, positions.len());
        // Each edge decided once; an edge kept at an earlier level is kept again.
        let mut splits: Vec<Option<Vertex>> = level_edges
            .keys
            .par_iter()
            .zip(&level_edges.flags)
            .map(|(&k, &f)| {
                (f & FINE == 0)
                    .then(|| surface.split(ends(k, &positions, &vertex_normals), false))
                    .flatten()
            })
            .collect();
        // Triangles without a split edge whose centre lies too far: their longest edge
        // off the rim is split after all (both its triangles are in this cube, and
        // still refined), or, without such an edge, the centre's surface point becomes
        // a vertex.
        let last = level + 1 == levels;
        let centres: Vec<Option<std::result::Result<u32, Vertex>>> = todo
            .par_iter()
            .enumerate()
            .map(|(i, t)| {
                let ids = level_edges.of_triangle(i);
                if last || ids.iter().any(|&e| splits[e as usize].is_some()) {
                    return None;
                }
                let p = t.v.map(|i| positions[i as usize]);
                let n = t.v.map(|i| vertex_normals[i as usize]);
                let off = surface.off_centre(p, n)?;
                let length = |e: u32| {
                    let (p, _) = ends(level_edges.keys[e as usize], &positions, &vertex_normals);
                    dot(sub(p[0], p[1]), sub(p[0], p[1]))
                };
                Some(
                    ids.iter()
                        .copied()
                        // Only an edge both of whose triangles are still refined:
                        // splitting one whose other triangle is finished would
                        // leave a crack.
                        .filter(|&e| {
                            level_edges.flags[e as usize] & RIM == 0
                                && level_edges.uses[e as usize] > 1
                        })
                        .max_by(|&a, &b| length(a).total_cmp(&length(b)).then(a.cmp(&b)))
                        .ok_or(off),
                )
            })
            .collect();
        let mut forced: Vec<u32> = centres
            .iter()
            .filter_map(|c| match c {
                Some(Ok(e)) => Some(*e),
                _ => None,
            })
            .collect();
        forced.par_sort_unstable();
        forced.dedup();
        let made: Vec<Option<Vertex>> = forced
            .par_iter()
            .map(|&e| {
                surface.split(
                    ends(level_edges.keys[e as usize], &positions, &vertex_normals),
                    true,
                )
            })
            .collect();
        for (&e, v) in forced.iter().zip(made) {
            splits[e as usize] = v;
        }
        let mut mid = vec![u32::MAX; level_edges.keys.len()];
        for (m, s) in mid.iter_mut().zip(splits) {
            if let Some((p, n)) = s {
                *m = positions.len() as u32;
                positions.push(p);
                vertex_normals.push(n);
            }
        }
        if positions.len() > u32::MAX as usize / 2 {
            return Err(too_large(iso));
        }
        // Per triangle: split along its split edges, or at its centre.
        let mut next = Vec::new();
        for (i, (t, centre)) in todo.iter().zip(centres).enumerate() {
            let m = level_edges.of_triangle(i).map(|e| mid[e as usize]);
            if m.iter().any(|&x| x != u32::MAX) {
                split_triangle(t, m, &positions, &mut next);
            } else if let Some(Err((p, n))) = centre {
                let c = positions.len() as u32;
                positions.push(p);
                vertex_normals.push(n);
                let [a, b, d] = t.v;
                next.extend([[a, b, c], [b, d, c], [d, a, c]].map(|v| t.child(v, m)));
            } else {
                triangles.push(t.v);
            }
        }
        todo = next;
    }
    triangles.extend(todo.iter().map(|t| t.v));
    if triangles.len() > cap {
        return Err(too_large(iso));
    }
    // The refinement follows the BT surface's own normals; the mesh has the shading
    // normals.
    if normals != Normals::Bt {
        vertex_normals
            .par_iter_mut()
            .zip(&positions)
            .for_each(|(n, &p)| *n = normalize(bt.shading_gradient(p, *n, normals)));
    }
    Ok(Mesh {
        positions,
        normals: vertex_normals,
        triangles,
        iso: Some(iso),
    })
}

fn too_large(iso: f64) -> Error {
    Error::TooLarge(format!(
        "the isosurface {iso} has more than {} triangles (the u32 index and memory \
         limits); use a larger mesh tolerance",
        max_triangles()
    ))
}

/// Edge flag: on the rim (a cube face), decided by the edge alone.
const RIM: u8 = 1;
/// Edge flag: tested and kept at an earlier level (the test would keep it again).
const FINE: u8 = 2;

/// A triangle being refined: its vertices, and per edge `e` (from `v[e]` to
/// `v[(e + 1) % 3]`) the [`RIM`] and [`FINE`] flags, as bits `e` of `rim` and `fine`.
#[derive(Clone, Copy, Debug)]
struct Todo {
    v: [u32; 3],
    rim: u8,
    fine: u8,
}

impl Todo {
    /// The flags of edge `e`.
    fn flags(&self, e: usize) -> u8 {
        ((self.rim >> e & 1) * RIM) | ((self.fine >> e & 1) * FINE)
    }

    /// The child triangle `v` of this triangle split at the midpoints `m` of its edges
    /// (`u32::MAX`: kept, after this level's test): a child edge that is a kept edge
    /// is [`FINE`] and on the rim where it was, a half of a split edge is on the rim
    /// where that edge was, every other edge is new.
    fn child(&self, v: [u32; 3], m: [u32; 3]) -> Todo {
        let (mut rim, mut fine) = (0, 0);
        for k in 0..3 {
            let (p, q) = (v[k], v[(k + 1) % 3]);
            for (e, &mid) in m.iter().enumerate() {
                let (a, b) = (self.v[e], self.v[(e + 1) % 3]);
                let same = |x: u32, y: u32| (p == x && q == y) || (p == y && q == x);
                if mid == u32::MAX && same(a, b) {
                    rim |= (self.rim >> e & 1) << k;
                    fine |= 1 << k;
                } else if mid != u32::MAX && (same(a, mid) || same(mid, b)) {
                    rim |= (self.rim >> e & 1) << k;
                }
            }
        }
        Todo { v, rim, fine }
    }
}

/// The edges of the triangles of one refinement level, each once, in key order.
struct Edges {
    /// [`edge_key`]s.
    keys: Vec<u64>,
    /// The [`RIM`] and [`FINE`] flags (of any of the edge's triangles).
    flags: Vec<u8>,
    /// How many of the triangles have the edge (2 inside a closed surface).
    uses: Vec<u8>,
    /// Per triangle `t` and its edge `e`, at `3 t + e`, the edge's index.
    index: Vec<u32>,
}

impl Edges {
    /// The edges of `todo`, whose vertices are below `vertices`: the triangles' edge
    /// slots `3 t + e` bucketed by their lower vertex (a counting sort), each bucket
    /// sorted by the upper one, so in key order.
    fn of(todo: &[Todo], vertices: usize) -> Self {
        let ends = |s: usize| {
            let (t, e) = (&todo[s / 3].v, s % 3);
            let (a, b) = (t[e], t[(e + 1) % 3]);
            (a.min(b), a.max(b))
        };
        let slots = 3 * todo.len();
        let mut start = vec![0u32; vertices + 1];
        for s in 0..slots {
            start[ends(s).0 as usize + 1] += 1;
        }
        for v in 0..vertices {
            start[v + 1] += start[v];
        }
        let mut order = vec![0u32; slots];
        let mut fill = start.clone();
        for s in 0..slots {
            let lo = ends(s).0 as usize;
            order[fill[lo] as usize] = s as u32;
            fill[lo] += 1;
        }
        drop(fill);
        let (mut keys, mut flags, mut uses) = (Vec::new(), Vec::new(), Vec::new());
        let mut index = vec![0u32; slots];
        for v in 0..vertices {
            let bucket = &mut order[start[v] as usize..start[v + 1] as usize];
            bucket.sort_unstable_by_key(|&s| ends(s as usize).1);
            for run in bucket.chunk_by(|&a, &b| ends(a as usize).1 == ends(b as usize).1) {
                let id = keys.len() as u32;
                let mut f = 0;
                for &s in run {
                    index[s as usize] = id;
                    f |= todo[s as usize / 3].flags(s as usize % 3);
                }
                let (a, b) = ends(run[0] as usize);
                keys.push(edge_key(a, b));
                flags.push(f);
                uses.push(run.len().min(255) as u8);
            }
        }
        Edges {
            keys,
            flags,
            uses,
            index,
        }
    }

    /// The indices of triangle `t`'s three edges.
    fn of_triangle(&self, t: usize) -> [u32; 3] {
        [
            self.index[3 * t],
            self.index[3 * t + 1],
            self.index[3 * t + 2],
        ]
    }
}

/// Key of the edge between vertices `a` and `b`, either way round.
fn edge_key(a: u32, b: u32) -> u64 {
    (u64::from(a.min(b)) << 32) | u64::from(a.max(b))
}

/// How well triangle `t`'s face normal agrees with its vertex normals (the cosine;
/// 0 for a triangle without area).
fn agreement(t: [u32; 3], pos: &[[f64; 3]], nor: &[[f64; 3]]) -> f64 {
    let [a, b, c] = t.map(|i| pos[i as usize]);
    let face = cross(sub(b, a), sub(c, a));
    let n = t.iter().fold([0.0; 3], |s, &i| {
        std::array::from_fn(|k| s[k] + nor[i as usize][k])
    });
    let d = (dot(face, face) * dot(n, n)).sqrt();
    if d > 0.0 {
        dot(face, n) / d
    } else {
        0.0
    }
}

/// Triangulates the loop `ids` (in order; `faces`: the cube faces each vertex is on,
/// see [`axis_edge_faces`]) as the fan, of those from each vertex, whose worst
/// triangle agrees best with the vertex normals; of fans within [`FAN_MARGIN`] of the
/// best, the first (so that a volume convolved in pieces, whose ordinates differ by
/// rounding, fans a symmetric loop as the whole volume does). Only fans without a
/// diagonal in one of the cube's faces count, where the neighbour across that face may
/// take the same diagonal (four triangles on an edge): false, and nothing made, when
/// every fan has one.
fn fan(ids: &[u32], faces: &[u8], pos: &[[f64; 3]], nor: &[[f64; 3]], out: &mut Vec<Todo>) -> bool {
    let n = ids.len();
    let apexes = if n == 3 { 1 } else { n };
    let through = |apex: usize| (2..n - 1).all(|k| faces[apex] & faces[(apex + k) % n] == 0);
    if !(0..apexes).any(through) {
        return false;
    }
    let score: Vec<f64> = (0..apexes)
        .map(|apex| {
            if !through(apex) {
                return f64::NEG_INFINITY;
            }
            (1..n - 1).fold(f64::INFINITY, |w, k| {
                let t = loop_triangle(ids, apex, (apex + k) % n, (apex + k + 1) % n);
                w.min(agreement(t.v, pos, nor))
            })
        })
        .collect();
    let best = score.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let apex = score
        .iter()
        .position(|&s| s >= best - FAN_MARGIN)
        .unwrap_or(0);
    out.extend((1..n - 1).map(|k| loop_triangle(ids, apex, (apex + k) % n, (apex + k + 1) % n)));
    true
}

/// The triangle of loop vertices `i`, `k`, `j` (in loop order, turning as the loop
/// does), its sides along the loop on the rim.
fn loop_triangle(ids: &[u32], i: usize, k: usize, j: usize) -> Todo {
    let n = ids.len();
    let along = |a: usize, b: usize| u8::from((a + 1) % n == b);
    Todo {
        v: [ids[i], ids[k], ids[j]],
        rim: along(i, k) | along(k, j) << 1 | along(j, i) << 2,
        fine: 0,
    }
}

/// Splits `t` at the midpoint vertices `m` of its edges `t0-t1`, `t1-t2`, `t2-t0`
/// (`u32::MAX` where an edge is kept), keeping its orientation; of the two ways to
/// split the quadrilateral left by two split edges, the shorter diagonal.
fn split_triangle(parent: &Todo, m: [u32; 3], pos: &[[f64; 3]], out: &mut Vec<Todo>) {
    let t = parent.v;
    let kept = m.iter().filter(|&&x| x == u32::MAX).count();
    // Rotate so that the pattern starts at edge 0.
    let r = match kept {
        0 => 0,
        1 => (0..3).find(|&i| m[(i + 2) % 3] == u32::MAX).unwrap_or(0),
        _ => (0..3).find(|&i| m[i] != u32::MAX).unwrap_or(0),
    };
    let [a, b, c] = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
    let [ab, bc, ca] = [m[r], m[(r + 1) % 3], m[(r + 2) % 3]];
    let len = |p: u32, q: u32| {
        let d = sub(pos[p as usize], pos[q as usize]);
        dot(d, d)
    };
    let children: &[[u32; 3]] = match kept {
        0 => &[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]],
        // Edges a-b and b-c split, c-a kept.
        1 if len(a, bc) <= len(ab, c) => &[[ab, b, bc], [a, ab, bc], [a, bc, c]],
        1 => &[[ab, b, bc], [a, ab, c], [ab, bc, c]],
        // Edge a-b split.
        _ => &[[a, ab, c], [ab, b, c]],
    };
    out.extend(children.iter().map(|&v| parent.child(v, m)));
}

/// The exact surface as the refinement sees it.
struct Surface<'a> {
    bt: &'a BtVolume,
    view: &'a ActiveCubes<'a>,
    iso: f64,
    /// The tolerance, in world units.
    tol: f64,
    /// How close a projected point comes to the surface, in world units.
    exact: f64,
    /// The grid's extent in voxels.
    extent: [f64; 3],
}

impl Surface<'_> {
    /// Where a new vertex goes on the edge `ends` (with their normals): see
    /// [`Self::surface_point`], the midpoint allowed [`EDGE_SHARE`] of the tolerance.
    /// With `force`, the point is found also when the midpoint is within tolerance.
    fn split(&self, (pts, normals): ([[f64; 3]; 2], [[f64; 3]; 2]), force: bool) -> Option<Vertex> {
        self.surface_point(&pts, &normals, (!force).then_some(EDGE_SHARE * self.tol))
    }

    /// Where a new vertex goes inside the triangle `pts`: see [`Self::surface_point`].
    fn off_centre(&self, pts: [[f64; 3]; 3], normals: [[f64; 3]; 3]) -> Option<Vertex> {
        self.surface_point(&pts, &normals, Some(self.tol))
    }

    /// A surface point for the centre of the loop `pts`: from their centroid along the
    /// field's gradient there (Newton's guess first), within the loop's reach and in
    /// the grid. None where there is none.
    fn loop_centre(&self, pts: &[[f64; 3]]) -> Option<Vertex> {
        let (m, reach) = centroid_reach(pts);
        let (f, g) = self.bt.value_gradient_in(self.view, m);
        let slope = dot(g, g).sqrt();
        if slope.is_nan() || slope <= 0.0 {
            return None;
        }
        let along = g.map(|v| v / slope);
        let value = |p| self.bt.value_in(self.view, p);
        let guess = Some((self.iso - f) / slope);
        let t = root_along(&value, m, along, self.iso, reach, self.exact, guess)?;
        let p = std::array::from_fn(|k| m[k] + t * along[k]);
        self.in_grid(p)
            .then(|| (p, normalize(self.bt.value_gradient_in(self.view, p).1)))
    }

    /// Whether world point `p` is inside the grid (beyond it the field is the
    /// boundary's extension, not data).
    fn in_grid(&self, p: [f64; 3]) -> bool {
        let v = self.bt.transform().to_voxel(p);
        (0..3).all(|k| v[k] >= 0.0 && v[k] <= self.extent[k])
    }

    /// The surface point on the line through the centre of `pts` (an edge's ends or a
    /// triangle's corners) along the mean of their `normals`, when the centre lies
    /// farther than `tol` from the surface (always, for None). None when it is within,
    /// when the corners are within a few tolerances of each other (the surface bends
    /// there within a few tolerances: noise, creases of the C0 field), when no surface
    /// lies within reach along that line, or when two corners, or a corner and the point
    /// found, face apart (by a right angle or more: a fold, a fin narrower than the
    /// corners' distance, another sheet).
    fn surface_point(
        &self,
        pts: &[[f64; 3]],
        normals: &[[f64; 3]],
        tol: Option<f64>,
    ) -> Option<Vertex> {
        let (m, reach) = centroid_reach(pts);
        if 2.0 * reach <= MIN_SPLIT * self.tol {
            return None;
        }
        if (0..normals.len()).any(|i| normals[i + 1..].iter().any(|b| dot(normals[i], *b) <= 0.0)) {
            return None;
        }
        let field = |p: [f64; 3]| self.bt.value_gradient_in(self.view, p);
        let (f, g) = field(m);
        if tol.is_some_and(|tol| (f - self.iso).abs() <= tol * dot(g, g).sqrt()) {
            return None;
        }
        let along = normalize(std::array::from_fn(|k| normals.iter().map(|v| v[k]).sum()));
        let slope = dot(g, along);
        let guess = (slope != 0.0).then(|| (self.iso - f) / slope);
        let t = root_along(
            &|p| self.bt.value_in(self.view, p),
            m,
            along,
            self.iso,
            reach,
            self.exact,
            guess,
        )?;
        if tol.is_some_and(|tol| t.abs() <= tol) {
            return None;
        }
        let p = std::array::from_fn(|k| m[k] + t * along[k]);
        if !self.in_grid(p) {
            return None;
        }
        let normal = normalize(field(p).1);
        normals
            .iter()
            .all(|v| dot(*v, normal) > 0.0)
            .then_some((p, normal))
    }
}

/// The centroid of `pts` and their largest distance from it.
fn centroid_reach(pts: &[[f64; 3]]) -> ([f64; 3], f64) {
    let n = pts.len() as f64;
    let m: [f64; 3] = std::array::from_fn(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n);
    let reach = pts
        .iter()
        .map(|p| dot(sub(*p, m), sub(*p, m)).sqrt())
        .fold(0.0, f64::max);
    (m, reach)
}

/// The ends of edge `k` (see [`edge_key`]) with their normals.
fn ends(k: u64, pos: &[[f64; 3]], nor: &[[f64; 3]]) -> ([[f64; 3]; 2], [[f64; 3]; 2]) {
    let (a, b) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
    ([pos[a], pos[b]], [nor[a], nor[b]])
}

/// The signed distance `t`, within `reach` of `m` along the unit vector `dir`, to a
/// point where `value` meets `iso` (to within `exact`): first between 0 and a little
/// past `guess` (a Newton step), else the nearest found in 16 steps a side; None when
/// the line meets no level within reach.
pub(super) fn root_along(
    value: &dyn Fn([f64; 3]) -> f64,
    m: [f64; 3],
    dir: [f64; 3],
    iso: f64,
    reach: f64,
    exact: f64,
    guess: Option<f64>,
) -> Option<f64> {
    let f = |t: f64| value(std::array::from_fn(|k| m[k] + t * dir[k])) - iso;
    let f0 = f(0.0);
    if f0 == 0.0 {
        return Some(0.0);
    }
    if let Some(g) = guess.filter(|g| g.is_finite() && g.abs() <= reach) {
        let t = (1.25 * g).clamp(-reach, reach);
        let ft = f(t);
        if (ft >= 0.0) != (f0 >= 0.0) {
            return Some(bisect(&f, (0.0, f0), (t, ft), exact));
        }
    }
    const STEPS: usize = 16;
    let h = reach / STEPS as f64;
    let mut last = [(0.0, f0), (0.0, f0)];
    for k in 1..=STEPS {
        for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
            let t = sign * k as f64 * h;
            let ft = f(t);
            let (t0, f0) = last[side];
            if (ft >= 0.0) != (f0 >= 0.0) {
                return Some(bisect(&f, (t0, f0), (t, ft), exact));
            }
            last[side] = (t, ft);
        }
    }
    None
}

/// The root of `f` between `a` and `b` (values of opposite signs), to within `exact`:
/// false position, with the Illinois step against stalling, then bisection.
fn bisect(f: &dyn Fn(f64) -> f64, mut a: (f64, f64), mut b: (f64, f64), exact: f64) -> f64 {
    let mut side = 0i8;
    for i in 0..100 {
        if (b.0 - a.0).abs() <= exact {
            break;
        }
        let t = if i < 40 {
            (a.0 * b.1 - b.0 * a.1) / (b.1 - a.1)
        } else {
            0.5 * (a.0 + b.0)
        };
        let t = if t.is_finite() && (t - a.0) * (t - b.0) < 0.0 {
            t
        } else {
            0.5 * (a.0 + b.0)
        };
        let ft = f(t);
        if ft == 0.0 {
            return t;
        }
        if (ft >= 0.0) == (a.1 >= 0.0) {
            a = (t, ft);
            if side == -1 {
                b.1 *= 0.5;
            }
            side = -1;
        } else {
            b = (t, ft);
            if side == 1 {
                a.1 *= 0.5;
            }
            side = 1;
        }
        // False position converges from one side: stop when the step is tiny.
        if (ft.abs() <= f64::MIN_POSITIVE) || (b.0 - a.0).abs() <= exact {
            break;
        }
    }
    if a.1.abs() <= b.1.abs() {
        a.0
    } else {
        b.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_triangles_cover_each_face_once_outward() {
        let f = face_triangles();
        for t in f {
            let [a, b, c] = t.map(|i| corner(i).map(|v| v as f64));
            let n = cross(sub(b, a), sub(c, a));
            // The outward normal: away from the cube's centre.
            let centre = [0.5; 3];
            let out = sub(a, centre);
            assert!(dot(n, out) > 0.0, "{t:?}");
        }
    }

    #[test]
    fn axis_edges_round_trip() {
        for e in 0..12u8 {
            let (lo, a) = axis_edge_corner(e);
            assert_eq!(lo >> a & 1, 0);
            assert_eq!(axis_edge(lo, a), e);
        }
    }

    #[test]
    fn every_cut_edge_is_on_exactly_one_loop_and_one_corner_gives_a_triangle() {
        let table = loop_table();
        for mask in 0..256usize {
            let mut seen = [0; 12];
            for lp in &table[mask] {
                for &e in lp {
                    seen[e as usize] += 1;
                }
            }
            for e in 0..12u8 {
                let (lo, a) = axis_edge_corner(e);
                let hi = lo | 1 << a;
                let cut = (mask >> lo & 1) != (mask >> hi & 1);
                assert_eq!(
                    seen[e as usize],
                    usize::from(cut),
                    "mask {mask:#x} edge {e}"
                );
            }
            // Complementary patterns give the same loops, reversed.
            let mut a: Vec<Vec<u8>> = table[mask].iter().map(|l| canonical(l)).collect();
            let mut b: Vec<Vec<u8>> = table[255 - mask]
                .iter()
                .map(|l| canonical(&l.iter().rev().copied().collect::<Vec<_>>()))
                .collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "mask {mask:#x}");
        }
        // One inside corner: one triangle around it.
        assert_eq!(table[1].len(), 1);
        assert_eq!(table[1][0].len(), 3);
    }

    /// A loop rotated to start at its smallest edge.
    fn canonical(l: &[u8]) -> Vec<u8> {
        let i = (0..l.len()).min_by_key(|&i| l[i]).unwrap_or(0);
        l[i..].iter().chain(&l[..i]).copied().collect()
    }
}
