//! The C ABI's meshes of the exact isosurface and points sampled on it.

use super::extra::mesh_in_box;
use super::{
    arg, boundary, btv_bt, btv_reconstruction, btv_status, check_optional_out, give,
    optional_slice_mut, out, slice_mut, take, FfiError,
};
use crate::error::invalid;
use crate::mesh::Mesh;
use crate::sampling::{sample_isosurface, SampledSurface};

/// A triangle mesh of an exact isosurface.
///
/// Thread-safety: immutable once created; any number of threads may read one mesh at
/// once. Free it (once) only when no other thread uses it.
pub struct btv_mesh {
    pub(crate) inner: Mesh,
}

// ---- meshes -------------------------------------------------------------------------

/// Extracts the isosurface `iso` as a triangle mesh whose vertices lie on the exact
/// surface. `subdivisions` 0 (the default): an error-driven mesh, about marching
/// cubes' triangles refined where they leave the surface by more than
/// `btv_defaults.mesh_tolerance` voxels (`btv_mesh_extract_tolerance` for another
/// tolerance); 1..8: a uniform mesh of marching tetrahedra on that many cells per cube
/// edge (about 3 subdivisions^2 times marching cubes' triangles).
///
/// Errors: NULL_POINTER (bt, out); INVALID_ARGUMENT (NaN/Inf iso, subdivisions > 8);
/// TOO_LARGE (the mesh would have more than `UINT32_MAX / 3` triangles, or more than
/// the memory limit allows at about 160 bytes per triangle: extraction stops early).
#[no_mangle]
pub extern "C" fn btv_mesh_extract(
    bt: *const btv_bt,
    iso: f64,
    subdivisions: u32,
    out_mesh: *mut *mut btv_mesh,
) -> btv_status {
    boundary(|| {
        out(out_mesh, "out_mesh")?;
        let b = &arg(bt, "bt")?.inner;
        let mesh = mesh_in_box(b, iso, subdivisions, [0; 3], b.dims().cubes)?;
        give(out_mesh, btv_mesh { inner: mesh })
    })
}

/// Vertex and triangle counts of a mesh (either pointer may be NULL).
///
/// Errors: NULL_POINTER (mesh).
#[no_mangle]
pub extern "C" fn btv_mesh_counts(
    mesh: *const btv_mesh,
    n_vertices: *mut usize,
    n_triangles: *mut usize,
) -> btv_status {
    boundary(|| {
        let m = &arg(mesh, "mesh")?.inner;
        check_optional_out(n_vertices, "n_vertices")?;
        check_optional_out(n_triangles, "n_triangles")?;
        if !n_vertices.is_null() {
            *out(n_vertices, "n_vertices")? = m.positions.len();
        }
        if !n_triangles.is_null() {
            *out(n_triangles, "n_triangles")? = m.triangles.len();
        }
        Ok(())
    })
}

/// Copies a mesh: `positions` and `normals` (3 doubles per vertex; normals may be
/// NULL) and `triangles` (3 vertex indices each; may be NULL). Lengths are in elements.
///
/// Errors: NULL_POINTER (mesh, positions); BUFFER_TOO_SMALL.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_mesh_copy(
    mesh: *const btv_mesh,
    positions: *mut f64,
    positions_len: usize,
    normals: *mut f64,
    normals_len: usize,
    triangles: *mut u32,
    triangles_len: usize,
) -> btv_status {
    boundary(|| {
        let m = &arg(mesh, "mesh")?.inner;
        let nv = 3 * m.positions.len();
        let p = slice_mut(positions, positions_len, nv, "positions")?;
        let nd = optional_slice_mut(normals, normals_len, nv, "normals")?;
        let td = optional_slice_mut(triangles, triangles_len, 3 * m.triangles.len(), "triangles")?;
        p.copy_from_slice(m.positions.as_flattened());
        if let Some(d) = nd {
            d.copy_from_slice(m.normals.as_flattened());
        }
        if let Some(d) = td {
            d.copy_from_slice(m.triangles.as_flattened());
        }
        Ok(())
    })
}

/// Samples `n` points uniformly by area on the BT Volume's exact isosurface `iso`,
/// seeded from `mesh` (extracted from the same BT Volume and iso): the same as
/// `btv_mesh_sample_surface` with a NULL reconstruction.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_mesh_sample(
    bt: *const btv_bt,
    mesh: *const btv_mesh,
    iso: f64,
    n: usize,
    seed: u64,
    positions: *mut f64,
    positions_len: usize,
    normals: *mut f64,
    normals_len: usize,
) -> btv_status {
    btv_mesh_sample_surface(
        bt,
        mesh,
        iso,
        std::ptr::null(),
        n,
        seed,
        positions,
        positions_len,
        normals,
        normals_len,
    )
}

/// Samples `n` points uniformly by area on the isosurface `iso` of the BT Volume's
/// exact surface or, when `reconstruction` is not NULL, of that kernel reconstruction
/// (of the volume the BT Volume was convolved from), seeded from `mesh` (extracted
/// from the same BT Volume and iso). The triangles are refined onto the surface first,
/// then points are picked on them by area and projected onto it (to 1e-9 voxel), so
/// they are uniform over the surface's own area wherever the mesh resolves it (3
/// subdivisions resolve the test fields; a coarser mesh under-samples ripples finer
/// than its triangles). Deterministic for a given `seed`. Writes 3 doubles per point
/// to `positions` and, unless NULL, the unit normals of the sampled field to
/// `normals`. A deviation measured at these points is a figure of the surface, not of
/// the mesh.
///
/// Errors: NULL_POINTER (bt, mesh, positions); INVALID_ARGUMENT (empty mesh, n = 0,
/// NaN/Inf iso, an iso other than the one the mesh was extracted at, a reconstruction
/// of another grid than the BT Volume's, a mesh whose points do not reach the level);
/// BUFFER_TOO_SMALL; TOO_LARGE (3 n overflows, or about 120 bytes per point and 30
/// per mesh vertex or triangle exceed the memory limit).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_mesh_sample_surface(
    bt: *const btv_bt,
    mesh: *const btv_mesh,
    iso: f64,
    reconstruction: *const btv_reconstruction,
    n: usize,
    seed: u64,
    positions: *mut f64,
    positions_len: usize,
    normals: *mut f64,
    normals_len: usize,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let m = &arg(mesh, "mesh")?.inner;
        let surface = if reconstruction.is_null() {
            SampledSurface::Bt
        } else {
            let r = arg(reconstruction, "reconstruction")?;
            if r.transform != b.transform() {
                return Err(invalid(
                    "the reconstruction's spacing, origin and direction are not the BT Volume's: \
                     reconstruct the volume the BT Volume was convolved from",
                )
                .into());
            }
            SampledSurface::Reconstruction(&r.inner)
        };
        if n == 0 {
            return Err(invalid("n must be >= 1").into());
        }
        let need = n
            .checked_mul(3)
            .ok_or(FfiError::Lib(crate::Error::TooLarge("n".into())))?;
        let p = slice_mut(positions, positions_len, need, "positions")?;
        let nd = optional_slice_mut(normals, normals_len, need, "normals")?;
        let s = sample_isosurface(b, m, iso, surface, n, seed)?;
        p.copy_from_slice(s.positions.as_flattened());
        if let Some(d) = nd {
            d.copy_from_slice(s.normals.as_flattened());
        }
        Ok(())
    })
}

/// Frees a mesh; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_mesh_free(mesh: *mut btv_mesh) {
    take(mesh)
}
