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
GIL; Ctrl-C (KeyboardInterrupt) stops them, keeping nothing. Errors are ValueError
(bad arguments), MemoryError (beyond btvol's limits), OSError (files),
btvol.FormatError (malformed files, a ValueError) and NotImplementedError.
"""

from __future__ import annotations

import numpy as np

from . import _btvol
from ._btvol import BtVolume, FormatError, __version__, load

__all__ = ["BtVolume", "FormatError", "convolve", "load", "defaults", "__version__"]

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
    origin = tuple(o + s * e for o, s, e in zip(data.GetOrigin(), spacing, extent[0::2]))
    if hasattr(data, "GetDirectionMatrix"):
        m = data.GetDirectionMatrix()
        if any(m.GetElement(r, c) != (1.0 if r == c else 0.0) for r in range(3) for c in range(3)):
            raise NotImplementedError("image data with a direction matrix (btvol places "
                                      "axis-aligned grids only)")
    return vtk_to_numpy(arr).reshape(nz, ny, nx), spacing, origin


def convolve(data, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), *, kernel=None, fit=None,
             refinement=None, boundary="clamp", precision="f32", storage="lattice", sigma=None,
             radius=None, b=None, c=None, array=None):
    """The BT Volume of sampled data convolved with a reconstruction kernel.

    data: a 3-D numpy array (C order: (z, y, x); Fortran order: (x, y, z)) of uint8,
    uint16, int16, uint32, int32, float32 or float64 (other numeric dtypes are converted
    to float32), or a vtkImageData / pyvista.ImageData (its active point scalars, or
    the point array named by `array`; its spacing and origin are used).
    kernel: "prefiltered-bspline" (default), "catmull-rom", "cubic-bspline", "tent",
    "box", "mitchell-netravali" (b, c), "gaussian" (sigma, radius), "lanczos" (radius
    lobes). fit: "interpolate" (default) or "least-squares". refinement: BT cubes per
    voxel edge, 1..4. boundary: "clamp", "zero" or "mirror". precision: "f32" or "f16".
    storage: "lattice" (every ordinate now) or "on-demand" (bricks as they are needed).
    The samples are read once into btvol's float32 volume (no other copy).
    """
    if hasattr(data, "GetPointData") and hasattr(data, "GetDimensions"):
        data, spacing, origin = _from_vtk(data, array)
    a = np.asarray(data)
    if a.ndim != 3:
        raise ValueError("a volume is a 3-D array, got %d dimensions" % a.ndim)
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
        float(c if c is not None else d["mitchell_bc"][1]))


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
            perspective=False, zoom=1.0, background=None, supersample=1):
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
                            tuple(float(x) for x in bg), int(supersample))


def _mesh(self, iso, subdivisions=None):
    """The isosurface `iso` as a triangle mesh with every vertex on the exact surface:
    (vertices (n, 3) float64, faces (m, 3) uint32, normals (n, 3) float64), world
    coordinates, faces counter-clockwise around the normals (which point towards lower
    values, as vtkFlyingEdges3D's). subdivisions: mesh cells per BT cube edge (1..8)."""
    s = subdivisions if subdivisions is not None else defaults["mesh_subdivisions"]
    v, f, n = BtVolume._mesh(self, float(iso), int(s))
    # btvol's meshes face higher values; VTK's (and btvol's files) face lower ones.
    return v, np.ascontiguousarray(f[:, [0, 2, 1]]), -n


def _to_vtk(self, iso, subdivisions=None):
    """The mesh of `iso` as a vtkPolyData with point "Normals" (needs VTK)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray  # noqa
    from vtkmodules.vtkCommonCore import vtkPoints  # noqa: PLC0415
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData  # noqa: PLC0415

    v, f, n = _mesh(self, iso, subdivisions)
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
    return pd


def _to_pyvista(self, iso, subdivisions=None):
    """The mesh of `iso` as a pyvista.PolyData with point "Normals" (needs pyvista)."""
    import pyvista  # noqa: PLC0415

    return pyvista.wrap(_to_vtk(self, iso, subdivisions))


# The Rust methods (_render, _mesh) take every argument; these give the defaults.
BtVolume.render = _render
BtVolume.mesh = _mesh
BtVolume.to_vtk = _to_vtk
BtVolume.to_pyvista = _to_pyvista
