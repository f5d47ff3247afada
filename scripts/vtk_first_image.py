#!/usr/bin/env python3
"""VTK's marching-cubes route to a first image, for `cargo bench --bench scale`: reads a
MetaImage volume, runs vtkFlyingEdges3D (with normals) at ISO and renders the mesh
offscreen at W x H; then changes the level to ISO2 and renders again. Prints one line:
`first_image_s iso_change_s peak_rss_bytes triangles` (wall-clock seconds from the start
of the read). Needs an X display (scripts/with-xvfb.sh), as Debian's VTK renders
through X.

usage: vtk_first_image.py VOLUME.mhd ISO ISO2 W H
"""
import resource
import sys
import time


def main():
    path, iso, iso2 = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    w, h = int(sys.argv[4]), int(sys.argv[5])
    from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D
    from vtkmodules.vtkIOImage import vtkMetaImageReader
    from vtkmodules.vtkRenderingCore import (vtkActor, vtkPolyDataMapper,
                                             vtkRenderer, vtkRenderWindow)
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 (the OpenGL backend)

    t0 = time.perf_counter()
    reader = vtkMetaImageReader()
    reader.SetFileName(path)
    fe = vtkFlyingEdges3D()
    fe.SetInputConnection(reader.GetOutputPort())
    fe.SetValue(0, iso)
    fe.ComputeNormalsOn()
    mapper = vtkPolyDataMapper()
    mapper.SetInputConnection(fe.GetOutputPort())
    mapper.ScalarVisibilityOff()
    actor = vtkActor()
    actor.SetMapper(mapper)
    ren = vtkRenderer()
    ren.AddActor(actor)
    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(w, h)
    win.AddRenderer(ren)
    ren.ResetCamera()
    win.Render()
    first = time.perf_counter() - t0
    tris = fe.GetOutput().GetNumberOfPolys()
    t1 = time.perf_counter()
    fe.SetValue(0, iso2)
    win.Render()
    change = time.perf_counter() - t1
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(first, change, rss, tris)


if __name__ == "__main__":
    main()
