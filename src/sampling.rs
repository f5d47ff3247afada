//! Points spread uniformly by area over an isosurface: the BT Volume's exact surface, or
//! the exact surface of the kernel reconstruction it approximates.
//!
//! A mesh of the level gives the part of the surface to sample and a first guess of its
//! shape. Its triangles are refined onto the surface first: each edge midpoint is
//! projected onto it (Newton along the gradient, with bisection where Newton does not
//! settle), and a triangle is split in four until the four children's area is within
//! 1e-3 of their parent's (at most 5 levels). The refined triangles are inscribed in
//! the surface and nearly flat over their patch of it, so picking one by area, a point
//! in it uniformly and projecting that point gives points uniform over the surface's
//! own area, whatever the mesh's density or subdivision (a coarse triangle spanning a
//! ripple would otherwise put too many points on the ripple's flanks). Every point ends
//! on the surface to 1e-9 voxel.
//!
//! The mesh must resolve the surface: where the surface bulges away from a triangle by
//! more than half an edge (ripples finer than the mesh, as Marschner-Lobb's towards the
//! corners at 41^3 with one subdivision), the triangle stays flat and the bulge beyond
//! it is under-sampled. [`SurfaceSamples::unresolved`] says how much area that was;
//! seed from a mesh of more subdivisions until it is about 0 (3 subdivisions resolve
//! the test fields: the figures of 3, 4 and 5 agree within 1.3%).

use rayon::prelude::*;

use crate::btvolume::BtVolume;
use crate::error::{check_memory, invalid, Result};
use crate::mesh::Mesh;
use crate::reconstruction::Reconstruction;
use crate::render::camera::{cross, dot, normalize, sub};

/// Which isosurface [`sample_isosurface`] samples.
#[derive(Clone, Copy, Debug, Default)]
pub enum SampledSurface<'a> {
    /// The BT Volume's own exact (piecewise cubic) surface.
    #[default]
    Bt,
    /// The exact surface of a kernel reconstruction of the samples the BT Volume was
    /// convolved from (same voxel grid; see [`Reconstruction::of_kernel`]).
    Reconstruction(&'a Reconstruction),
}

/// Points on an isosurface with their unit normals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceSamples {
    /// World positions.
    pub positions: Vec<[f64; 3]>,
    /// Unit normals (the sampled field's gradient direction).
    pub normals: Vec<[f64; 3]>,
    /// The share of the sampled area on triangles the surface folds away from by more
    /// than half an edge (ripples finer than the mesh), where the points are those of
    /// the triangle's projection and the surface beyond is missed: 0 for a mesh that
    /// resolves the surface; otherwise seed from a mesh of more subdivisions.
    pub unresolved: f64,
}

/// `n` points uniform by area on the BT Volume's exact isosurface `iso`, seeded from
/// `mesh` (a mesh of that level; see the module doc). Deterministic for a given `seed`.
pub fn sample_surface(
    bt: &BtVolume,
    mesh: &Mesh,
    iso: f64,
    n: usize,
    seed: u64,
) -> Result<SurfaceSamples> {
    sample_isosurface(bt, mesh, iso, SampledSurface::Bt, n, seed)
}

/// A field's value and world gradient at a world point.
pub(crate) type Field<'a> = dyn Fn([f64; 3]) -> (f64, [f64; 3]) + Sync + 'a;

/// A sample: position and unit normal.
type Point = ([f64; 3], [f64; 3]);

/// How far refinement goes: the children's area within this fraction of the parent's,
/// or this many levels (a fold, or a crease of the C0 field, never settles).
const AREA_TOLERANCE: f64 = 1e-3;
const MAX_LEVELS: usize = 5;

