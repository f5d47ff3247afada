# btvol_demo: vtkMarchingCubes / vtkFlyingEdges3D next to btvol on the same volume, and
# the ctest tests that run it (image check, readers, surface deviation).
set(BTVOL_DEMO_VTK_MODULES
  VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::CommonMisc VTK::FiltersCore
  VTK::IOImage VTK::IOLegacy VTK::IOXML VTK::ImagingCore
  VTK::RenderingCore VTK::RenderingOpenGL2 VTK::RenderingFreeType VTK::InteractionStyle)

add_executable(btvol_demo btvol_demo.cxx fields.h)
target_compile_features(btvol_demo PRIVATE cxx_std_17)
target_compile_options(btvol_demo PRIVATE -Wall -Wextra)
target_link_libraries(btvol_demo PRIVATE vtkBTIsosurface btvol::btvol ${BTVOL_DEMO_VTK_MODULES})
vtk_module_autoinit(TARGETS btvol_demo MODULES ${BTVOL_DEMO_VTK_MODULES})

add_executable(btvol_png_check png_check.cxx)
target_compile_features(btvol_png_check PRIVATE cxx_std_17)
target_link_libraries(btvol_png_check PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::IOImage)

# Rendering needs X: with-xvfb.sh uses $DISPLAY when set, else starts a private Xvfb.
set(WITH_X bash "${PROJECT_SOURCE_DIR}/scripts/with-xvfb.sh")
set(OUT "${CMAKE_CURRENT_BINARY_DIR}")

# The embedded default, rendered side by side; then both halves must show the surface.
add_test(NAME demo_default
  COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> --output "${OUT}/demo_default.png")
set_tests_properties(demo_default PROPERTIES LABELS "demo" FIXTURES_SETUP demo_png TIMEOUT 300)
add_test(NAME demo_png_halves COMMAND btvol_png_check "${OUT}/demo_default.png")
set_tests_properties(demo_png_halves PROPERTIES LABELS "demo" FIXTURES_REQUIRED demo_png)
# The same with a perspective camera (vtkCamera view angle = btv_camera fov).
add_test(NAME demo_perspective
  COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> --field torus --perspective --view -1,-0.3,-0.9
    --samples 1000 --output "${OUT}/demo_perspective.png")
set_tests_properties(demo_perspective PROPERTIES LABELS "demo" FIXTURES_SETUP demo_png_persp TIMEOUT 300)
add_test(NAME demo_perspective_png_halves COMMAND btvol_png_check "${OUT}/demo_perspective.png")
set_tests_properties(demo_perspective_png_halves PROPERTIES LABELS "demo"
  FIXTURES_REQUIRED demo_png_persp)
# The BT half on the GPU (lavapipe in CI, where BTVOL_REQUIRE_GPU=1 makes a missing
# adapter an error): --check also requires the GPU image within the CPU parity bound.
add_test(NAME demo_gpu
  COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> --field sphere --gpu --check --size 400x300
    --samples 1000 --output "${OUT}/demo_gpu.png")
set_tests_properties(demo_gpu PROPERTIES LABELS "demo;gpu" FIXTURES_SETUP demo_png_gpu TIMEOUT 300)
add_test(NAME demo_gpu_png_halves COMMAND btvol_png_check "${OUT}/demo_gpu.png")
set_tests_properties(demo_gpu_png_halves PROPERTIES LABELS "demo;gpu" FIXTURES_REQUIRED demo_png_gpu)

# Every reader: write a small torus in each format, read it back and check the surfaces
# against the analytic torus (a wrong spacing or origin fails --check).
add_test(NAME demo_write_volumes
  COMMAND ${CMAKE_COMMAND} -E chdir "${OUT}" sh -c
    "for f in vti mhd mha nii nii.gz vtk nrrd; do $<TARGET_FILE:btvol_demo> --field torus --n 24 --no-render --samples 100 --save-volume torus24.$f || exit 1; done && $<TARGET_FILE:btvol_demo> --field torus --n 24 --no-render --samples 100 --save-volume torus24-f32.raw")
set_tests_properties(demo_write_volumes PROPERTIES LABELS "demo;readers" FIXTURES_SETUP volumes)
foreach(ext vti mhd mha nii nii.gz vtk nrrd)
  add_test(NAME demo_read_${ext}
    COMMAND btvol_demo "${OUT}/torus24.${ext}" --field torus --no-render --check)
  set_tests_properties(demo_read_${ext} PROPERTIES LABELS "demo;readers" FIXTURES_REQUIRED volumes)
endforeach()
add_test(NAME demo_read_raw
  COMMAND btvol_demo "${OUT}/torus24-f32.raw" --dims 24,24,24 --type f32 --spacing 0.0869565217391,0.0869565217391,0.0869565217391
    --origin -1,-1,-1 --field torus --no-render --check)
set_tests_properties(demo_read_raw PROPERTIES LABELS "demo;readers" FIXTURES_REQUIRED volumes)

# Formats VTK cannot read, through btv_volume_read: the water molecule (OpenDX, from
# dxsamples) and the CT head (InVesalius .inv3), both surfaces non-empty.
foreach(case "dx;/usr/share/dx/samples/data/watermolecule.dx;0.3"
             "inv3;/usr/share/doc/invesalius-examples/examples/Cranium.inv3;300")
  list(GET case 0 name)
  list(GET case 1 file)
  list(GET case 2 iso)
  if(EXISTS "${file}")
    add_test(NAME demo_read_${name}_btvol COMMAND btvol_demo "${file}" --iso ${iso} --no-render)
    set_tests_properties(demo_read_${name}_btvol PROPERTIES LABELS "demo;readers"
      FAIL_REGULAR_EXPRESSION "BT 0 triangles|MC 0 triangles")
  endif()
endforeach()

# Surface deviation against the analytic isosurface with the default kernel (prefiltered
# B-spline, refinement 1); --check fails unless BT's mean distance is at most 0.25 of
# MC's and its max distance is below MC's.
foreach(case "sphere;32" "torus;48" "marschner-lobb;64")
  list(GET case 0 field)
  list(GET case 1 n)
  add_test(NAME deviation_${field}_${n}
    COMMAND btvol_demo --field ${field} --n ${n} --no-render --check)
  set_tests_properties(deviation_${field}_${n} PROPERTIES LABELS "deviation" TIMEOUT 300)
endforeach()
# Marschner-Lobb at 41^3 is sampled just below Nyquist towards r = 1, where no cubic
# kernel reconstructs it: there BT/MC is measured at mean 0.42, max 0.71 (Catmull-Rom r1
# 0.75 / 0.99, r2 0.83 / 0.99; the inner region r < 0.4 alone gives 0.09; at 64^3 the
# default bound holds, 0.12 / 0.74). So this case has its own mean bound, 0.5: still
# half of MC's error, and a regression towards MC's fails it.
add_test(NAME deviation_marschner-lobb_41
  COMMAND btvol_demo --field marschner-lobb --n 41 --no-render --check --check-mean-ratio 0.5)
set_tests_properties(deviation_marschner-lobb_41 PROPERTIES LABELS "deviation" TIMEOUT 300)
