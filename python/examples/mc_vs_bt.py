"""Marching cubes next to btvol's exact isosurface, with VTK, offscreen.

    python mc_vs_bt.py [out.png]

The Marschner-Lobb test signal sampled on 41^3 points: vtkFlyingEdges3D's mesh of the
samples (left) and the mesh of btvol's BT Volume of the same samples (right, every
vertex on the exact surface of the prefiltered cubic B-spline reconstruction), lit
alike and seen by one camera. Needs python3-vtk9 (or the vtk wheel) and a display
(Debian's VTK renders through X: run it under `xvfb-run -a`).
"""

import sys

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D
from vtkmodules.vtkIOImage import vtkPNGWriter
from vtkmodules.vtkRenderingCore import (vtkActor, vtkPolyDataMapper, vtkRenderer,
                                         vtkRenderWindow, vtkWindowToImageFilter)
import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (the OpenGL render window)

import btvol

out = sys.argv[1] if len(sys.argv) > 1 else "mc_vs_bt.png"

# ---- the volume: Marschner-Lobb (fM = 6, alpha = 0.25) on [-1, 1]^3, (z, y, x) order
n = 41
t = np.linspace(-1.0, 1.0, n)
z, y, x = np.meshgrid(t, t, t, indexing="ij")
r = np.sqrt(x * x + y * y)
ml = (1 - np.sin(np.pi * z / 2) + 0.25 * (1 + np.cos(2 * np.pi * 6 * np.cos(np.pi * r / 2)))) / 2.5
h = 2.0 / (n - 1)

# ---- marching cubes (VTK) and btvol on the same samples and level
img = vtkImageData()
img.SetDimensions(n, n, n)
img.SetSpacing(h, h, h)
img.SetOrigin(-1.0, -1.0, -1.0)
a = numpy_to_vtk(ml.ravel(), deep=1)
a.SetName("ml")
img.GetPointData().SetScalars(a)
fe = vtkFlyingEdges3D()
fe.SetInputData(img)
fe.SetValue(0, 0.5)
fe.ComputeNormalsOn()
fe.Update()

bt = btvol.convolve(img)  # the vtkImageData itself: spacing and origin come with it
bt_mesh = bt.to_vtk(0.5, subdivisions=2)
print("FlyingEdges: %d triangles; btvol: %d triangles on the exact surface (%s)"
      % (fe.GetOutput().GetNumberOfPolys(), bt_mesh.GetNumberOfPolys(), bt))

# ---- side by side, one camera
win = vtkRenderWindow()
win.SetOffScreenRendering(1)
win.SetSize(1200, 600)
camera = None
for i, mesh in enumerate([fe.GetOutput(), bt_mesh]):
    mapper = vtkPolyDataMapper()
    mapper.SetInputData(mesh)
    mapper.ScalarVisibilityOff()
    actor = vtkActor()
    actor.SetMapper(mapper)
    p = actor.GetProperty()
    p.SetColor(*btvol.defaults["surface_color"])
    p.SetSpecular(0.25)
    p.SetSpecularPower(40)
    p.SetInterpolationToPhong()
    ren = vtkRenderer()
    ren.SetViewport(0.5 * i, 0, 0.5 * (i + 1), 1)
    ren.SetBackground(*btvol.defaults["background"])
    ren.AddActor(actor)
    if camera is None:
        camera = ren.GetActiveCamera()
        camera.SetFocalPoint(0.0, 0.0, 0.0)
        camera.SetPosition(2.6, -3.6, 2.4)
        camera.SetViewUp(0.0, 0.0, 1.0)
        ren.ResetCamera()
        camera.Zoom(1.3)
    else:
        ren.SetActiveCamera(camera)
    win.AddRenderer(ren)
win.Render()
grab = vtkWindowToImageFilter()
grab.SetInput(win)
grab.Update()
png = vtkPNGWriter()
png.SetInputConnection(grab.GetOutputPort())
png.SetFileName(out)
png.Write()
print("wrote", out)