/// `n` points uniform by area on the isosurface `iso` of `surface`, seeded from `mesh`
/// (see the module doc). Deterministic for a given `seed`, for any thread count.
///
/// Errors: an empty mesh, a non-finite iso or one outside the volume's range, a mesh of
/// another level ([`Mesh::iso`]), a reconstruction of another grid than the BT
/// Volume's, or a mesh that is not near the surface (more
/// than 1% of its triangles do not reach it).
pub fn sample_isosurface(
    bt: &BtVolume,
    mesh: &Mesh,
    iso: f64,
    surface: SampledSurface<'_>,
    n: usize,
    seed: u64,
) -> Result<SurfaceSamples> {
    if mesh.triangles.is_empty() {
        return Err(invalid("the surface is empty: nothing to sample"));
    }
    if !iso.is_finite() {
        return Err(invalid(format!("iso value {iso} is not finite")));
    }
    bt.check_isos([iso])?;
    if let Some(level) = mesh.iso.filter(|&l| l != iso) {
        return Err(invalid(format!(
            "the mesh is of iso {level}, not {iso}: sample the mesh of the level you ask for"
        )));
    }
    // Per point: its pick (16 bytes), its draw (56) and the result (48); per mesh vertex
    // its projection (32), per triangle its refined areas (24).
    let bytes = n
        .saturating_mul(120)
        .saturating_add(mesh.positions.len().saturating_mul(32))
        .saturating_add(mesh.triangles.len().saturating_mul(24));
    check_memory(bytes, "the surface samples")?;
    let view = bt.active(&[iso])?;
    let spacing = bt.transform().spacing;
    let field: Box<Field<'_>> = match surface {
        SampledSurface::Bt => Box::new(|p| bt.value_gradient_in(&view, p)),
        SampledSurface::Reconstruction(r) => {
            let samples = bt.dims().cubes.map(|c| c / bt.refinement() + 1);
            if r.dims() != samples {
                return Err(invalid(format!(
                    "the reconstruction is of {:?} samples, the BT Volume of {samples:?}: \
                     reconstruct the samples the BT Volume was convolved from",
                    r.dims()
                )));
            }
            Box::new(move |p| {
                let (v, g) = r.value_gradient_voxel(bt.transform().to_voxel(p));
                (v, bt.transform().gradient_to_world(g))
            })
        }
    };
    let cube = spacing.map(|v| v / bt.refinement() as f64);
    let cube_diagonal = dot(cube, cube).sqrt();
    let voxel = spacing.iter().fold(f64::INFINITY, |m, &v| m.min(v));
    let tol = 1e-9 * voxel;
    let project = |start: [f64; 3], reach: f64| project_onto_level(&field, start, iso, tol, reach);
    let failed = |what: String| {
        invalid(format!(
            "{what} did not reach the isosurface {iso} near the mesh: is the mesh extracted \
             at this iso value?"
        ))
    };
    // Mesh vertices lie on the surface (or within a cube of it, for meshes made otherwise).
    let corners: Vec<Option<[f64; 3]>> = mesh
        .positions
        .par_iter()
        .map(|&p| project(p, cube_diagonal))
        .collect();
    let corners_of = |t: &[u32; 3]| match t.map(|i| corners[i as usize]) {
        [Some(a), Some(b), Some(c)] => Some([a, b, c]),
        _ => None,
    };
    // Each triangle's area once refined onto the surface (its pieces are made again for
    // the triangles picked: 8 bytes per triangle held, not the pieces).
    let areas: Vec<Option<(f64, f64)>> = mesh
        .triangles
        .par_iter()
        .map(|t| {
            let (mut area, mut unresolved) = (0.0, 0.0);
            refine(&project, corners_of(t)?, 0, &mut |_, a, resolved| {
                area += a;
                if !resolved {
                    unresolved += a;
                }
            });
            Some((area, unresolved))
        })
        .collect();
    let unreached = areas.iter().filter(|a| a.is_none()).count();
    if unreached * 100 > areas.len() {
        return Err(failed(format!("{unreached} of {} triangles", areas.len())));
    }
    let mut cum = Vec::with_capacity(areas.len());
    let mut total = 0.0;
    for a in &areas {
        total += a.map_or(0.0, |a| a.0);
        cum.push(total);
    }
    if total <= 0.0 || total.is_nan() {
        return Err(invalid("the surface has no area: nothing to sample"));
    }
    // Point k draws from stream numbers 4 (k + n attempt): a triangle by refined area,
    // one of its pieces by area, a point in it. A point whose projection fails (rare: a
    // fold inside a piece) is drawn again, up to 8 times.
    let triangle_of = |j: u64| cum.partition_point(|&c| c < uniform(seed, j) * total);
    let triangle_of = |j: u64| triangle_of(j).min(cum.len() - 1);
    let draw = |pieces: &[([[f64; 3]; 3], f64)], i: usize, j: u64| {
        let mut pick = uniform(seed, j + 1) * areas[i].map_or(0.0, |a| a.0);
        let &([a, b, c], _) = pieces
            .iter()
            .find(|p| {
                pick -= p.1;
                pick < 0.0
            })
            .unwrap_or(&pieces[pieces.len() - 1]);
        let su = uniform(seed, j + 2).sqrt();
        let v = uniform(seed, j + 3);
        let (wa, wb, wc) = (1.0 - su, su * (1.0 - v), su * v);
        let start = std::array::from_fn(|k| wa * a[k] + wb * b[k] + wc * c[k]);
        let longest = [sub(b, a), sub(c, b), sub(a, c)]
            .iter()
            .fold(0.0f64, |m, e| m.max(dot(*e, *e).sqrt()));
        let p = project(start, longest)?;
        Some((p, normalize(field(p).1)))
    };
    let pieces_of = |i: usize| {
        let mut pieces = Vec::new();
        if let Some(t) = corners_of(&mesh.triangles[i]) {
            refine(&project, t, 0, &mut |p, a, _| pieces.push((p, a)));
        }
        pieces
    };
    // First draws grouped by triangle, so each picked triangle is refined once.
    let mut first: Vec<(usize, usize)> = (0..n).map(|k| (triangle_of(4 * k as u64), k)).collect();
    first.par_sort_unstable();
    let mut out: Vec<(usize, Option<Point>)> = first
        .par_chunk_by(|a, b| a.0 == b.0)
        .flat_map_iter(|group| {
            let pieces = pieces_of(group[0].0);
            group.iter().map(move |&(i, k)| {
                let point = if pieces.is_empty() {
                    None
                } else {
                    draw(&pieces, i, 4 * k as u64)
                };
                (k, point)
            })
        })
        .collect();
    out.par_sort_unstable_by_key(|o| o.0);
    let out: Vec<_> = out
        .into_par_iter()
        .map(|(k, point)| {
            point
                .or_else(|| {
                    (1..8u64).find_map(|attempt| {
                        let j = 4 * (k as u64 + n as u64 * attempt);
                        let i = triangle_of(j);
                        let pieces = pieces_of(i);
                        (!pieces.is_empty()).then(|| draw(&pieces, i, j)).flatten()
                    })
                })
                .ok_or_else(|| failed(format!("sample {k}")))
        })
        .collect::<Result<_>>()?;
    let (positions, normals) = out.into_iter().unzip();
    let unresolved = areas.iter().flatten().map(|a| a.1).sum::<f64>() / total;
    Ok(SurfaceSamples {
        positions,
        normals,
        unresolved,
    })
}

