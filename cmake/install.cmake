# `cmake --install build --prefix P` puts btvol into P as a C/C++ package:
#   lib/libbtvol.so.0.1.0, libbtvol.so.0 -> it (the SONAME), libbtvol.so -> libbtvol.so.0,
#   lib/libbtvol.a, include/btvol.h and btvol.hpp,
#   lib/cmake/btvol/btvolConfig.cmake + btvolConfigVersion.cmake (find_package(btvol):
#     btvol::btvol, the shared library, and btvol::btvol_static),
#   lib/pkgconfig/btvol.pc (pkg-config --cflags --libs btvol; the static library needs
#     -l:libbtvol.a, or -Wl,-Bstatic -lbtvol -Wl,-Bdynamic, and pkg-config --static's
#     Libs.private).
# Paths in both files are relative to where they are installed, so the prefix can move.
# The shared library has no RUNPATH (it needs only the C runtime), so nothing installed
# points into the build tree. Included by the root CMakeLists.txt after the staging above.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(BTVOL_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/btvol" CACHE STRING
  "Where btvolConfig.cmake is installed, relative to the prefix")

# The staged files, symlinks copied as symlinks.
install(FILES
    "${BTVOL_LIB_DIR}/${BTVOL_SO_REAL}" "${BTVOL_LIB_DIR}/${BTVOL_SO_NAME}" "${BTVOL_LIBRARY}"
    "${BTVOL_STATIC_LIBRARY}"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT btvol)
install(FILES "${PROJECT_SOURCE_DIR}/include/btvol.h" "${PROJECT_SOURCE_DIR}/include/btvol.hpp"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}" COMPONENT btvol)

configure_package_config_file("${PROJECT_SOURCE_DIR}/cmake/btvolConfig.cmake.in"
  "${CMAKE_BINARY_DIR}/cmake/btvolConfig.cmake"
  INSTALL_DESTINATION "${BTVOL_INSTALL_CMAKEDIR}"
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR)
# 0.x: a new minor version may change the ABI (the SONAME stays libbtvol.so.0 until 1.0,
# the C structs carry no padding for growth), so only the same minor version is accepted.
write_basic_package_version_file("${CMAKE_BINARY_DIR}/cmake/btvolConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_BINARY_DIR}/cmake/btvolConfig.cmake"
              "${CMAKE_BINARY_DIR}/cmake/btvolConfigVersion.cmake"
  DESTINATION "${BTVOL_INSTALL_CMAKEDIR}" COMPONENT btvol)

# pkg-config: prefix from the .pc file's own folder (${pcfiledir}), as relocatable as
# the CMake package.
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}" OR IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  message(FATAL_ERROR "btvol: CMAKE_INSTALL_LIBDIR and CMAKE_INSTALL_INCLUDEDIR must be "
    "relative to the prefix (the package is relocatable), got ${CMAKE_INSTALL_LIBDIR} and "
    "${CMAKE_INSTALL_INCLUDEDIR}")
endif()
file(RELATIVE_PATH BTVOL_PC_TO_PREFIX "/p/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/p")
string(REGEX REPLACE "/$" "" BTVOL_PC_TO_PREFIX "${BTVOL_PC_TO_PREFIX}")
list(TRANSFORM BTVOL_STATIC_LINK_LIBS PREPEND "-l" OUTPUT_VARIABLE _btvol_static_flags)
string(JOIN " " BTVOL_PC_LIBS_PRIVATE ${_btvol_static_flags})
configure_file("${PROJECT_SOURCE_DIR}/cmake/btvol.pc.in" "${CMAKE_BINARY_DIR}/cmake/btvol.pc" @ONLY)
install(FILES "${CMAKE_BINARY_DIR}/cmake/btvol.pc"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig" COMPONENT btvol)
