# btvol: the Rust library built by cargo, exposed to C and C++ as btvol::btvol, with
# the C/C++ API tests (tests/c), the VTK filter (vtk/) and the VTK demo (cpp_demo/).
#
#   cmake -S . -B build -DCMAKE_BUILD_TYPE=Release && cmake --build build && ctest --test-dir build
#
# Options:
#   BTVOL_CARGO_TARGET_DIR  cargo's target dir (default: inside the build dir; point it at an
#                           existing one, e.g. $CARGO_TARGET_DIR, to reuse its release build)
#   BTVOL_WITH_VTK          build vtkBTIsosurface and the demo (default ON; skipped with a
#                           message when VTK 9 is not found, the C/C++ tests still run)
#   BTVOL_WITH_PARAVIEW     build the ParaView 5.11 plugin (paraview/) and its pvbatch/MPI
#                           tests (default ON; skipped with a message when ParaView is not found)
#   BTVOL_SANITIZE          build the C/C++ API tests with AddressSanitizer and
#                           UndefinedBehaviorSanitizer, label them `sanitize` (default OFF;
#                           the Rust library is built normally). Use with -DBTVOL_WITH_VTK=OFF:
#   cmake -S . -B build-asan -DBTVOL_SANITIZE=ON -DBTVOL_WITH_VTK=OFF && cmake --build build-asan
#   ctest --test-dir build-asan -L sanitize
cmake_minimum_required(VERSION 3.18)
project(btvol VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BTVOL_WITH_VTK "Build the VTK filter vtkBTIsosurface and the btvol_demo program" ON)
option(BTVOL_WITH_PARAVIEW "Build the ParaView plugin (paraview/) and its tests when ParaView is found" ON)
option(BTVOL_SANITIZE "Build the C/C++ API tests with ASan and UBSan (label sanitize)" OFF)
set(BTVOL_CARGO_TARGET_DIR "${CMAKE_BINARY_DIR}/cargo-target" CACHE PATH
  "CARGO_TARGET_DIR for building the Rust library (reuse an existing one to avoid a rebuild)")
set(BTVOL_CARGO_PROFILE "release" CACHE STRING
  "cargo profile of the Rust library: release, or test to reuse the dependencies `cargo test` built")
if(BTVOL_CARGO_PROFILE STREQUAL "release")
  set(_btvol_profile_dir release)
else()
  set(_btvol_profile_dir debug) # cargo puts the dev-derived profiles (dev, test) there
endif()

# ---- the Rust library ---------------------------------------------------------------
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)
set(BTVOL_CARGO_LIBRARY
  "${BTVOL_CARGO_TARGET_DIR}/${_btvol_profile_dir}/${CMAKE_SHARED_LIBRARY_PREFIX}btvol${CMAKE_SHARED_LIBRARY_SUFFIX}")
set(BTVOL_CARGO_STATIC_LIBRARY
  "${BTVOL_CARGO_TARGET_DIR}/${_btvol_profile_dir}/${CMAKE_STATIC_LIBRARY_PREFIX}btvol${CMAKE_STATIC_LIBRARY_SUFFIX}")
