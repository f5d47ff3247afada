paraview_add_plugin(BTVol
  VERSION "${PROJECT_VERSION}"
  MODULES BTVol::vtkBTIsosurface
  MODULE_FILES "${CMAKE_CURRENT_SOURCE_DIR}/Module/vtk.module"
  SERVER_MANAGER_XML BTVol.xml)
