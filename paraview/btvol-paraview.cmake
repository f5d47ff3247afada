# Included by the root CMakeLists.txt: builds the ParaView plugin (paraview/, its own CMake
# project) as an ExternalProject and adds its ctest tests (label `paraview`). A separate
# project because Debian's VTK 9.1 (vtkBTIsosurface for the demo) and ParaView's bundled
# VTK 9.2 both define the VTK:: targets and CMake functions, which cannot be loaded twice
# in one project.
#
# Needs: paraview + paraview-dev (ParaView 5.11), mpiexec, and ParaView's Python modules
# (python3-paraview, or the copy scripts/install-deps.sh unpacks into $BTVOL_DEPS_DIR,
# /opt/btvol by default, because python3-paraview conflicts with libvtk9-dev's python3-vtk9).

set(BTVOL_DEPS_DIR "/opt/btvol" CACHE PATH
  "Where scripts/install-deps.sh unpacks python3-paraview when the package is not installed")
find_path(BTVOL_PARAVIEW_DIR paraview-config.cmake
  HINTS "${ParaView_DIR}" ENV ParaView_DIR
  PATH_SUFFIXES "lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/paraview-5.11" "lib/cmake/paraview-5.11"
  DOC "The folder of ParaView 5.11's paraview-config.cmake (Debian: paraview-dev)")
find_program(BTVOL_PVBATCH pvbatch DOC "ParaView's pvbatch")
find_program(BTVOL_MPIEXEC mpiexec DOC "mpiexec for the 2-rank test")
set(_pv_python_ok FALSE)
foreach(_p "/usr/lib/python3/dist-packages" "${BTVOL_DEPS_DIR}/python3-paraview/usr/lib/python3/dist-packages")
  if(EXISTS "${_p}/paraview/simple.py")
    set(_pv_python_ok TRUE)
  endif()
endforeach()

set(_pv_missing "")
if(NOT BTVOL_PARAVIEW_DIR)
  list(APPEND _pv_missing "ParaView 5.11's CMake package (paraview-dev)")
endif()
if(NOT BTVOL_PVBATCH)
  list(APPEND _pv_missing "pvbatch (paraview)")
endif()
if(NOT BTVOL_MPIEXEC)
  list(APPEND _pv_missing "mpiexec (openmpi-bin)")
endif()
if(NOT _pv_python_ok)
  list(APPEND _pv_missing "ParaView's Python modules (python3-paraview, or its copy in ${BTVOL_DEPS_DIR})")
endif()

if(_pv_missing)
  string(REPLACE ";" ", " _pv_missing "${_pv_missing}")
  string(CONCAT _pv_why "ParaView not found: missing ${_pv_missing}; run scripts/install-deps.sh "
    "(Debian 12: paraview paraview-dev openmpi-bin python3-numpy, and python3-paraview unpacked) "
    "or set ParaView_DIR")
  message(WARNING "btvol: ${_pv_why}. Building without the ParaView plugin; the `paraview` tests are skipped.")
  add_test(NAME paraview_plugin
    COMMAND ${CMAKE_COMMAND} -E echo "SKIPPED: ${_pv_why}")
  set_tests_properties(paraview_plugin PROPERTIES LABELS "paraview"
    SKIP_REGULAR_EXPRESSION "SKIPPED:")
  return()
endif()
message(STATUS "btvol: ParaView found (${BTVOL_PARAVIEW_DIR}): building the BTVol plugin in paraview/")

include(ExternalProject)
set(BTVOL_PARAVIEW_PLUGIN
  "${CMAKE_BINARY_DIR}/paraview/${CMAKE_INSTALL_LIBDIR}/paraview-5.11/plugins/BTVol/BTVol.so")