# The cdylib's SONAME is libbtvol.so.<major> (build.rs). cargo leaves one file,
# libbtvol.so; the build tree stages it under the names an installed C library has
# (libbtvol.so.0.1.0, libbtvol.so.0 -> it, libbtvol.so -> libbtvol.so.0) in btvol-lib/,
# so that programs linked here find it by its SONAME through their RUNPATH.
set(BTVOL_SOVERSION ${PROJECT_VERSION_MAJOR})
set(BTVOL_LIB_DIR "${CMAKE_BINARY_DIR}/btvol-lib")
set(BTVOL_SO_REAL "libbtvol.so.${PROJECT_VERSION}")
set(BTVOL_SO_NAME "libbtvol.so.${BTVOL_SOVERSION}")
set(BTVOL_LIBRARY "${BTVOL_LIB_DIR}/libbtvol.so")
set(BTVOL_STATIC_LIBRARY "${BTVOL_LIB_DIR}/libbtvol.a")
# What the static library needs from the system (rustc --print native-static-libs).
set(BTVOL_STATIC_LINK_LIBS gcc_s util rt pthread m dl c)
# cargo decides itself what is out of date, so it runs on every build (a no-op when current).
add_custom_target(btvol_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env "CARGO_TARGET_DIR=${BTVOL_CARGO_TARGET_DIR}"
          "${CARGO_EXECUTABLE}" build --profile ${BTVOL_CARGO_PROFILE} --lib
  COMMAND ${CMAKE_COMMAND} -E make_directory "${BTVOL_LIB_DIR}"
  COMMAND ${CMAKE_COMMAND} -E copy_if_different "${BTVOL_CARGO_LIBRARY}" "${BTVOL_LIB_DIR}/${BTVOL_SO_REAL}"
  COMMAND ${CMAKE_COMMAND} -E create_symlink "${BTVOL_SO_REAL}" "${BTVOL_LIB_DIR}/${BTVOL_SO_NAME}"
  COMMAND ${CMAKE_COMMAND} -E create_symlink "${BTVOL_SO_NAME}" "${BTVOL_LIBRARY}"
  COMMAND ${CMAKE_COMMAND} -E copy_if_different "${BTVOL_CARGO_STATIC_LIBRARY}" "${BTVOL_STATIC_LIBRARY}"
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  BYPRODUCTS "${BTVOL_LIB_DIR}/${BTVOL_SO_REAL}" "${BTVOL_LIB_DIR}/${BTVOL_SO_NAME}" "${BTVOL_LIBRARY}"
             "${BTVOL_STATIC_LIBRARY}"
  COMMENT "cargo build --profile ${BTVOL_CARGO_PROFILE} --lib (CARGO_TARGET_DIR=${BTVOL_CARGO_TARGET_DIR}), staged in btvol-lib/"
  USES_TERMINAL
  VERBATIM)

add_library(btvol::btvol SHARED IMPORTED GLOBAL)
set_target_properties(btvol::btvol PROPERTIES
  IMPORTED_LOCATION "${BTVOL_LIB_DIR}/${BTVOL_SO_REAL}"
  IMPORTED_SONAME "${BTVOL_SO_NAME}"
  INTERFACE_INCLUDE_DIRECTORIES "${CMAKE_CURRENT_SOURCE_DIR}/include")
add_dependencies(btvol::btvol btvol_cargo)

# ---- install: libraries, headers, btvolConfig.cmake, btvol.pc (cmake/install.cmake) ----
include(cmake/install.cmake)

# ---- tests, filter, demo -------------------------------------------------------------
enable_testing()
add_subdirectory(tests/c)

if(BTVOL_WITH_VTK)
  find_package(VTK 9 QUIET COMPONENTS
    CommonCore CommonDataModel CommonExecutionModel CommonMisc FiltersCore
    IOImage IOLegacy IOXML ImagingCore
    RenderingCore RenderingOpenGL2 RenderingFreeType InteractionStyle)
  if(VTK_FOUND)
    message(STATUS "btvol: VTK ${VTK_VERSION} found: building vtkBTIsosurface and btvol_demo")
    add_subdirectory(vtk)
    add_subdirectory(cpp_demo)
  else()
    message(WARNING "btvol: VTK 9 not found (Debian: apt-get install libvtk9-dev, or set VTK_DIR): "
      "building without vtkBTIsosurface and btvol_demo; the C and C++ API tests still run.")
  endif()
else()
  message(STATUS "btvol: BTVOL_WITH_VTK=OFF: building without vtkBTIsosurface and btvol_demo")
endif()

# ParaView: a project of its own (ParaView's VTK 9.2 and Debian's VTK 9.1 cannot share one).
if(BTVOL_WITH_PARAVIEW)
  include(paraview/btvol-paraview.cmake)
else()
  message(STATUS "btvol: BTVOL_WITH_PARAVIEW=OFF: building without the ParaView plugin")
endif()
