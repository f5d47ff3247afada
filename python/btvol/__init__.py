"""btvol: exact isosurfaces of volume data with BT Volumes.

A volume's reconstruction (a sampled volume convolved with a reconstruction kernel) as
cubic Bezier tetrahedra, rendered by exact ray-cubic intersection and meshed with
vertices on the exact surface. The same Rust library as btvol's command line, C ABI,
VTK filter and ParaView plugin.

    import numpy as np, btvol
    vol = np.load("ct.npy")                       # (z, y, x), x fastest in memory
    bt = btvol.convolve(vol, spacing=(0.9, 0.9, 1.5))
    rgba, depth = bt.render(300.0)                # (h, w, 4) uint8, (h, w) float32
    vertices, faces, normals = bt.mesh(300.0)

Axis order: a C-ordered array is numpy's (z, y, x), so x varies fastest in memory, as
in VTK's image data; a Fortran-ordered array is read as (x, y, z) (the same memory).
Spacing, origin and every point are (x, y, z) in world units. Long calls release the
GIL; Ctrl-C (KeyboardInterrupt) stops them, keeping nothing. They take progress=f:
f(fraction) is called on the calling thread with 0, then as the work goes on (at most
every 50 ms), then 1; returning False stops the call (btvol.Cancelled), and an exception
f raises stops it and is raised. Errors are ValueError
(bad arguments), MemoryError (beyond btvol's limits), OSError (files),
btvol.FormatError (malformed files, a ValueError) and NotImplementedError.
"""

from __future__ import annotations

import numpy as np

from . import _btvol
from ._btvol import BtVolume, Cancelled, FormatError, __version__, load

__all__ = ["BtVolume", "Cancelled", "FormatError", "convolve", "load", "defaults", "__version__"]

#: The library's defaults (kernel, fit, refinement, mesh subdivisions, colours):
#: the same as btvol's command line, viewer, VTK filter and ParaView plugin.
defaults = _btvol.defaults()

_DTYPES = (np.uint8, np.uint16, np.int16, np.uint32, np.int32, np.float32, np.float64)


