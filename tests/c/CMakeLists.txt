# The C API from strict C99, the header-only C++ wrapper, hostile input for every C
# function, one BT Volume shared by several threads, and calls cancelled from another
# thread.
#
# With -DBTVOL_SANITIZE=ON these programs are built with AddressSanitizer and
# UndefinedBehaviorSanitizer (the Rust library itself is built normally) and their
# tests carry the label `sanitize`: ctest -L sanitize.
set(BTVOL_STRICT_C -std=c99 -Wall -Wextra -Werror -pedantic)
set(BTVOL_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer -g)

# add_btvol_test(NAME TARGET SOURCE LANG LABELS USES_GPU [ARGS...])
function(add_btvol_test name target source lang labels uses_gpu)
  add_executable(${target} ${source})
  if(lang STREQUAL "C")
    set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_compile_options(${target} PRIVATE ${BTVOL_STRICT_C})
    target_link_libraries(${target} PRIVATE btvol::btvol m)
  else()
    set_target_properties(${target} PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
    target_compile_options(${target} PRIVATE -Wall -Wextra -Werror -pedantic)
    target_link_libraries(${target} PRIVATE btvol::btvol)
  endif()
  if(BTVOL_SANITIZE)
    target_compile_options(${target} PRIVATE ${BTVOL_SANITIZE_FLAGS})
    target_link_options(${target} PRIVATE ${BTVOL_SANITIZE_FLAGS})
    list(APPEND labels sanitize)
  endif()
  add_test(NAME ${name} COMMAND ${target} ${ARGN})
  set_tests_properties(${name} PROPERTIES LABELS "${labels}")
  if(BTVOL_SANITIZE)
    # Leaks are bugs: LeakSanitizer is on, with the GPU left out (BTVOL_TEST_NO_GPU),
    # because Mesa's lavapipe driver keeps allocations until exit. A second run
    # (<name>_gpu) covers the GPU calls with ASan and UBSan, leak checking off.
    set_tests_properties(${name} PROPERTIES ENVIRONMENT
      "BTVOL_TEST_NO_GPU=1;ASAN_OPTIONS=detect_leaks=1:halt_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  endif()
  if(BTVOL_SANITIZE AND uses_gpu)
    add_test(NAME ${name}_gpu COMMAND ${target} ${ARGN})
    set_tests_properties(${name}_gpu PROPERTIES LABELS "${labels};gpu" ENVIRONMENT
      "ASAN_OPTIONS=detect_leaks=0:halt_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  endif()
endfunction()

add_btvol_test(c_api btvol_api_test api_test.c C "c" OFF)
add_btvol_test(cpp_wrapper btvol_wrapper_test wrapper_test.cpp CXX "c;cpp" ON)
add_btvol_test(hostile btvol_hostile_test hostile_test.c C "c;hostile" ON
  "${PROJECT_SOURCE_DIR}/include/btvol.h")
add_btvol_test(threads btvol_thread_test thread_test.c C "c;threads" ON)
find_package(Threads REQUIRED)
target_link_libraries(btvol_thread_test PRIVATE Threads::Threads)
add_btvol_test(cancel btvol_cancel_test cancel_test.c C "c;threads" OFF)
target_link_libraries(btvol_cancel_test PRIVATE Threads::Threads)

# Allocation failure under an address-space limit (prlimit, util-linux): TOO_LARGE by
# estimate and from a failing allocator, never an abort. Not under ASan, whose shadow
# memory does not fit such a limit.
find_program(BTVOL_PRLIMIT prlimit)
if(BTVOL_PRLIMIT AND NOT BTVOL_SANITIZE)
  add_executable(btvol_alloc_test alloc_test.c)
  set_target_properties(btvol_alloc_test PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(btvol_alloc_test PRIVATE ${BTVOL_STRICT_C})
  target_link_libraries(btvol_alloc_test PRIVATE btvol::btvol)
  add_test(NAME alloc_limit COMMAND ${BTVOL_PRLIMIT} --as=2147483648 $<TARGET_FILE:btvol_alloc_test>)
  set_tests_properties(alloc_limit PROPERTIES LABELS "c;hostile" ENVIRONMENT "BTVOL_TEST_NO_GPU=1")
endif()

# The installed package (cmake --install): a consumer project with find_package(btvol)
# and with pkg-config, from a fresh, moved prefix (tests/consumer/run.cmake).
if(NOT BTVOL_SANITIZE)
  add_test(NAME install_consumer COMMAND ${CMAKE_COMMAND}
    "-DBUILD_DIR=${CMAKE_BINARY_DIR}" "-DSOURCE_DIR=${PROJECT_SOURCE_DIR}"
    "-DWORK=${CMAKE_BINARY_DIR}/install-test" "-DVERSION=${PROJECT_VERSION}"
    "-DCC=${CMAKE_C_COMPILER}" -P "${PROJECT_SOURCE_DIR}/tests/consumer/run.cmake")
  set_tests_properties(install_consumer PROPERTIES LABELS "c;install" TIMEOUT 600
    ENVIRONMENT "BTVOL_TEST_NO_GPU=1")
endif()
