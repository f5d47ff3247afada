"""Checks of the BTVol ParaView plugin's output (ctest label `paraview`); run by pvbatch
(bash scripts/pvbatch.sh --no-x paraview/btvol_check.py MODE ...).

  capi VOLUME.vti MESH.vtp --lib libbtvol.so --iso V... [kernel options]
      The plugin's surface (written by btvol_pvbatch.py --output) equals the mesh that
      btvol's C API extracts itself (btv_volume_new, btv_filter_new, btv_convolve,
      btv_mesh_extract, called here through ctypes) from the same volume with the same
      parameters: same vertex and triangle counts, vertices within --tol voxels (default
      1e-5) of the C API's, normals opposite (VTK's point towards lower values) and
      triangles the same with flipped winding.

  merge SERIAL.vtp PARALLEL.vtp --spacing SX SY SZ [--merge-tol V]
      A distributed run's gathered surface (ranks' pieces appended, vertices on shared
      planes duplicated) equals the serial one after merging the points within
      --merge-tol voxels (default 1e-6) of each other: same
      vertex and triangle counts, the same triangles (each serial triangle exactly once:
      no cracks, no overlaps) and a symmetric vertex Hausdorff distance below --tol voxels
      (default 1e-4).

  image SCREENSHOT.png [--like REFERENCE.png]
      The screenshot shows the surface: at least --min-fraction (default 0.02) of the
      pixels differ from the background (the corner pixel's colour); with --like, it
      looks like the reference (at most 0.5% of the pixels differ by more than 8 levels).

  gui SUMMARY.json GUI.png HELP.png
      The ParaView GUI run of scripts/paraview-gui.sh: the installed plugin's proxies were
      there, the surface has points, the render view of GUI.png shows it, and HELP.png
      (the help window the Properties panel's "?" opened) is a page, not a blank window.

  help HTML_DIR BTVol.xml
      The plugin's help pages (generated from BTVol.xml into HTML_DIR and embedded in the
      plugin): one page per proxy, with its label and every property's documentation.
"""

import argparse
import ctypes
import html
import json
import os
import re
import sys
import xml.etree.ElementTree as ET

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkStaticPointLocator
from vtkmodules.vtkFiltersCore import vtkStaticCleanPolyData
from vtkmodules.vtkFiltersModeling import vtkHausdorffDistancePointSetFilter
from vtkmodules.vtkIOImage import vtkPNGReader
from vtkmodules.vtkIOXML import vtkXMLImageDataReader, vtkXMLPolyDataReader

KERNELS = ["box", "tent", "cubic-bspline", "prefiltered-bspline", "catmull-rom",
           "mitchell-netravali", "gaussian", "lanczos"]  # btv_kernel_type values
FITS = ["least-squares", "interpolate"]  # btv_fit_mode values
BTV_DTYPE_F32, BTV_DTYPE_F64 = 3, 4


class KernelDesc(ctypes.Structure):  # btv_kernel_desc
    _fields_ = [("kind", ctypes.c_uint32), ("b", ctypes.c_double), ("c", ctypes.c_double),
                ("sigma", ctypes.c_double), ("radius", ctypes.c_uint32), ("fit", ctypes.c_uint32),
                ("refinement", ctypes.c_uint32)]


class Defaults(ctypes.Structure):  # btv_defaults
    _fields_ = [("kernel", KernelDesc), ("boundary", ctypes.c_uint32), ("mesh_subdivisions", ctypes.c_uint32),
                ("surface_color", ctypes.c_float * 3), ("background", ctypes.c_float * 3),
                ("mesh_tolerance", ctypes.c_double)]


class ConvolveOptions(ctypes.Structure):  # btv_convolve_options
    _fields_ = [("boundary", ctypes.c_uint32), ("method", ctypes.c_uint32), ("precision", ctypes.c_uint32)]


failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


def read_polydata(path):
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    pd = r.GetOutput()
    if pd.GetNumberOfPoints() == 0:
        sys.exit("%s: no points (missing or empty file)" % path)
    return pd


def triangles(pd):
    polys = pd.GetPolys()
    offsets = vtk_to_numpy(polys.GetOffsetsArray())
    if not np.all(np.diff(offsets) == 3):
        sys.exit("not a triangle mesh")
    return vtk_to_numpy(polys.GetConnectivityArray()).reshape(-1, 3).astype(np.int64)


def points(pd):
    return vtk_to_numpy(pd.GetPoints().GetData()).astype(np.float64)