/// Splits the triangle `t` (corners on the surface) onto the surface until it is flat
/// (see the module doc); gives each piece with its area to `out`, always in the same
/// order.
fn refine(
    project: &(dyn Fn([f64; 3], f64) -> Option<[f64; 3]> + Sync),
    t: [[f64; 3]; 3],
    level: usize,
    out: &mut dyn FnMut([[f64; 3]; 3], f64, bool),
) {
    let [a, b, c] = t;
    // A midpoint that would move more than half its edge is not the surface
    // under this edge (a fold, another sheet): the triangle is kept as it is.
    let mid = |p: [f64; 3], q: [f64; 3]| {
        let m = std::array::from_fn(|k| 0.5 * (p[k] + q[k]));
        project(m, 0.5 * dot(sub(p, q), sub(p, q)).sqrt())
    };
    let (Some(ab), Some(bc), Some(ca)) = (mid(a, b), mid(b, c), mid(c, a)) else {
        out(t, triangle_area(t), false);
        return;
    };
    let kids = [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]];
    let area: f64 = kids.iter().map(|&k| triangle_area(k)).sum();
    if level + 1 >= MAX_LEVELS || (area - triangle_area(t)).abs() <= AREA_TOLERANCE * area {
        for k in kids {
            out(k, triangle_area(k), true);
        }
    } else {
        for k in kids {
            refine(project, k, level + 1, out);
        }
    }
}

