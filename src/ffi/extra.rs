//! C functions for distributed use: meshes of a sub-box of cubes, so that ranks that
//! each hold a piece of a volume (with ghost layers) produce disjoint triangle sets.

use super::{
    arg, boundary, btv_bt, btv_mesh, btv_status, give, out, progress::with_progress, slice,
    FfiError,
};
use crate::mesh::{extract_mesh_box_with_progress, Mesh, MeshOptions};
use crate::BtVolume;

/// Like `btv_mesh_extract`, but only the triangles inside the cubes `c` with
/// `cube_min[a] <= c[a] < cube_max[a]` on every axis `a` (BT cube indices: voxel index
/// times the refinement; `cube_min` and `cube_max` point to 3 values each). Each
/// triangle lies in one cube, so boxes that tile the cubes give meshes whose triangles
/// add up to `btv_mesh_extract`'s; a vertex on a face shared by two boxes appears in
/// both meshes at the same position. An empty box gives an empty mesh; the whole box
/// (`0` to `btv_bt_info.cubes`) gives `btv_mesh_extract`'s mesh, vertex for vertex.
///
/// Errors: NULL_POINTER (bt, cube_min, cube_max, out); INVALID_ARGUMENT (NaN/Inf iso,
/// subdivisions > 8, `cube_min[a] > cube_max[a]` or `cube_max[a]` > the cubes on axis a);
/// TOO_LARGE (as `btv_mesh_extract`: too many triangles for `UINT32_MAX / 3` or the
/// memory limit; extraction stops early).
#[no_mangle]
pub extern "C" fn btv_mesh_extract_box(
    bt: *const btv_bt,
    iso: f64,
    subdivisions: u32,
    cube_min: *const usize,
    cube_max: *const usize,
    out_mesh: *mut *mut btv_mesh,
) -> btv_status {
    boundary(|| {
        out(out_mesh, "out_mesh")?;
        let b = &arg(bt, "bt")?.inner;
        let lo = slice(cube_min, 3, "cube_min")?;
        let hi = slice(cube_max, 3, "cube_max")?;
        let mesh = mesh_in_box(
            b,
            iso,
            subdivisions,
            [lo[0], lo[1], lo[2]],
            [hi[0], hi[1], hi[2]],
        )?;
        give(out_mesh, btv_mesh { inner: mesh })
    })
}

/// Like `btv_mesh_extract_box`, for error-driven meshes of any `tolerance`: the
/// flat triangles stay within `tolerance` voxels (the smallest sample spacing) of the
/// exact surface at their edge midpoints and centres, refined where they do not
/// (`btv_defaults.mesh_tolerance` is the default). `cube_min` and `cube_max` may both
/// be NULL for the whole volume.
///
/// Errors: NULL_POINTER (bt, out; one of cube_min and cube_max without the other);
/// INVALID_ARGUMENT (NaN/Inf iso, tolerance not a positive finite number, a box as in
/// `btv_mesh_extract_box`); TOO_LARGE (as `btv_mesh_extract`).
#[no_mangle]
pub extern "C" fn btv_mesh_extract_tolerance(
    bt: *const btv_bt,
    iso: f64,
    tolerance: f64,
    cube_min: *const usize,
    cube_max: *const usize,
    out_mesh: *mut *mut btv_mesh,
) -> btv_status {
    boundary(|| {
        out(out_mesh, "out_mesh")?;
        let b = &arg(bt, "bt")?.inner;
        let (lo, hi) = if cube_min.is_null() && cube_max.is_null() {
            ([0; 3], b.dims().cubes)
        } else {
            let lo = slice(cube_min, 3, "cube_min")?;
            let hi = slice(cube_max, 3, "cube_max")?;
            ([lo[0], lo[1], lo[2]], [hi[0], hi[1], hi[2]])
        };
        let opts = MeshOptions {
            subdivisions: 0,
            tolerance,
            ..MeshOptions::default()
        };
        let mesh = mesh_with(b, iso, &opts, lo, hi)?;
        give(out_mesh, btv_mesh { inner: mesh })
    })
}

/// The mesh of `btv_mesh_extract(_box)`: `subdivisions` 0 for the default (an
/// error-driven mesh), reporting to the thread's progress callback.
pub(crate) fn mesh_in_box(
    bt: &BtVolume,
    iso: f64,
    subdivisions: u32,
    lo: [usize; 3],
    hi: [usize; 3],
) -> Result<Mesh, FfiError> {
    let opts = MeshOptions {
        subdivisions: subdivisions as usize,
        ..MeshOptions::default()
    };
    mesh_with(bt, iso, &opts, lo, hi)
}

fn mesh_with(
    bt: &BtVolume,
    iso: f64,
    opts: &MeshOptions,
    lo: [usize; 3],
    hi: [usize; 3],
) -> Result<Mesh, FfiError> {
    with_progress(|p| Ok(extract_mesh_box_with_progress(bt, iso, opts, lo, hi, p)?))
}
