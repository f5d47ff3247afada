# The btvol ParaView 5.11 plugin "BTVol": the filter vtkBTIsosurface (its source is
# ../vtk/vtkBTIsosurface.cxx, compiled once more here against ParaView's VTK 9.2 with the
# export header that the VTK module build generates) and the source vtkBTSyntheticSource
# (btvol's embedded volumes). A project of its own: the root CMakeLists.txt builds it as an
# ExternalProject because Debian's VTK 9.1 (the demo) and ParaView's bundled VTK 9.2 both
# define the VTK:: targets and cannot be found in one CMake project.
#
#   cmake -S paraview -B build-pv -DBTVOL_LIBRARY=$PWD/build/btvol-lib/libbtvol.so && cmake --build build-pv
# (the library as the root build stages it, with its SONAME file libbtvol.so.0 beside it,
# or an installed one: <prefix>/lib/libbtvol.so)
cmake_minimum_required(VERSION 3.18)
project(btvol_paraview VERSION 0.1.0 LANGUAGES C CXX)
include(GNUInstallDirs)
# ParaView loads plugins as shared libraries.
set(BUILD_SHARED_LIBS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

get_filename_component(BTVOL_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(BTVOL_LIBRARY "${BTVOL_SOURCE_DIR}/build/btvol-lib/libbtvol.so" CACHE FILEPATH
  "The btvol library: the root build's build/btvol-lib/libbtvol.so, or an installed one")

# ---- ParaView ------------------------------------------------------------------------
if(NOT ParaView_DIR)
  find_path(ParaView_DIR paraview-config.cmake
    PATH_SUFFIXES "lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/paraview-5.11" "lib/cmake/paraview-5.11"
    DOC "The folder of ParaView 5.11's paraview-config.cmake")
endif()
# Debian's paraview-dev config checks for the files of python3-paraview (its Python
# modules and pvpython), which cannot be installed next to libvtk9-dev: python3-paraview
# conflicts with python3-vtk9, which libvtk9-dev depends on. The plugin uses none of them.
# When they are missing, the three target files that list them are loaded first from
# copies without the file check (same targets, same paths), so ParaView's own copies see
# their targets defined and return before checking.
get_filename_component(_pv_prefix "${ParaView_DIR}/../../../.." ABSOLUTE)
if(ParaView_DIR AND NOT EXISTS "${_pv_prefix}/lib/python3/dist-packages/vtkmodules/vtkCommonCore.so")
  message(STATUS "btvol: ParaView's Python modules are not installed (python3-paraview "
    "conflicts with python3-vtk9): loading ParaView's Python and tool targets unchecked")
  foreach(_f vtk/VTKPython-targets.cmake ParaViewPython-targets.cmake ParaViewTools-targets.cmake)
    set(_src "${ParaView_DIR}/${_f}")
    get_filename_component(_dir "${_src}" DIRECTORY)
    file(READ "${_src}" _text)
    set(_check "if(NOT EXISTS \"\${_cmake_file}\")")
    string(FIND "${_text}" "${_check}" _at)
    if(_at LESS 0)
      message(FATAL_ERROR "btvol: unexpected format of ${_src}: install python3-paraview, "
        "or python3-paraview's files (scripts/install-deps.sh) with a python3-vtk9-free prefix")
    endif()
    string(REPLACE "${_check}" "if(FALSE)" _text "${_text}")
    string(REPLACE "\${CMAKE_CURRENT_LIST_FILE}" "${_src}" _text "${_text}")
    string(REPLACE "\${CMAKE_CURRENT_LIST_DIR}" "${_dir}" _text "${_text}")
    file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/paraview-targets/${_f}" "${_text}")
    include("${CMAKE_CURRENT_BINARY_DIR}/paraview-targets/${_f}")
  endforeach()
endif()

# MPI first: ParaView's config looks for it; the component list keeps it from asking for
# Qt5, which paraview-dev does not bring.
find_package(MPI REQUIRED COMPONENTS C)
find_package(ParaView REQUIRED COMPONENTS RemotingServerManager)
message(STATUS "btvol: ParaView ${ParaView_VERSION} found (${ParaView_DIR})")

# The client-server wrapping reads the wrap hierarchy files of the VTK modules the plugin
# uses; Debian ships them in python3-paraview. Without it, take them from the copy that
# scripts/install-deps.sh unpacks.
set(BTVOL_PARAVIEW_PYTHON_ROOT "/opt/btvol/python3-paraview" CACHE PATH
  "Where python3-paraview's files are unpacked when the package is not installed")
set(_missing 0)
foreach(_t IN LISTS VTK_AVAILABLE_COMPONENTS ParaView_AVAILABLE_COMPONENTS)
  foreach(_ns VTK ParaView)
    if(TARGET ${_ns}::${_t})
      get_target_property(_h ${_ns}::${_t} INTERFACE_vtk_module_hierarchy)
      if(_h AND NOT EXISTS "${_h}")
        string(REPLACE "${_pv_prefix}/" "${BTVOL_PARAVIEW_PYTHON_ROOT}/usr/" _h2 "${_h}")
        if(EXISTS "${_h2}")
          set_target_properties(${_ns}::${_t} PROPERTIES INTERFACE_vtk_module_hierarchy "${_h2}")
        else()
          set(_missing 1)
        endif()
      endif()
    endif()
  endforeach()
endforeach()
if(_missing)
  message(FATAL_ERROR "btvol: ParaView's wrap hierarchy files (python3-paraview) are missing: "
    "run scripts/install-deps.sh (it unpacks them into ${BTVOL_PARAVIEW_PYTHON_ROOT}) or set "
    "BTVOL_PARAVIEW_PYTHON_ROOT")
endif()

add_library(btvol::btvol SHARED IMPORTED GLOBAL)
set_target_properties(btvol::btvol PROPERTIES
  IMPORTED_LOCATION "${BTVOL_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${BTVOL_SOURCE_DIR}/include")
# The library's SONAME (libbtvol.so.0, build.rs) is what the plugin records.
if(EXISTS "${BTVOL_LIBRARY}")
  execute_process(COMMAND readelf -d "${BTVOL_LIBRARY}" OUTPUT_VARIABLE _dyn ERROR_QUIET)
  string(REGEX MATCH "Library soname: \\[([^]]+)\\]" _m "${_dyn}")
  if(CMAKE_MATCH_1)
    set_target_properties(btvol::btvol PROPERTIES IMPORTED_SONAME "${CMAKE_MATCH_1}")
  else()
    set_target_properties(btvol::btvol PROPERTIES IMPORTED_NO_SONAME TRUE)
  endif()
endif()

# In this build tree the plugin (lib/paraview-5.11/plugins/BTVol/) finds libbtvol.so.0
# through a RUNPATH CMake fills with the library's folder. Installed (`cmake --install`,
# or the root project's install, which runs this one's), the plugin and its module
# library sit in <libdir>/paraview-5.11/plugins/BTVol/ and find each other and
# <libdir>/libbtvol.so.0 through the RUNPATH paraview_plugin_build gives installed
# plugins ($ORIGIN and $ORIGIN/../../../): nothing installed points into a build tree.

# The GUI's extras: the help pages (ParaView turns BTVol.xml's <Documentation> into HTML
# with xmlpatterns and into a Qt help file with qhelpgenerator, embedded in the plugin)
# and the menu icon (a Qt resource). They need Qt5's development files, which
# paraview-dev does not bring (scripts/install-deps.sh installs them); without them the
# plugin is built without help and icon, which pvbatch does not use anyway.
find_package(Qt5 QUIET COMPONENTS Core Help)
find_program(BTVOL_XMLPATTERNS NAMES xmlpatterns-qt5 xmlpatterns DOC "Qt5's xmlpatterns")
if(Qt5Core_FOUND AND Qt5Help_FOUND AND BTVOL_XMLPATTERNS AND PARAVIEW_USE_QT)
  set(BTVOL_PARAVIEW_GUI_EXTRAS ON)
  message(STATUS "btvol: building the plugin with its help pages and icon (Qt ${Qt5Core_VERSION})")
else()
  set(BTVOL_PARAVIEW_GUI_EXTRAS OFF)
  message(WARNING "btvol: Qt5 Core/Help or xmlpatterns not found (Debian: qtbase5-dev "
    "qttools5-dev qtxmlpatterns5-dev-tools): the plugin is built without its help pages and icon")
endif()
if(BTVOL_PARAVIEW_GUI_EXTRAS)
  set(_btvol_pv_docs_off OFF)
else()
  set(_btvol_pv_docs_off ON)
endif()

paraview_plugin_scan(
  PLUGIN_FILES "${CMAKE_CURRENT_SOURCE_DIR}/BTVol/paraview.plugin"
  PROVIDES_PLUGINS plugins
  ENABLE_BY_DEFAULT ON)
paraview_plugin_build(
  PLUGINS ${plugins}
  RUNTIME_DESTINATION bin
  LIBRARY_DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  LIBRARY_SUBDIRECTORY "paraview-${ParaView_VERSION_MAJOR}.${ParaView_VERSION_MINOR}/plugins"
  INSTALL_HEADERS OFF
  DISABLE_XML_DOCUMENTATION ${_btvol_pv_docs_off})
