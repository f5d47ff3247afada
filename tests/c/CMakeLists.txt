# The C API from strict C99, and the header-only C++ wrapper.
add_executable(btvol_api_test api_test.c)
set_target_properties(btvol_api_test PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(btvol_api_test PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)
target_link_libraries(btvol_api_test PRIVATE btvol::btvol m)
add_test(NAME c_api COMMAND btvol_api_test)
set_tests_properties(c_api PROPERTIES LABELS "c")

add_executable(btvol_wrapper_test wrapper_test.cpp)
set_target_properties(btvol_wrapper_test PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
target_compile_options(btvol_wrapper_test PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(btvol_wrapper_test PRIVATE btvol::btvol)
add_test(NAME cpp_wrapper COMMAND btvol_wrapper_test)
set_tests_properties(cpp_wrapper PROPERTIES LABELS "c;cpp")
