# The VTK module of the plugin. vtkBTIsosurface.{h,cxx} are the files in ../../../vtk,
# not copies; their export macro comes from the vtkBTIsosurfaceModule.h that this module
# build generates (LIBRARY_NAME vtkBTIsosurface), so vtk/standalone stays off the path.
set(_btvol_vtk "${BTVOL_SOURCE_DIR}/vtk")
vtk_module_add_module(BTVol::vtkBTIsosurface
  SOURCES "${_btvol_vtk}/vtkBTIsosurface.cxx" vtkBTSyntheticSource.cxx
  HEADERS "${_btvol_vtk}/vtkBTIsosurface.h" vtkBTSyntheticSource.h)
vtk_module_include(BTVol::vtkBTIsosurface PUBLIC "$<BUILD_INTERFACE:${_btvol_vtk}>")
vtk_module_link(BTVol::vtkBTIsosurface PRIVATE btvol::btvol)
vtk_module_compile_features(BTVol::vtkBTIsosurface PUBLIC cxx_std_17)
