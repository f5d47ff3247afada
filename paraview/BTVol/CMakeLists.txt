# With Qt5 (qtbase5-dev, qttools5-dev, qtxmlpatterns5-dev-tools: scripts/install-deps.sh)
# the plugin carries its help (the "?" of the Properties panel shows the pages made from
# BTVol.xml's <Documentation>) and its menu icon (BTVol.qrc); without, it builds without
# both (BTVOL_PARAVIEW_GUI_EXTRAS, decided in ../CMakeLists.txt).
set(_btvol_pv_resources)
if(BTVOL_PARAVIEW_GUI_EXTRAS)
  set(_btvol_pv_resources UI_RESOURCES "${CMAKE_CURRENT_SOURCE_DIR}/BTVol.qrc")
endif()
paraview_add_plugin(BTVol
  VERSION "${PROJECT_VERSION}"
  MODULES BTVol::vtkBTIsosurface
  MODULE_FILES "${CMAKE_CURRENT_SOURCE_DIR}/Module/vtk.module"
  SERVER_MANAGER_XML BTVol.xml
  ${_btvol_pv_resources})