fn triangle_area([a, b, c]: [[f64; 3]; 3]) -> f64 {
    let n = cross(sub(b, a), sub(c, a));
    0.5 * dot(n, n).sqrt()
}

/// The point where the level `iso` of `field` is met from `start`: Newton steps along
/// the gradient until the first-order distance to the level is at most `tol`; where
/// Newton does not settle (a crease of a C0 field, a near-flat gradient), bisection
/// between the last points seen on either side. None when neither reaches the level
/// within `reach` of `start` (Newton stops as soon as it leaves that ball).
pub(crate) fn project_onto_level(
    field: &Field<'_>,
    start: [f64; 3],
    iso: f64,
    tol: f64,
    reach: f64,
) -> Option<[f64; 3]> {
    let near = |p: [f64; 3]| dot(sub(p, start), sub(p, start)) <= reach * reach;
    let on_level = |f: f64, g: [f64; 3]| (f - iso).abs() <= tol * dot(g, g).sqrt();
    let (mut above, mut below) = (None, None);
    let mut p = start;
    for _ in 0..40 {
        let (f, g) = field(p);
        if on_level(f, g) {
            return near(p).then_some(p);
        }
        if f > iso {
            above = Some(p);
        } else {
            below = Some(p);
        }
        let gg = dot(g, g);
        if gg == 0.0 || !near(p) {
            break;
        }
        p = std::array::from_fn(|k| p[k] - (f - iso) * g[k] / gg);
    }
    let (mut a, mut b) = (above?, below?);
    for _ in 0..200 {
        let m: [f64; 3] = std::array::from_fn(|k| 0.5 * (a[k] + b[k]));
        let (f, g) = field(m);
        if on_level(f, g) || m == a || m == b {
            return (on_level(f, g) && near(m)).then_some(m);
        }
        if f > iso {
            a = m;
        } else {
            b = m;
        }
    }
    None
}

/// The `j`-th uniform number in [0, 1) of the stream `seed` (splitmix64), so each
/// candidate draws its own numbers whatever thread makes it.
fn uniform(seed: u64, j: u64) -> f64 {
    let mut z = (seed ^ 0x9E37_79B9_7F4A_7C15)
        .wrapping_add(j.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_meets_a_level_where_newton_cycles() {
        // sign(x - 0.1) sqrt|x - 0.1|: Newton from 0.3 jumps to -0.1 and back forever.
        let f = |p: [f64; 3]| {
            let d = p[0] - 0.1;
            let r = d.abs().sqrt();
            (d.signum() * r, [0.5 / r, 0.0, 0.0])
        };
        let p = project_onto_level(&f, [0.3, 0.0, 0.0], 0.0, 1e-12, 10.0).unwrap();
        assert!((p[0] - 0.1).abs() <= 1e-12, "{p:?}");
        // Too far from the start: not a point of the surface near the mesh.
        assert!(project_onto_level(&f, [0.3, 0.0, 0.0], 0.0, 1e-12, 0.1).is_none());
        // A level never met (no point below it): None.
        let g = |p: [f64; 3]| (p[0] * p[0] + 1.0, [2.0 * p[0], 0.0, 0.0]);
        assert!(project_onto_level(&g, [0.3, 0.0, 0.0], 0.5, 1e-12, 10.0).is_none());
    }

    #[test]
    fn uniform_numbers_are_in_the_unit_interval_and_differ() {
        let u: Vec<f64> = (0..1000).map(|j| uniform(7, j)).collect();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = u.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.03, "{mean}");
        assert_ne!(uniform(7, 0), uniform(8, 0));
    }
}
