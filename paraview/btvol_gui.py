"""The README's ParaView GUI steps, run inside the GUI (paraview --script=this file) by
scripts/paraview-gui.sh: the BTVol plugin, loaded by ParaView from PV_PLUGIN_PATH (an
installed plugin folder), gives Sources > btvol > BT Synthetic Volume and Filters >
btvol > BT Isosurface; the surface of the embedded bucky density at iso 50 is shown with
btvol's defaults. Writes a JSON line to $BTVOL_GUI_SUMMARY: whether the plugin's proxies
were there, and the surface's point and cell counts."""

import json
import os

import paraview.simple as pvs

summary = {"plugin": hasattr(pvs, "BTIsosurface") and hasattr(pvs, "BTSyntheticVolume")}
if summary["plugin"]:
    src = pvs.BTSyntheticVolume(Size=64)
    src.UpdatePipeline()
    iso = pvs.BTIsosurface(Input=src)
    iso.Isosurfaces = [50.0]
    view = pvs.GetActiveViewOrCreate("RenderView")
    pvs.Show(iso, view)
    pvs.ResetCamera(view)
    pvs.SetActiveSource(iso)  # the Properties panel (and its "?") shows BT Isosurface
    pvs.Render(view)
    info = iso.GetDataInformation()
    summary.update(points=info.GetNumberOfPoints(), cells=info.GetNumberOfCells())
with open(os.environ.get("BTVOL_GUI_SUMMARY", "btvol_gui.json"), "w") as f:
    f.write(json.dumps(summary) + "\n")