def capi_mesh(args):
    """The C API's meshes of the volume, concatenated in iso order."""
    lib = ctypes.CDLL(args.lib)
    P = ctypes.c_void_p
    lib.btv_last_error_message.restype = ctypes.c_char_p
    lib.btv_volume_new.argtypes = [ctypes.c_uint32, P, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t,
                                   ctypes.c_size_t, P, P, ctypes.POINTER(P)]
    lib.btv_filter_new.argtypes = [ctypes.POINTER(KernelDesc), ctypes.POINTER(P)]
    lib.btv_convolve.argtypes = [P, P, ctypes.POINTER(ConvolveOptions), ctypes.POINTER(P)]
    lib.btv_mesh_extract.argtypes = [P, ctypes.c_double, ctypes.c_uint32, ctypes.POINTER(P)]
    lib.btv_mesh_counts.argtypes = [P, ctypes.POINTER(ctypes.c_size_t), ctypes.POINTER(ctypes.c_size_t)]
    lib.btv_mesh_copy.argtypes = [P, P, ctypes.c_size_t, P, ctypes.c_size_t, P, ctypes.c_size_t]
    lib.btv_get_defaults.argtypes = [ctypes.POINTER(Defaults)]
    for f in ("btv_volume_free", "btv_filter_free", "btv_bt_free", "btv_mesh_free"):
        getattr(lib, f).argtypes = [P]

    def ok(status, what):
        if status != 0:
            sys.exit("%s failed (%d): %s" % (what, status, lib.btv_last_error_message().decode()))

    r = vtkXMLImageDataReader()
    r.SetFileName(args.volume)
    r.Update()
    img = r.GetOutput()
    arr = img.GetPointData().GetArray(args.array) if args.array else img.GetPointData().GetScalars()
    if arr is None or arr.GetNumberOfComponents() != 1:
        sys.exit("%s: no single-component point scalars" % args.volume)
    e = img.GetExtent()
    dims = [e[1] - e[0] + 1, e[3] - e[2] + 1, e[5] - e[4] + 1]
    spacing = np.array(img.GetSpacing(), dtype=np.float64)
    origin = np.array(img.GetOrigin(), dtype=np.float64) + spacing * np.array(e[0::2])
    data = vtk_to_numpy(arr)
    dtype = BTV_DTYPE_F32 if data.dtype == np.float32 else BTV_DTYPE_F64
    data = np.ascontiguousarray(data, dtype=np.float32 if dtype == BTV_DTYPE_F32 else np.float64)
    vol, flt, bt = P(), P(), P()
    ok(lib.btv_volume_new(dtype, data.ctypes.data, data.size, dims[0], dims[1], dims[2],
                          spacing.ctypes.data, origin.ctypes.data, ctypes.byref(vol)), "btv_volume_new")
    # Options left out are btvol's defaults, as the plugin's are.
    d = Defaults()
    ok(lib.btv_get_defaults(ctypes.byref(d)), "btv_get_defaults")
    k = d.kernel
    pick = lambda given, default: default if given is None else given
    desc = KernelDesc(KERNELS.index(args.kernel) if args.kernel else k.kind, pick(args.b, k.b), pick(args.c, k.c),
                      pick(args.sigma, k.sigma), pick(args.radius, k.radius),
                      FITS.index(args.fit) if args.fit else k.fit, pick(args.refinement, k.refinement))
    subdivisions = pick(args.subdivisions, d.mesh_subdivisions)
    ok(lib.btv_filter_new(ctypes.byref(desc), ctypes.byref(flt)), "btv_filter_new")
    opts = ConvolveOptions(0, 0, 0)  # clamp, lattice, f32: what vtkBTIsosurface uses
    ok(lib.btv_convolve(vol, flt, ctypes.byref(opts), ctypes.byref(bt)), "btv_convolve")
    pos, nor, tri, base = [], [], [], 0
    for iso in args.iso:
        m = P()
        ok(lib.btv_mesh_extract(bt, iso, subdivisions, ctypes.byref(m)), "btv_mesh_extract")
        nv, nt = ctypes.c_size_t(), ctypes.c_size_t()
        ok(lib.btv_mesh_counts(m, ctypes.byref(nv), ctypes.byref(nt)), "btv_mesh_counts")
        p = np.zeros((nv.value, 3))
        n = np.zeros((nv.value, 3))
        t = np.zeros((nt.value, 3), dtype=np.uint32)
        if nt.value:
            ok(lib.btv_mesh_copy(m, p.ctypes.data, p.size, n.ctypes.data, n.size, t.ctypes.data, t.size),
               "btv_mesh_copy")
        lib.btv_mesh_free(m)
        pos.append(p)
        nor.append(n)
        tri.append(t.astype(np.int64) + base)
        base += nv.value
    lib.btv_bt_free(bt)
    lib.btv_filter_free(flt)
    lib.btv_volume_free(vol)
    return np.concatenate(pos), np.concatenate(nor), np.concatenate(tri), spacing


