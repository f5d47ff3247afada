#!/usr/bin/env python3
"""vtkFlyingEdges3D (with its gradient normals) on a MetaImage volume at one iso level:
prints `triangles turning_rate seconds`, the turning rate measured as btvol's
Mesh::normal_turning_rate does (sum over edges of the angle between the end points'
normals, over the sum of edge lengths). Used by `cargo bench --bench smoothness`.

usage: vtk_turning_rate.py VOLUME.mhd ISO
"""
import sys
import time

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D
from vtkmodules.vtkIOImage import vtkMetaImageReader


def main():
    path, iso = sys.argv[1], float(sys.argv[2])
    reader = vtkMetaImageReader()
    reader.SetFileName(path)
    reader.Update()
    t = time.perf_counter()
    fe = vtkFlyingEdges3D()
    fe.SetInputConnection(reader.GetOutputPort())
    fe.SetValue(0, iso)
    fe.ComputeNormalsOn()
    fe.Update()
    took = time.perf_counter() - t
    mesh = fe.GetOutput()
    pts = vtk_to_numpy(mesh.GetPoints().GetData()).astype(np.float64)
    nrm = vtk_to_numpy(mesh.GetPointData().GetNormals()).astype(np.float64)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    tri = vtk_to_numpy(mesh.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    cos = np.clip(np.einsum("ij,ij->i", nrm[e[:, 0]], nrm[e[:, 1]]), -1.0, 1.0)
    length = np.linalg.norm(pts[e[:, 0]] - pts[e[:, 1]], axis=1).sum()
    print(len(tri), np.arccos(cos).sum() / length, took)


if __name__ == "__main__":
    main()
