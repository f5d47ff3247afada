# vtkBTIsosurface as a plain library for the demo. The sources depend on nothing but VTK's
# core modules and btvol.h, so a VTK module build (a ParaView plugin) can compile the same
# files; it generates its own vtkBTIsosurfaceModule.h instead of standalone/.
add_library(vtkBTIsosurface STATIC vtkBTIsosurface.cxx vtkBTIsosurface.h)
target_compile_features(vtkBTIsosurface PUBLIC cxx_std_17)
target_compile_definitions(vtkBTIsosurface PUBLIC VTKBTISOSURFACE_STATIC)
target_include_directories(vtkBTIsosurface PUBLIC
  "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/standalone")
target_link_libraries(vtkBTIsosurface PUBLIC
  btvol::btvol VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::CommonMisc)
target_compile_options(vtkBTIsosurface PRIVATE -Wall -Wextra)

add_executable(vtkBTIsosurfaceTest vtkBTIsosurfaceTest.cxx)
target_link_libraries(vtkBTIsosurfaceTest PRIVATE vtkBTIsosurface VTK::ImagingCore VTK::FiltersCore)
add_test(NAME vtk_filter COMMAND vtkBTIsosurfaceTest)
set_tests_properties(vtk_filter PROPERTIES LABELS "vtk")