def _from_vtk(data, array):
    """(samples as a (z, y, x) array, spacing, origin) of a vtkImageData or a
    pyvista.ImageData (duck-typed: no import of either)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: PLC0415

    point_data = data.GetPointData()
    arr = point_data.GetArray(array) if array is not None else point_data.GetScalars()
    if arr is None:
        raise ValueError(
            "the image data has no point array %r" % array if array is not None
            else "the image data has no active point scalars (pass array=NAME)")
    if arr.GetNumberOfComponents() != 1:
        raise ValueError("point array %r has %d components; one is read"
                         % (arr.GetName(), arr.GetNumberOfComponents()))
    nx, ny, nz = data.GetDimensions()
    extent = data.GetExtent()
    spacing = tuple(data.GetSpacing())
    direction = np.eye(3)
    if hasattr(data, "GetDirectionMatrix"):
        m = data.GetDirectionMatrix()
        direction = np.array([[m.GetElement(r, c) for c in range(3)] for r in range(3)])
    # VTK: point ijk at origin + D (spacing * ijk); the first point is the extent's minimum.
    first = np.asarray(data.GetOrigin()) + direction @ (np.asarray(spacing) * extent[0::2])
    return vtk_to_numpy(arr).reshape(nz, ny, nx), spacing, tuple(first), direction


def _placed(a, spacing, origin, direction):
    """The samples, spacing and origin of a grid whose index axes run along `direction`'s
    columns (world = origin + D diag(spacing) index, as VTK's image data and NRRD's
    space directions), placed as btvol stores grids: index axes along the world axes,
    increasing. Flipped and permuted axes are reversed and transposed (every voxel keeps
    its world position: a copy of the samples). Returns (samples, spacing, origin,
    direction): direction is None for those, or the matrix of a rotated grid, which
    keeps its samples and goes to btvol with its direction matrix."""
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3, 3) or not np.all(np.isfinite(d)):
        raise ValueError("direction must be a finite 3x3 matrix (its columns are the index "
                         "axes' world directions), got %r" % (direction,))
    if np.array_equal(d, np.eye(3)):
        return a, spacing, origin, None
    world = np.argmax(np.abs(d), axis=0)  # the world axis of each index axis
    sign = np.sign(d[world, [0, 1, 2]])
    off = d.copy()
    off[world, [0, 1, 2]] = 0.0
    if (sorted(world) != [0, 1, 2] or np.abs(np.abs(d[world, [0, 1, 2]]) - 1.0).max() > 1e-6
            or np.abs(off).max() > 1e-6):
        return a, spacing, origin, [float(v) for v in d.ravel()]
    if not a.flags.c_contiguous and a.flags.f_contiguous:
        a = a.T  # (x, y, z) memory read as (z, y, x)
    new_spacing, new_origin = [0.0] * 3, list(origin)
    for ax in range(3):
        n = a.shape[2 - ax]  # numpy's (z, y, x): index axis ax is numpy axis 2 - ax
        w = world[ax]
        new_spacing[w] = spacing[ax]
        if sign[ax] < 0:  # reversed: the lowest world coordinate is the last sample's
            new_origin[w] = origin[w] - spacing[ax] * (n - 1)
            a = np.flip(a, axis=2 - ax)
    index_of_world = np.argsort(world)  # the index axis along each world axis
    a = np.transpose(a, [2 - index_of_world[2 - r] for r in range(3)])
    return np.ascontiguousarray(a), tuple(new_spacing), tuple(new_origin), None


def convolve(data, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), direction=None, *, kernel=None, fit=None,
             refinement=None, boundary="clamp", precision="f32", storage="lattice", sigma=None,
             radius=None, b=None, c=None, array=None, progress=None):
    """The BT Volume of sampled data convolved with a reconstruction kernel.

    data: a 3-D numpy array (C order: (z, y, x); Fortran order: (x, y, z)) of uint8,
    uint16, int16, uint32, int32, float32 or float64 (other numeric dtypes are converted
    to float32), or a vtkImageData / pyvista.ImageData (its active point scalars, or
    the point array named by `array`; its spacing, origin and direction matrix are used).
    direction: the 3x3 matrix whose columns are the world directions of the index axes
    (x, y, z), as VTK's and NRRD's (world = origin + D diag(spacing) index); flips and
    axis permutations are placed by reordering a copy of the samples (btvol's grids run
    along the world axes); a rotation (orthonormal to 1e-4, possibly with a reflection)
    is kept as the BT Volume's direction matrix (`info["direction"]`), so renders, meshes
    and values are in world space; sheared or singular matrices raise ValueError.
    kernel: "prefiltered-bspline" (default), "catmull-rom", "cubic-bspline", "tent",
    "box", "mitchell-netravali" (b, c), "gaussian" (sigma, radius), "lanczos" (radius
    lobes). fit: "interpolate" (default) or "least-squares". refinement: BT cubes per
    voxel edge, 1..4. boundary: "clamp", "zero" or "mirror". precision: "f32" or "f16".
    storage: "lattice" (every ordinate now) or "on-demand" (bricks as they are needed).
    The samples are read once into btvol's float32 volume (no other copy).
    """
    if hasattr(data, "GetPointData") and hasattr(data, "GetDimensions"):
        data, spacing, origin, vtk_direction = _from_vtk(data, array)
        direction = vtk_direction if direction is None else direction
    a = np.asarray(data)
    if a.ndim != 3:
        raise ValueError("a volume is a 3-D array, got %d dimensions" % a.ndim)
    rotation = None
    if direction is not None:
        if len(spacing) != 3 or len(origin) != 3:
            raise ValueError("spacing and origin are 3 numbers each")
        a, spacing, origin, rotation = _placed(a, [float(v) for v in spacing],
                                               [float(v) for v in origin], direction)
    if a.dtype.byteorder not in ("=", "|") or a.dtype.type not in _DTYPES:
        if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
            raise ValueError("samples of dtype %s are not numbers" % a.dtype)
        a = a.astype(np.float32)
    d = defaults
    return _btvol.convolve(
        a, [float(v) for v in spacing], [float(v) for v in origin],
        kernel if kernel is not None else d["kernel"],
        fit if fit is not None else d["fit"],
        int(refinement if refinement is not None else d["refinement"]),
        boundary, precision, storage,
        float(sigma if sigma is not None else d["gaussian_sigma"]),
        int(radius if radius is not None else d["gaussian_radius"]),
        float(b if b is not None else d["mitchell_bc"][0]),
        float(c if c is not None else d["mitchell_bc"][1]), progress, rotation)


def _levels(levels):
    """[(value, (r, g, b), opacity)] from a number, or a list of numbers or tuples, as
    `btvol render` makes them: the palette's colours, the highest value opaque and the
    others see-through (in density-like data higher values lie inside)."""
    if np.isscalar(levels):
        levels = [levels]
    out = []
    palette = [tuple(c) for c in defaults["level_colors"]]
    top = max(float(lv if np.isscalar(lv) else lv[0]) for lv in levels) if levels else 0.0
    for i, lv in enumerate(levels):
        if np.isscalar(lv):
            opacity = 1.0 if float(lv) == top else defaults["see_through"]
            out.append((float(lv), palette[i % len(palette)], opacity))
        else:
            value, color, opacity = (tuple(lv) + (1.0,))[:3]
            out.append((float(value), tuple(float(x) for x in color), float(opacity)))
    return out


def _render(self, levels, size=(800, 600), *, view=(-1.0, -0.8, -0.6), up=None,
            perspective=False, zoom=1.0, background=None, supersample=1, progress=None):
    """Renders the isosurfaces with the CPU ray tracer (exact ray-cubic roots).

    levels: an iso value, or a list of values or (value, (r, g, b), opacity) tuples
    (at most 4; several plain values are drawn half see-through). size: (width,
    height). The camera looks along `view` and frames the cubes the surfaces pass
    through, as `btvol render` does (the same arguments give the same image, byte for
    byte); `zoom` magnifies.
    Returns (rgba, depth): an (height, width, 4) uint8 image, top row first, and an
    (height, width) float32 array of the distance to the first surface (inf where none).
    """
    view = [float(x) for x in view]
    n = sum(x * x for x in view) ** 0.5
    if n == 0:
        raise ValueError("view must not be zero")
    if up is None:  # +z, or +y when looking along z (as `btvol render`)
        up = (0.0, 1.0, 0.0) if abs(view[2] / n) > 0.99 else (0.0, 0.0, 1.0)
    bg = tuple(background) if background is not None else tuple(defaults["background"]) + (1.0,)
    if len(bg) == 3:
        bg = bg + (1.0,)
    w, h = size
    return BtVolume._render(self, _levels(levels), int(w), int(h), view,
                            [float(x) for x in up], bool(perspective), float(zoom),
                            tuple(float(x) for x in bg), int(supersample), progress)


def _isos(iso):
    """A list of finite iso values from a number or a sequence of numbers."""
    isos = [float(v) for v in (np.atleast_1d(iso) if not np.isscalar(iso) else [iso])]
    if not isos:
        raise ValueError("no iso value given")
    return isos


def _mesh(self, iso, subdivisions=None, *, tolerance=None, progress=None):
    """The isosurface `iso` (a value, or a sequence of values: their meshes in one) as a
    triangle mesh with every vertex on the exact surface: (vertices (n, 3) float64,
    faces (m, 3) uint32, normals (n, 3) float64), world coordinates, faces
    counter-clockwise around the normals (which point towards lower values, as
    vtkFlyingEdges3D's). By default an error-driven mesh (about marching cubes'
    triangles, refined where the flat triangles leave the surface by more than
    `tolerance` voxels, default defaults["mesh_tolerance"]); subdivisions 1..8: a
    uniform mesh of that many cells per BT cube edge instead."""
    return _meshes(self, iso, subdivisions, progress, tolerance)[:3]


def _part(progress, i, k):
    """`progress` for the i-th of k equal parts of a call, or None."""
    if progress is None:
        return None
    return lambda f: progress((i + f) / k)


def _meshes(self, iso, subdivisions, progress=None, tolerance=None):
    """(vertices, faces, normals, the iso value of each vertex) of every level in `iso`."""
    s = subdivisions if subdivisions is not None else defaults["mesh_subdivisions"]
    tol = float(tolerance) if tolerance is not None else defaults["mesh_tolerance"]
    vs, fs, ns, levels, offset = [], [], [], [], 0
    isos = _isos(iso)
    for i, level in enumerate(isos):
        v, f, n = BtVolume._mesh(self, level, int(s), tol, _part(progress, i, len(isos)))
        # btvol's meshes face higher values; VTK's (and btvol's files) face lower ones.
        vs.append(v)
        fs.append(f[:, [0, 2, 1]] + np.uint32(offset))
        ns.append(-n)
        levels.append(np.full(len(v), level))
        offset += len(v)
    return (np.concatenate(vs), np.ascontiguousarray(np.concatenate(fs), dtype=np.uint32),
            np.concatenate(ns), np.concatenate(levels))


def _sample_surface(self, iso, n, *, seed=0, subdivisions=None, progress=None):
    """`n` points uniform by area on the exact isosurface `iso`, and their unit normals
    pointing towards lower values (as the mesh's): ((n, 3) float64, (n, 3) float64).
    Deterministic for a given `seed` (any thread count); seeded from a mesh of
    `subdivisions` (default: the mesh default) whose triangles are refined onto the
    surface, so the points are exact roots, not mesh points."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError("n must be a positive integer, got %r" % (n,))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError("seed must be a non-negative integer, got %r" % (seed,))
    s = subdivisions if subdivisions is not None else defaults["mesh_subdivisions"]
    p, normals = BtVolume._sample_surface(self, float(iso), int(n), int(seed), int(s), progress)
    return p, -normals


def _to_vtk(self, iso, subdivisions=None, *, tolerance=None, progress=None):
    """The mesh of `iso` (a value or a sequence of values) as a vtkPolyData with point
    "Normals" (towards lower values) and the point scalars "iso", each vertex's level
    (needs VTK)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray  # noqa
    from vtkmodules.vtkCommonCore import vtkPoints  # noqa: PLC0415
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData  # noqa: PLC0415

    v, f, n, levels = _meshes(self, iso, subdivisions, progress, tolerance)
    points = vtkPoints()
    points.SetData(numpy_to_vtk(v, deep=True))
    cells = vtkCellArray()
    offsets = np.arange(0, 3 * len(f) + 1, 3, dtype=np.int64)
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(f.astype(np.int64).ravel(), deep=True))
    pd = vtkPolyData()
    pd.SetPoints(points)
    pd.SetPolys(cells)
    normals = numpy_to_vtk(n, deep=True)
    normals.SetName("Normals")
    pd.GetPointData().SetNormals(normals)
    scalars = numpy_to_vtk(levels, deep=True)
    scalars.SetName("iso")
    pd.GetPointData().SetScalars(scalars)
    return pd


def _to_pyvista(self, iso, subdivisions=None, *, tolerance=None, progress=None):
    """The mesh of `iso` (a value or a sequence of values) as a pyvista.PolyData with
    point "Normals" and "iso", as `to_vtk` (needs pyvista)."""
    import pyvista  # noqa: PLC0415

    return pyvista.wrap(_to_vtk(self, iso, subdivisions, tolerance=tolerance, progress=progress))


# The Rust methods (_render, _mesh, _sample_surface) take every argument; these give the defaults.
BtVolume.render = _render
BtVolume.mesh = _mesh
BtVolume.sample_surface = _sample_surface
BtVolume.to_vtk = _to_vtk
BtVolume.to_pyvista = _to_pyvista
