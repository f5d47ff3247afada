# btvol_demo: vtkMarchingCubes / vtkFlyingEdges3D next to btvol on the same volume, and
# the ctest tests that run it (image check, readers, surface deviation).
set(BTVOL_DEMO_VTK_MODULES
  VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::CommonMisc VTK::FiltersCore
  VTK::IOImage VTK::IOLegacy VTK::IOXML VTK::ImagingCore
  VTK::RenderingCore VTK::RenderingOpenGL2 VTK::RenderingFreeType VTK::RenderingAnnotation
  VTK::InteractionStyle)

add_executable(btvol_demo btvol_demo.cxx fields.h deviation.h layout.h)
target_compile_features(btvol_demo PRIVATE cxx_std_17)
target_compile_options(btvol_demo PRIVATE -Wall -Wextra)
target_link_libraries(btvol_demo PRIVATE vtkBTIsosurface btvol::btvol ${BTVOL_DEMO_VTK_MODULES})
vtk_module_autoinit(TARGETS btvol_demo MODULES ${BTVOL_DEMO_VTK_MODULES})

add_executable(btvol_deviation_test deviation_test.cxx fields.h deviation.h)
target_compile_features(btvol_deviation_test PRIVATE cxx_std_17)
target_compile_options(btvol_deviation_test PRIVATE -Wall -Wextra)
target_link_libraries(btvol_deviation_test PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore)
vtk_module_autoinit(TARGETS btvol_deviation_test MODULES VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore)

add_executable(btvol_png_check png_check.cxx layout.h)
target_compile_features(btvol_png_check PRIVATE cxx_std_17)
target_link_libraries(btvol_png_check PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::IOImage)

# Rendering needs X: with-xvfb.sh uses $DISPLAY when set, else starts a private Xvfb.
set(WITH_X bash "${PROJECT_SOURCE_DIR}/scripts/with-xvfb.sh")
set(OUT "${CMAKE_CURRENT_BINARY_DIR}")

# The embedded default, rendered side by side, coloured by each surface's distance to
# the truth; then both halves must show the surface, the colour bar and both insets.
# --check against the bucky's true field (btv_synthetic_field): BT's mean distance at
# most 0.05 of MC's (measured 0.030, times 1.3 rounded up to 0.05), max below MC's.
add_test(NAME demo_default
  COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> --output "${OUT}/demo_default.png" --check
    --check-mean-ratio 0.05)
set_tests_properties(demo_default PROPERTIES LABELS "demo" FIXTURES_SETUP demo_png TIMEOUT 300)
add_test(NAME demo_png_halves COMMAND btvol_png_check "${OUT}/demo_default.png" --colorbar --inset)
set_tests_properties(demo_png_halves PROPERTIES LABELS "demo" FIXTURES_REQUIRED demo_png)
# The same with a perspective camera (vtkCamera view angle = btv_camera fov).
add_test(NAME demo_perspective
  COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> --field torus --perspective --view -1,-0.3,-0.9
    --samples 1000 --output "${OUT}/demo_perspective.png")
set_tests_properties(demo_perspective PROPERTIES LABELS "demo" FIXTURES_SETUP demo_png_persp TIMEOUT 300)
add_test(NAME demo_perspective_png_halves COMMAND btvol_png_check "${OUT}/demo_perspective.png" --colorbar
  --inset)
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
# The checker itself: the GPU image is in one colour, without a colour bar or insets.
add_test(NAME demo_png_check_finds_no_colorbar COMMAND btvol_png_check "${OUT}/demo_gpu.png" --colorbar)
add_test(NAME demo_png_check_finds_no_inset COMMAND btvol_png_check "${OUT}/demo_gpu.png" --inset)
set_tests_properties(demo_png_check_finds_no_colorbar demo_png_check_finds_no_inset PROPERTIES
  LABELS "demo;gpu" FIXTURES_REQUIRED demo_png_gpu WILL_FAIL TRUE)

