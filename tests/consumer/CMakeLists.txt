# A project outside btvol's tree that uses an installed btvol, as a user's would:
#   cmake -S tests/consumer -B b -DCMAKE_PREFIX_PATH=<prefix> && cmake --build b
# ctest runs it through run.cmake (install into a fresh prefix, then this, then pkg-config).
cmake_minimum_required(VERSION 3.18)
project(btvol_consumer LANGUAGES C CXX)

find_package(btvol 0.1 REQUIRED CONFIG)
message(STATUS "btvol ${btvol_VERSION} from ${btvol_DIR}")

add_executable(consumer_c consumer.c)
target_link_libraries(consumer_c PRIVATE btvol::btvol m)
set_target_properties(consumer_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_executable(consumer_cpp consumer.cpp)
target_link_libraries(consumer_cpp PRIVATE btvol::btvol)
set_target_properties(consumer_cpp PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)

add_executable(consumer_static consumer.c)
target_link_libraries(consumer_static PRIVATE btvol::btvol_static m)
set_target_properties(consumer_static PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