def mode_capi(args):
    pd = read_polydata(args.mesh)
    pos, nor, tri, spacing = capi_mesh(args)
    vp, vt = points(pd), triangles(pd)
    print("plugin: %d vertices, %d triangles; C API: %d vertices, %d triangles"
          % (len(vp), len(vt), len(pos), len(tri)))
    check(len(pos) > 0 and len(tri) > 0, "the C API's surface is not empty")
    check(len(vp) == len(pos), "same vertex count")
    check(len(vt) == len(tri), "same triangle count")
    if len(vp) != len(pos) or len(vt) != len(tri):
        return
    d = np.abs((vp - pos) / spacing).max()
    check(d < args.tol, "max vertex distance %.3g voxel < %g" % (d, args.tol))
    vn = pd.GetPointData().GetNormals()
    if vn is None:
        check(False, "the plugin's output has normals")
    else:
        dn = np.abs(vtk_to_numpy(vn).astype(np.float64) + nor).max()
        check(dn < 1e-6, "normals opposite to the C API's (max deviation %.2g)" % dn)
    check(np.array_equal(vt, tri[:, [0, 2, 1]]), "same triangles, winding flipped")


def merged(pd, tol_world):
    clean = vtkStaticCleanPolyData()
    clean.SetInputData(pd)
    clean.ToleranceIsAbsoluteOn()
    clean.SetAbsoluteTolerance(tol_world)
    clean.ConvertPolysToLinesOff()
    clean.ConvertLinesToPointsOff()
    clean.ConvertStripsToPolysOff()
    clean.Update()
    return clean.GetOutput()


def triangles_in(pd, reference):
    """The triangles of pd as sorted triples of the ids of the nearest reference vertices,
    in sorted order."""
    locator = vtkStaticPointLocator()
    locator.SetDataSet(reference)
    locator.BuildLocator()
    pts = points(pd)
    ids = np.fromiter((locator.FindClosestPoint(p) for p in pts), dtype=np.int64, count=len(pts))
    t = np.sort(ids[triangles(pd)], axis=1)
    return t[np.lexsort(t.T[::-1])]


def mode_merge(args):
    h = min(args.spacing)
    serial, parallel = read_polydata(args.serial), read_polydata(args.parallel)
    print("serial: %d vertices, %d triangles; gathered: %d vertices, %d triangles"
          % (serial.GetNumberOfPoints(), serial.GetNumberOfPolys(), parallel.GetNumberOfPoints(),
             parallel.GetNumberOfPolys()))
    check(parallel.GetNumberOfPoints() >= serial.GetNumberOfPoints(),
          "the gathered surface repeats the shared vertices (%d extra)"
          % (parallel.GetNumberOfPoints() - serial.GetNumberOfPoints()))
    ms, mp = merged(serial, args.merge_tol * h), merged(parallel, args.merge_tol * h)
    print("merged (%g voxel): serial %d vertices, %d triangles; gathered %d vertices, %d triangles"
          % (args.merge_tol, ms.GetNumberOfPoints(), ms.GetNumberOfPolys(), mp.GetNumberOfPoints(),
             mp.GetNumberOfPolys()))
    check(ms.GetNumberOfPoints() == mp.GetNumberOfPoints(), "same vertex count after merging")
    check(ms.GetNumberOfPolys() == mp.GetNumberOfPolys(), "same triangle count after merging")
    check(serial.GetNumberOfPolys() == parallel.GetNumberOfPolys(),
          "the ranks' triangle counts add up to the serial count")
    # Each gathered triangle, on the nearest serial vertices, is a serial triangle, each
    # serial triangle once (no cracks, no overlaps).
    ts = triangles_in(ms, ms)
    tp = triangles_in(mp, ms)
    check(np.array_equal(ts, tp), "the same triangles, each once (no cracks, no overlaps)")
    hd = vtkHausdorffDistancePointSetFilter()
    hd.SetInputData(0, ms)
    hd.SetInputData(1, mp)
    hd.SetTargetDistanceMethodToPointToPoint()
    hd.Update()
    d = hd.GetOutput(0).GetFieldData().GetArray("HausdorffDistance").GetValue(0) / h
    check(d < args.tol, "vertex Hausdorff distance %.3g voxel < %g" % (d, args.tol))


def read_png(path):
    r = vtkPNGReader()
    r.SetFileName(path)
    r.Update()
    img = r.GetOutput()
    w, hgt, _ = img.GetDimensions()
    if w * hgt == 0:
        sys.exit("%s: not a PNG" % path)
    return vtk_to_numpy(img.GetPointData().GetScalars())[:, :3].astype(np.int64), w, hgt