# A real volume (the CT head, where installed): no truth is known, so the colours show
# the distance between the two surfaces; the bar and insets are there too.
set(BTVOL_CT "/usr/share/doc/invesalius-examples/examples/Cranium.inv3")
if(EXISTS "${BTVOL_CT}")
  add_test(NAME demo_ct_head
    COMMAND ${WITH_X} $<TARGET_FILE:btvol_demo> "${BTVOL_CT}" --iso 300 --output "${OUT}/demo_ct_head.png")
  set_tests_properties(demo_ct_head PROPERTIES LABELS "demo" FIXTURES_SETUP demo_png_ct TIMEOUT 300)
  add_test(NAME demo_ct_head_png COMMAND btvol_png_check "${OUT}/demo_ct_head.png" --colorbar --inset)
  set_tests_properties(demo_ct_head_png PROPERTIES LABELS "demo" FIXTURES_REQUIRED demo_png_ct)
endif()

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

# A DICOM series (RLE Lossless, written by pydicom: tests/data/make-dicom-series.py) read
# through btv_volume_read from its directory: the bone ball at 500 HU on both sides.
find_program(BTVOL_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(BTVOL_PYTHON3)
  set(_dicom_dir "${CMAKE_BINARY_DIR}/dicom-series")
  add_test(NAME demo_dicom_series COMMAND ${CMAKE_COMMAND} -E env bash -c
    "rm -rf '${_dicom_dir}' && mkdir -p '${_dicom_dir}' && '${BTVOL_PYTHON3}' '${PROJECT_SOURCE_DIR}/tests/data/make-dicom-series.py' '${_dicom_dir}' --rle")
  set_tests_properties(demo_dicom_series PROPERTIES LABELS "demo;readers" FIXTURES_SETUP dicom)
  add_test(NAME demo_read_dicom_btvol COMMAND btvol_demo "${_dicom_dir}" --iso 500 --no-render)
  set_tests_properties(demo_read_dicom_btvol PROPERTIES LABELS "demo;readers" FIXTURES_REQUIRED dicom
    PASS_REGULAR_EXPRESSION "24x20x9" FAIL_REGULAR_EXPRESSION "BT 0 \\(|MC 0 triangles|ERR\\|")
endif()

# The closest-point distance of deviation.h against closed-form distances (to 1e-6 voxel).
add_test(NAME deviation_distance_closed_form COMMAND btvol_deviation_test)
set_tests_properties(deviation_distance_closed_form PROPERTIES LABELS "deviation" TIMEOUT 300)

# Surface deviation against the analytic isosurface: true closest-point distances at
# 20000 points uniform by area on each surface (deviation.h; BT: btv_mesh_sample_surface).
# --check fails unless BT's mean is at most R times MC's, its max below MC's, and the
# means seeded from meshes of 3 and 4 subdivisions agree within 2% (they measured
# within 1.3%, and identical for --subdivisions 1 and 3). Bounds: measured BT/MC mean
# (refinement 1, 2-core machine, 2026-12-20) times about 1.3, rounded up to 0.05; where
# that is below 0.25 (sphere, torus: measured at most 0.022), the design bound 0.25.
# Marschner-Lobb is also checked against the exact kernel reconstruction: BT's mean at
# most 1.15 of the kernel's own (measured 0.96-1.04), i.e. the BT construction adds
# little to what the kernel cannot reconstruct near Nyquist.
foreach(case
    "prefiltered-bspline;sphere;41;0.25" "prefiltered-bspline;sphere;64;0.25"
    "prefiltered-bspline;torus;41;0.25" "prefiltered-bspline;torus;64;0.25"
    "prefiltered-bspline;marschner-lobb;41;0.6" "prefiltered-bspline;marschner-lobb;64;0.2"
    "catmull-rom;sphere;41;0.25" "catmull-rom;sphere;64;0.25"
    "catmull-rom;torus;41;0.25" "catmull-rom;torus;64;0.25"
    "catmull-rom;marschner-lobb;41;0.95" "catmull-rom;marschner-lobb;64;0.65")
  list(GET case 0 kernel)
  list(GET case 1 field)
  list(GET case 2 n)
  list(GET case 3 ratio)
  set(exact "")
  if(field STREQUAL "marschner-lobb")
    set(exact --check-exact-ratio 1.15)
  endif()
  add_test(NAME deviation_${kernel}_${field}_${n}
    COMMAND btvol_demo --field ${field} --n ${n} --kernel ${kernel} --no-render --check
      --check-mean-ratio ${ratio} ${exact})
  set_tests_properties(deviation_${kernel}_${field}_${n} PROPERTIES LABELS "deviation" TIMEOUT 600)
endforeach()
