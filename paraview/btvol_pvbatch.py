"""btvol in ParaView: loads the BTVol plugin, extracts exact isosurfaces with its
"BT Isosurface" filter and saves a screenshot, on one process or under MPI.

    bash scripts/pvbatch.sh paraview/btvol_pvbatch.py                # embedded bucky, iso 50
    bash scripts/pvbatch.sh -n 2 paraview/btvol_pvbatch.py --wavelet --iso 120 160 200
    bash scripts/pvbatch.sh paraview/btvol_pvbatch.py VOLUME.vti --iso 600 --screenshot out.png

scripts/pvbatch.sh puts ParaView's Python modules on PYTHONPATH when python3-paraview is
not installed, starts Xvfb when a screenshot needs X and runs `mpiexec -n N pvbatch` for
-n N. Plain `pvbatch paraview/btvol_pvbatch.py ...` works where python3-paraview is
installed (add --no-screenshot without an X display).

The input is a volume file (any image-data format ParaView reads: .vti .mhd .nrrd .vtk
...), the Wavelet source (--wavelet) or, by default, btvol's embedded C60 "bucky"
density (the plugin's "BT Synthetic Volume" source, 64^3). --output writes the gathered
surface (.vtp, all ranks' triangles appended, shared vertices not merged), --save-input
the input volume (.vti, one process only); the JSON line printed at the end (counts,
timings) also goes to --summary.
"""

import argparse
import json
import os
import sys
import time

from paraview import servermanager
from paraview.simple import (  # BTIsosurface and BTSyntheticVolume come with the plugin
    ColorBy,
    GetActiveCamera,
    GetActiveViewOrCreate,
    LoadPlugin,
    OpenDataFile,
    ResetCamera,
    SaveScreenshot,
    Show,
    Wavelet,
)

KERNELS = {
    "box": "Box",
    "tent": "Tent",
    "cubic-bspline": "Cubic B-spline",
    "prefiltered-bspline": "Prefiltered B-spline",
    "catmull-rom": "Catmull-Rom",
    "mitchell-netravali": "Mitchell-Netravali",
    "gaussian": "Gaussian",
    "lanczos": "Lanczos",
}
FITS = {"least-squares": "Least squares", "interpolate": "Interpolate"}


def default_plugin():
    """The plugin of the CMake build next to this script (build-pv/ or build/)."""
    env = os.environ.get("BTVOL_PARAVIEW_PLUGIN")
    if env:
        return env
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    import glob  # noqa: PLC0415
    for build in ("build", "build-pv"):
        # <libdir> is lib, or lib/<multiarch> for a /usr prefix.
        for p in sorted(glob.glob(os.path.join(root, build, "paraview", "lib*", "**", "paraview-5.11",
                                               "plugins", "BTVol", "BTVol.so"), recursive=True)):
            return p
    return None


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("volume", nargs="?", help="volume file (default: the embedded bucky density)")
    p.add_argument("--wavelet", action="store_true", help="use ParaView's Wavelet source")
    p.add_argument("--wavelet-extent", type=int, default=10, help="the Wavelet's samples are -N..N per axis")
    p.add_argument("--size", type=int, default=64, help="samples per axis of the embedded volume")
    p.add_argument("--marschner-lobb", action="store_true", help="embedded Marschner-Lobb instead of bucky")
    p.add_argument("--array", help="point array to contour (default: the input's active scalars)")
    p.add_argument("--iso", type=float, nargs="+", help="iso values (default: 50 for bucky, 157 for the wavelet, "
                   "0.5 for Marschner-Lobb, the middle of the range otherwise)")
    # Options left out keep the plugin's defaults (btvol's, from btv_get_defaults).
    p.add_argument("--kernel", choices=sorted(KERNELS), help="default: the plugin's")
    p.add_argument("--sigma", type=float, help="Gaussian sigma (voxels)")
    p.add_argument("--radius", type=int, help="Gaussian radius / Lanczos lobes")
    p.add_argument("--b", type=float, help="Mitchell-Netravali B")
    p.add_argument("--c", type=float, help="Mitchell-Netravali C")
    p.add_argument("--fit", choices=sorted(FITS))
    p.add_argument("--refinement", type=int)
    p.add_argument("--subdivisions", type=int, help="mesh cells per BT cube edge")
    p.add_argument("--plugin", help="path of BTVol.so (default: the one ParaView loaded from "
                   "PV_PLUGIN_PATH, else $BTVOL_PARAVIEW_PLUGIN or the build tree's)")
    p.add_argument("--output", help="write the gathered surface to this .vtp")
    p.add_argument("--save-input", help="write the input volume to this .vti (one process only)")
    p.add_argument("--screenshot", default="btvol_pvbatch.png", help="PNG to save (default %(default)s)")
    p.add_argument("--no-screenshot", action="store_true", help="no rendering (no X display needed)")
    p.add_argument("--resolution", type=int, nargs=2, default=[800, 600])
    p.add_argument("--summary", help="write the JSON line of counts and timings to this file too")
    p.add_argument("--iso-change", type=float, metavar="V",
                   help="at the end, change the level to V and update again: fails when "
                        "that convolves again (the BT Volume must be reused)")
    return p.parse_args(argv)