ExternalProject_Add(btvol_paraview
  SOURCE_DIR "${PROJECT_SOURCE_DIR}/paraview"
  BINARY_DIR "${CMAKE_BINARY_DIR}/paraview"
  PREFIX "${CMAKE_BINARY_DIR}/paraview-ep"
  CMAKE_ARGS
    "-DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}"
    "-DCMAKE_C_COMPILER=${CMAKE_C_COMPILER}"
    "-DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}"
    "-DParaView_DIR=${BTVOL_PARAVIEW_DIR}"
    "-DBTVOL_LIBRARY=${BTVOL_LIBRARY}"
    "-DBTVOL_PARAVIEW_PYTHON_ROOT=${BTVOL_DEPS_DIR}/python3-paraview"
    "-DCMAKE_INSTALL_LIBDIR=${CMAKE_INSTALL_LIBDIR}"
  INSTALL_COMMAND ""
  BUILD_ALWAYS TRUE # the plugin compiles ../vtk/vtkBTIsosurface.cxx: let its make decide
  BUILD_BYPRODUCTS "${BTVOL_PARAVIEW_PLUGIN}"
  DEPENDS btvol_cargo)

# `cmake --install build` installs the plugin too (component `paraview`) into
# <prefix>/<libdir>/paraview-5.11/plugins/BTVol/, next to <libdir>/libbtvol.so.0, which it
# finds through $ORIGIN: load it with PV_PLUGIN_PATH=<that folder> or Tools > Manage Plugins.
install(CODE "
  execute_process(COMMAND \"${CMAKE_COMMAND}\" --install \"${CMAKE_BINARY_DIR}/paraview\"
    --prefix \"\${CMAKE_INSTALL_PREFIX}\" RESULT_VARIABLE _btvol_pv_rc)
  if(_btvol_pv_rc)
    message(FATAL_ERROR \"btvol: installing the ParaView plugin failed (\${_btvol_pv_rc})\")
  endif()" COMPONENT paraview)

# ---- tests -----------------------------------------------------------------------------
# scripts/pvbatch.sh finds ParaView's Python modules, starts Xvfb for screenshots and runs
# mpiexec for -n 2. Outputs go to build/paraview-tests/.
set(_pv_out "${CMAKE_BINARY_DIR}/paraview-tests")
file(MAKE_DIRECTORY "${_pv_out}")
set(_pv_run bash "${PROJECT_SOURCE_DIR}/scripts/pvbatch.sh")
set(_pv_script "${PROJECT_SOURCE_DIR}/paraview/btvol_pvbatch.py")
set(_pv_check "${PROJECT_SOURCE_DIR}/paraview/btvol_check.py")
set(_pv_env "BTVOL_PARAVIEW_PLUGIN=${BTVOL_PARAVIEW_PLUGIN}" "BTVOL_DEPS_DIR=${BTVOL_DEPS_DIR}")

function(btvol_pv_test name)
  cmake_parse_arguments(PARSE_ARGV 1 T "" "SETUP;PROCESSORS" "REQUIRES;COMMAND")
  add_test(NAME ${name} COMMAND ${T_COMMAND})
  set_tests_properties(${name} PROPERTIES LABELS "paraview" ENVIRONMENT "${_pv_env}" TIMEOUT 180)
  if(T_SETUP)
    set_tests_properties(${name} PROPERTIES FIXTURES_SETUP ${T_SETUP})
  endif()
  if(T_REQUIRES)
    set_property(TEST ${name} PROPERTY FIXTURES_REQUIRED ${T_REQUIRES})
  endif()
  if(T_PROCESSORS)
    set_tests_properties(${name} PROPERTIES PROCESSORS ${T_PROCESSORS})
  endif()
endfunction()

# The Wavelet (41^3 samples, RTData), 2 iso values, the prefiltered B-spline (its recursive
# prefilter asks for 2 + 12 ghost layers: the 2 pieces of 21 planes get 14 of the other's
# 20, so they are truncated), refinement 2, 1 mesh subdivision.
set(_pv_wavelet --wavelet --wavelet-extent 20 --iso 130 190 --kernel prefiltered-bspline
  --refinement 2 --subdivisions 1)
btvol_pv_test(paraview_wavelet SETUP pv_wavelet
  COMMAND ${_pv_run} --no-x ${_pv_script} ${_pv_wavelet} --no-screenshot --iso-change 160
    --output "${_pv_out}/wavelet.vtp" --save-input "${_pv_out}/wavelet.vti" --summary "${_pv_out}/wavelet.json")
btvol_pv_test(paraview_wavelet_capi REQUIRES pv_wavelet
  COMMAND ${_pv_run} --no-x ${_pv_check} capi "${_pv_out}/wavelet.vti" "${_pv_out}/wavelet.vtp"
    --lib "${BTVOL_LIBRARY}" --iso 130 190 --kernel prefiltered-bspline --refinement 2 --subdivisions 1)
btvol_pv_test(paraview_wavelet_mpi2 SETUP pv_wavelet_mpi2 PROCESSORS 2
  COMMAND ${_pv_run} -n 2 --no-x ${_pv_script} ${_pv_wavelet} --no-screenshot
    --output "${_pv_out}/wavelet-mpi2.vtp" --summary "${_pv_out}/wavelet-mpi2.json")
# The truncated ghosts leave the pieces' prefiltered coefficients slightly different
# (by 0.268^14 of their size at the shared plane), which can turn an ordinate's last f32
# bit (3e-5 of RTData's ~300) and move a shared vertex by up to a few 1e-6 voxel
# (2.5e-6 and 4.9e-6 seen, by the phase-tap and the separable sums): its two copies
# merge within 1e-5 voxel (no two serial vertices are that close), 10x inside the
# Hausdorff check.
btvol_pv_test(paraview_wavelet_mpi2_merge REQUIRES "pv_wavelet;pv_wavelet_mpi2"
  COMMAND ${_pv_run} --no-x ${_pv_check} merge "${_pv_out}/wavelet.vtp" "${_pv_out}/wavelet-mpi2.vtp"
    --merge-tol 1e-5)

# The embedded default (bucky 64^3, iso 50) with the plugin's defaults (btvol's, from
# btv_get_defaults: the prefiltered B-spline, 1 mesh subdivision), rendered under Xvfb.
btvol_pv_test(paraview_bucky SETUP pv_bucky
  COMMAND ${_pv_run} ${_pv_script} --output "${_pv_out}/bucky.vtp" --save-input "${_pv_out}/bucky.vti"
    --screenshot "${_pv_out}/bucky.png" --summary "${_pv_out}/bucky.json")
btvol_pv_test(paraview_bucky_capi REQUIRES pv_bucky
  COMMAND ${_pv_run} --no-x ${_pv_check} capi "${_pv_out}/bucky.vti" "${_pv_out}/bucky.vtp"
    --lib "${BTVOL_LIBRARY}" --iso 50)
btvol_pv_test(paraview_bucky_png REQUIRES pv_bucky
  COMMAND ${_pv_run} --no-x ${_pv_check} image "${_pv_out}/bucky.png")
btvol_pv_test(paraview_bucky_mpi2 SETUP pv_bucky_mpi2 PROCESSORS 2
  COMMAND ${_pv_run} -n 2 ${_pv_script} --iso-change 80 --output "${_pv_out}/bucky-mpi2.vtp"
    --screenshot "${_pv_out}/bucky-mpi2.png" --summary "${_pv_out}/bucky-mpi2.json")
btvol_pv_test(paraview_bucky_mpi2_merge REQUIRES "pv_bucky;pv_bucky_mpi2"
  COMMAND ${_pv_run} --no-x ${_pv_check} merge "${_pv_out}/bucky.vtp" "${_pv_out}/bucky-mpi2.vtp")
btvol_pv_test(paraview_bucky_mpi2_png REQUIRES "pv_bucky;pv_bucky_mpi2"
  COMMAND ${_pv_run} --no-x ${_pv_check} image "${_pv_out}/bucky-mpi2.png" --like "${_pv_out}/bucky.png")

# The installed plugin: `cmake --install` (components btvol and paraview) into a fresh
# prefix; the plugin's RUNPATH must not name the build tree; pvbatch loads it from
# PV_PLUGIN_PATH alone (no BTVOL_PARAVIEW_PLUGIN, no --plugin) and meshes the bucky
# default; the GUI (scripts/paraview-gui.sh, under Xvfb) loads it the same way, shows the
# surface and opens btvol's help page from the Properties panel's "?"; the help pages
# hold every property's documentation.
set(_pv_prefix "${CMAKE_BINARY_DIR}/paraview-install-test")
set(_pv_installed "${_pv_prefix}/${CMAKE_INSTALL_LIBDIR}/paraview-5.11/plugins/BTVol")
add_test(NAME paraview_install COMMAND bash -c "set -e
  rm -rf '${_pv_prefix}'
  for c in btvol paraview; do '${CMAKE_COMMAND}' --install '${CMAKE_BINARY_DIR}' --prefix '${_pv_prefix}' --component $c; done
  for f in '${_pv_installed}/BTVol.so' '${_pv_installed}/libvtkBTIsosurface.so'; do
    rp=$(readelf -d \"$f\" | grep -E 'R(UN)?PATH' || true)
    echo \"$f: $rp\"
    case \"$rp\" in *'${CMAKE_BINARY_DIR}'*|*'${PROJECT_SOURCE_DIR}'/target*) echo 'RUNPATH names the build tree' >&2; exit 1 ;; esac
  done
  lib=$(ldd '${_pv_installed}/BTVol.so' | grep 'libbtvol.so.0 => ' | sed 's/.*=> //; s/ (.*//')
  echo "BTVol.so loads $lib"
  [ "$(realpath "$lib")" = "$(realpath '${_pv_prefix}/${CMAKE_INSTALL_LIBDIR}/libbtvol.so.0')" ] || { echo 'the plugin does not load the installed libbtvol.so.0' >&2; exit 1; }")
set_tests_properties(paraview_install PROPERTIES LABELS "paraview;install" FIXTURES_SETUP pv_install TIMEOUT 300)
add_test(NAME paraview_installed_pvbatch
  COMMAND ${_pv_run} --no-x ${_pv_script} --no-screenshot --output "${_pv_out}/installed.vtp")
set_tests_properties(paraview_installed_pvbatch PROPERTIES LABELS "paraview;install"
  FIXTURES_REQUIRED pv_install TIMEOUT 180
  # No fallback to the build tree's plugin: a BTVOL_PARAVIEW_PLUGIN that is not there.
  ENVIRONMENT "PV_PLUGIN_PATH=${_pv_installed};BTVOL_PARAVIEW_PLUGIN=${_pv_prefix}/none/BTVol.so;BTVOL_DEPS_DIR=${BTVOL_DEPS_DIR}")
btvol_pv_test(paraview_installed_capi REQUIRES "pv_bucky;pv_install"
  COMMAND ${_pv_run} --no-x ${_pv_check} capi "${_pv_out}/bucky.vti" "${_pv_out}/installed.vtp"
    --lib "${_pv_prefix}/${CMAKE_INSTALL_LIBDIR}/libbtvol.so.0" --iso 50)
set_tests_properties(paraview_installed_capi PROPERTIES DEPENDS paraview_installed_pvbatch)
# The help pages and the GUI's "?" exist only when the plugin was built with Qt5's dev
# files (paraview/CMakeLists.txt decides the same way); otherwise these say they skip.
find_package(Qt5 QUIET COMPONENTS Core Help)
find_program(BTVOL_XMLPATTERNS NAMES xmlpatterns-qt5 xmlpatterns DOC "Qt5's xmlpatterns")
if(Qt5Core_FOUND AND Qt5Help_FOUND AND BTVOL_XMLPATTERNS)
  btvol_pv_test(paraview_help
    COMMAND ${_pv_run} --no-x ${_pv_check} help "${CMAKE_BINARY_DIR}/paraview/BTVol/paraview_help"
      "${PROJECT_SOURCE_DIR}/paraview/BTVol/BTVol.xml")
  btvol_pv_test(paraview_gui SETUP pv_gui REQUIRES pv_install
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/paraview-gui.sh" "${_pv_installed}" "${_pv_out}/gui")
  btvol_pv_test(paraview_gui_check REQUIRES pv_gui
    COMMAND ${_pv_run} --no-x ${_pv_check} gui "${_pv_out}/gui/gui.json"
      "${_pv_out}/gui/paraview-gui.png" "${_pv_out}/gui/paraview-help.png")
else()
  add_test(NAME paraview_help COMMAND ${CMAKE_COMMAND} -E echo
    "SKIPPED: the plugin has no help pages without Qt5's dev files (qtbase5-dev qttools5-dev qtxmlpatterns5-dev-tools)")
  set_tests_properties(paraview_help PROPERTIES LABELS "paraview" SKIP_REGULAR_EXPRESSION "SKIPPED:")
endif()
