//! Uniform meshes: marching tetrahedra on a Kuhn grid `s` times finer than the BT grid
//! (its tetrahedra nest inside the BT tetrahedra, so every fine edge lies in one Bezier
//! tetrahedron), every vertex at the exact root of the cubic along its edge. Every
//! triangle lies in one fine tetrahedron.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{edge_vertex, max_triangles, Mesh};
use crate::bezier;
use crate::btvolume::{ActiveCubes, BtVolume};
use crate::error::{Error, Result};
use crate::lattice::{barycentric, tet_vertices};
use crate::progress::Stage;
use crate::reconstruction::Normals;
use crate::render::camera::{cross, dot, normalize, sub};

/// The mesh of `iso` over the `active` cubes at `s` fine cells per cube edge.
pub(super) fn mesh(
    bt: &BtVolume,
    view: &ActiveCubes<'_>,
    iso: f64,
    s: usize,
    normals: Normals,
    active: &[[usize; 3]],
    stage: Stage<'_>,
) -> Result<Mesh> {
    let cubes = bt.dims().cubes;
    // PASS 2: per active cube, marching tetrahedra on its fine cells. Edges are keyed by
    // their fine end points so neighbouring cubes produce the same vertex.
    type Edge = (u64, u64);
    let fp = [s * cubes[0] + 1, s * cubes[1] + 1, s * cubes[2] + 1];
    let key = |p: [usize; 3]| (p[0] + fp[0] * (p[1] + fp[1] * p[2])) as u64;
    let cap = max_triangles();
    let made = AtomicUsize::new(0);
    let done = stage.sub(0.0, 0.8).counter(active.len());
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
                            fine_value(bt, view, s, [base[0] + i, base[1] + j, base[2] + k]) - iso;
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
                            march_tet(&f, &vs.map(|v| v.map(|c| c as f64)), &g, &mut tris);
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
            let (world, g) = edge_vertex(bt, view, s, unkey(a), unkey(b), iso);
            Ok((world, normalize(bt.shading_gradient(world, g, normals))))
        })
        .collect::<Result<_>>()?;
    // The triangles turn counter-clockwise around the gradient in index space; a
    // mirroring direction matrix turns them the other way in world space.
    if bt.transform().is_mirrored() {
        triangles
            .iter_mut()
            .for_each(|t: &mut [u32; 3]| t.swap(1, 2));
    }
    Ok(Mesh {
        positions: verts.iter().map(|v| v.0).collect(),
        normals: verts.iter().map(|v| v.1).collect(),
        triangles,
        iso: Some(iso),
    })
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

/// Marching tetrahedra on one fine tetrahedron: `f` are values minus iso at its 4
/// vertices (>= 0 counts as inside), `p` their positions, `g` their keys. Emits cut
/// edges per triangle, turning counter-clockwise around the direction of increasing
/// value: its normal points to an inside vertex of the tetrahedron, away from an outside
/// one. Which side a vertex lies on does not depend on where the roots lie on their
/// edges (the triangle's signed volume with it scales by the roots' edge fractions), so
/// the edges' midpoints decide it and neighbouring triangles agree.
fn march_tet(f: &[f64; 4], p: &[[f64; 3]; 4], g: &[u64; 4], out: &mut Vec<[(u64, u64); 3]>) {
    let e = |a: usize, b: usize| {
        if g[a] < g[b] {
            (g[a], g[b])
        } else {
            (g[b], g[a])
        }
    };
    let mid = |a: usize, b: usize| std::array::from_fn(|k| 0.5 * (p[a][k] + p[b][k]));
    // The triangle of the edges `tri`, its normal towards vertex `r` when `r` is inside
    // and away from it when it is outside.
    let mut push = |tri: [(usize, usize); 3], r: usize| {
        let [m0, m1, m2]: [[f64; 3]; 3] = tri.map(|(a, b)| mid(a, b));
        let n = cross(sub(m1, m0), sub(m2, m0));
        let towards_r = dot(n, sub(p[r], m0)) > 0.0;
        let t = tri.map(|(a, b)| e(a, b));
        out.push(if towards_r == (f[r] >= 0.0) {
            t
        } else {
            [t[0], t[2], t[1]]
        });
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
            push(
                [(lone, others[0]), (lone, others[1]), (lone, others[2])],
                lone,
            );
        }
        2 => {
            let (a, b) = (inside[0], inside[1]);
            let (c, d) = (outside[0], outside[1]);
            push([(a, c), (a, d), (b, d)], a);
            push([(a, c), (b, d), (b, c)], b);
        }
        _ => {}
    }
}
