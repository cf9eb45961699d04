cmake_minimum_required(VERSION 3.25)
project(tetwear LANGUAGES CXX)

# One build for the C++ libraries, their GoogleTest suites and the Python extension.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(TETWEAR_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TETWEAR_NATIVE "Tune for this CPU (-march=native)" ON)
option(TETWEAR_PYTHON "Build the nanobind extension" ON)

# Link-time optimisation lets the contact laws inline into the force loops across files.
include(CheckIPOSupported)
check_ipo_supported(RESULT TETWEAR_IPO OUTPUT _ipo_msg LANGUAGES CXX)
if(TETWEAR_IPO AND CMAKE_BUILD_TYPE STREQUAL "Release")
  set(CMAKE_INTERPROCEDURAL_OPTIMIZATION ON)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(CGAL REQUIRED)

add_library(tetwear_options INTERFACE)
target_compile_options(tetwear_options INTERFACE -Wall -Wextra -Wno-unused-parameter
  $<$<CONFIG:Release>:-O3>)
if(TETWEAR_NATIVE)
  target_compile_options(tetwear_options INTERFACE -march=native)
endif()
# Bitwise repeatability needs the same floating-point operations in every build: no fast-math,
# no contraction into FMA that depends on inlining decisions.
target_compile_options(tetwear_options INTERFACE -ffp-contract=off)
# sqrt never sets errno (no code reads it), so loops over lanes can use the vector square root;
# the root itself is IEEE-exact either way.
target_compile_options(tetwear_options INTERFACE -fno-math-errno)

add_subdirectory(core)
add_subdirectory(tetwall)

if(TETWEAR_PYTHON)
  add_subdirectory(python)
endif()

if(TETWEAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