def main(argv):
    args = parse_args(argv)
    import paraview.simple as pvs
    if args.plugin is None and hasattr(pvs, "BTIsosurface"):
        # Loaded at start-up from PV_PLUGIN_PATH (an installed plugin), on every rank.
        globals().update(BTIsosurface=pvs.BTIsosurface, BTSyntheticVolume=pvs.BTSyntheticVolume)
    else:
        plugin = args.plugin or default_plugin()
        if not plugin or not os.path.exists(plugin):
            sys.exit("btvol_pvbatch: BTVol.so not found (build it with CMake, or pass --plugin, set "
                     "BTVOL_PARAVIEW_PLUGIN or PV_PLUGIN_PATH)")
        LoadPlugin(plugin, ns=globals())  # on every rank (the "server" of pvbatch)
    ranks = servermanager.vtkProcessModule.GetProcessModule().GetNumberOfLocalPartitions()

    # ---- input -------------------------------------------------------------------------
    if args.volume:
        src = OpenDataFile(args.volume)
        if src is None:
            sys.exit("btvol_pvbatch: ParaView cannot read %s" % args.volume)
        what = args.volume
    elif args.wavelet:
        n = args.wavelet_extent
        src = Wavelet(WholeExtent=[-n, n, -n, n, -n, n])
        what = "wavelet"
    else:
        src = BTSyntheticVolume(Kind="Marschner-Lobb" if args.marschner_lobb else "Bucky", Size=args.size)
        what = ("marschner-lobb" if args.marschner_lobb else "bucky") + "-%d" % args.size
    src.UpdatePipelineInformation()
    src.UpdatePipeline()
    pd = src.GetDataInformation().GetPointDataInformation()
    array = args.array
    if not array:
        names = [pd.GetArrayInformation(i).GetName() for i in range(pd.GetNumberOfArrays())]
        names = [n for n in names if n != "vtkGhostType"]
        if not names:
            sys.exit("btvol_pvbatch: the input has no point arrays")
        array = names[0]
    isos = args.iso
    if not isos:
        if what.startswith("bucky"):
            isos = [50.0]
        elif what == "wavelet":
            isos = [157.0]
        elif what.startswith("marschner-lobb"):
            isos = [0.5]
        else:
            lo, hi = src.PointData[array].GetRange()
            isos = [0.5 * (lo + hi)]

    # ---- the filter -----------------------------------------------------------------------
    bt = BTIsosurface(Input=src)
    bt.ContourBy = ["POINTS", array]
    bt.Isosurfaces = isos
    for prop, value in (("Kernel", KERNELS.get(args.kernel)), ("Sigma", args.sigma),
                        ("Radius", args.radius), ("B", args.b), ("C", args.c),
                        ("FitMode", FITS.get(args.fit)), ("Refinement", args.refinement),
                        ("MeshSubdivisions", args.subdivisions)):
        if value is not None:
            setattr(bt, prop, value)
    start = time.perf_counter()
    bt.UpdatePipeline()
    seconds = time.perf_counter() - start
    info = bt.GetDataInformation()
    summary = {
        "input": what,
        "array": array,
        "iso": isos,
        "kernel": args.kernel or "default",
        "ranks": ranks,
        "points": info.GetNumberOfPoints(),
        "triangles": info.GetNumberOfCells(),
        "filter_seconds": round(seconds, 4),
    }
    bt.UpdatePropertyInformation()  # the filter's own timings, from rank 0
    summary["convolve_seconds_rank0"] = round(bt.GetPropertyValue("ConvolveTime"), 4)
    summary["mesh_seconds_rank0"] = round(bt.GetPropertyValue("MeshTime"), 4)

    if args.output:
        mesh = servermanager.Fetch(bt)  # every rank's piece, appended on rank 0
        from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

        w = vtkXMLPolyDataWriter()
        w.SetFileName(args.output)
        w.SetInputData(mesh)
        w.SetDataModeToBinary()
        if not w.Write():
            sys.exit("btvol_pvbatch: cannot write %s" % args.output)
    if args.save_input:
        if ranks > 1:
            print("btvol_pvbatch: --save-input needs one process; skipped", file=sys.stderr)
        else:
            from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

            w = vtkXMLImageDataWriter()
            w.SetFileName(args.save_input)
            w.SetInputData(servermanager.Fetch(src))
            if not w.Write():
                sys.exit("btvol_pvbatch: cannot write %s" % args.save_input)

    if not args.no_screenshot:
        view = GetActiveViewOrCreate("RenderView")
        view.ViewSize = args.resolution
        view.Background = [1.0, 1.0, 1.0]
        view.OrientationAxesVisibility = 0
        try:  # 5.11: backgrounds come from the color palette unless overridden
            view.UseColorPaletteForBackground = 0
        except AttributeError:
            pass
        display = Show(bt, view)
        ColorBy(display, None)
        display.DiffuseColor = [0.85, 0.55, 0.2]
        display.AmbientColor = [0.85, 0.55, 0.2]
        view.CameraPosition = [-1.0, -1.0, -1.0]
        view.CameraFocalPoint = [0.0, 0.0, 0.0]
        view.CameraViewUp = [0.0, 0.0, 1.0]
        ResetCamera(view)
        GetActiveCamera().Zoom(1.4)
        start = time.perf_counter()
        SaveScreenshot(args.screenshot, view, ImageResolution=args.resolution)
        summary["render_seconds"] = round(time.perf_counter() - start, 4)
        summary["screenshot"] = os.path.abspath(args.screenshot)

    if args.iso_change is not None:
        bt.Isosurfaces = [args.iso_change]
        start = time.perf_counter()
        bt.UpdatePipeline()
        summary["iso_change_seconds"] = round(time.perf_counter() - start, 4)
        bt.UpdatePropertyInformation()
        again = bt.GetPropertyValue("ConvolveTime")
        summary["iso_change_convolve_seconds_rank0"] = round(again, 4)
        if again > 0.0:
            sys.exit("btvol_pvbatch: the iso change convolved the volume again (%.3f s)" % again)
    line = json.dumps(summary)
    print(line)
    if args.summary:
        with open(args.summary, "w") as f:
            f.write(line + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