def mode_image(args):
    px, w, hgt = read_png(args.png)
    bg = px[0]
    frac = float(np.mean(np.abs(px - bg).sum(axis=1) > 30))
    print("%s: %dx%d, background %s, %.1f%% surface pixels" % (args.png, w, hgt, list(bg), 100 * frac))
    check(frac >= args.min_fraction, "at least %.0f%% of the pixels show the surface" % (100 * args.min_fraction))
    if args.like:
        ref, rw, rh = read_png(args.like)
        if (rw, rh) != (w, hgt):
            check(False, "same size as %s" % args.like)
        else:
            off = float(np.mean(np.abs(px - ref).max(axis=1) > 8))
            check(off <= 0.005, "looks like %s (%.3f%% of the pixels differ by > 8)" % (args.like, 100 * off))


def mode_gui(args):
    with open(args.summary) as f:
        summary = json.loads(f.read())
    print("%s: %s" % (args.summary, summary))
    check(summary.get("plugin") is True, "the GUI had BT Isosurface and BT Synthetic Volume")
    check(summary.get("points", 0) > 1000, "the surface has points")
    px, w, hgt = read_png(args.gui)
    # The render view: right of the docks, below the toolbars (ParaView's default layout).
    view = px.reshape(hgt, w, 3)[hgt // 5: hgt * 9 // 10, w // 4: w * 95 // 100].reshape(-1, 3)
    frac = float(np.mean(np.abs(view - view[0]).sum(axis=1) > 30))
    check(frac >= 0.05, "the render view shows the surface (%.1f%% of its pixels)" % (100 * frac))
    hp, hw, hh = read_png(args.help)
    spread = float(np.mean(np.abs(hp - np.median(hp, axis=0)).sum(axis=1) > 60))
    check(hw >= 400 and hh >= 300 and spread > 0.02,
          "the help window (%dx%d) shows a page (%.1f%% text and figure pixels)" % (hw, hh, 100 * spread))


def page_text(path):
    with open(path, encoding="utf-8") as f:
        text = re.sub(r"<[^>]+>", " ", f.read())
    return " ".join(html.unescape(text).split())


def mode_help(args):
    root = ET.parse(args.xml).getroot()
    for group in root.iter("ProxyGroup"):
        for proxy in group:
            if proxy.tag != "SourceProxy":
                continue
            page = os.path.join(args.html_dir, "%s.%s.html" % (group.get("name"), proxy.get("name")))
            if not os.path.exists(page):
                check(False, "a help page %s" % page)
                continue
            text = page_text(page)
            check(proxy.get("label") in text, "%s names %s" % (os.path.basename(page), proxy.get("label")))
            docs = [proxy.find("Documentation")] + [e.find("Documentation") for e in proxy
                                                    if e.tag.endswith("Property")]
            for e, d in zip([proxy] + [e for e in proxy if e.tag.endswith("Property")], docs):
                if d is None:
                    check(False, "%s of %s has documentation" % (e.get("name"), proxy.get("name")))
                    continue
                want = " ".join((d.text or "").split())
                check(want in text, "%s: the documentation of %s" % (os.path.basename(page), e.get("name")))
            print("%s: %d documented properties" % (page, len(docs) - 1))


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="mode", required=True)
    c = sub.add_parser("capi")
    c.add_argument("volume")
    c.add_argument("mesh")
    c.add_argument("--lib", required=True, help="libbtvol.so")
    c.add_argument("--array")
    c.add_argument("--iso", type=float, nargs="+", required=True)
    c.add_argument("--kernel", choices=KERNELS, help="default: btvol's (btv_get_defaults), as the plugin's")
    c.add_argument("--sigma", type=float)
    c.add_argument("--radius", type=int)
    c.add_argument("--b", type=float)
    c.add_argument("--c", type=float)
    c.add_argument("--fit", choices=FITS)
    c.add_argument("--refinement", type=int)
    c.add_argument("--subdivisions", type=int)
    c.add_argument("--tol", type=float, default=1e-5, help="voxels")
    m = sub.add_parser("merge")
    m.add_argument("serial")
    m.add_argument("parallel")
    m.add_argument("--spacing", type=float, nargs=3, default=[1.0, 1.0, 1.0])
    m.add_argument("--tol", type=float, default=1e-4, help="voxels")
    m.add_argument("--merge-tol", type=float, default=1e-6,
                   help="voxels: the distance within which the ranks' copies of a vertex merge")
    i = sub.add_parser("image")
    i.add_argument("png")
    i.add_argument("--min-fraction", type=float, default=0.02)
    i.add_argument("--like", help="a reference PNG it must look like")
    g = sub.add_parser("gui")
    g.add_argument("summary")
    g.add_argument("gui")
    g.add_argument("help")
    h = sub.add_parser("help")
    h.add_argument("html_dir")
    h.add_argument("xml")
    args = p.parse_args(argv)
    {"capi": mode_capi, "merge": mode_merge, "image": mode_image, "gui": mode_gui,
     "help": mode_help}[args.mode](args)
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)


if __name__ == "__main__":
    main(sys.argv[1:])
