cmake_minimum_required(VERSION 3.25)
project(srd VERSION 0.1.0 LANGUAGES CXX)

# srd — Symmetry Robust Descriptor for non-rigid shape matching. GPL-3.0-or-later (see LICENSE):
# CHOLMOD's Supernodal module is GPL-2+, CGAL's shortest paths GPL-3+.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)

# The SHREC'07 data is read in place, never copied: tests and benchmarks skip when it is absent.
set(SRD_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder holding shrec07/")
option(SRD_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SRD_BUILD_BENCHMARKS "Build the Google Benchmark programs (not part of ctest)" ON)

add_compile_options(-Wall -Wextra)

# Sanitizer trees (.ci/sanitize, .ci/fuzz): everything, the project's code and its tests, built
# with -fsanitize=<list>; a report aborts the run (no recovery), so ctest fails on the first one.
set(SRD_SANITIZE "" CACHE STRING "Build with -fsanitize=<list>: address,undefined or thread (empty: none)")
# libFuzzer targets (tests/fuzz, clang only): the code gets libFuzzer's coverage instrumentation
# and ASan + UBSan; each target links -fsanitize=fuzzer.
option(SRD_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; .ci/fuzz)" OFF)
if(SRD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SRD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(NOT SRD_SANITIZE)
    set(SRD_SANITIZE "address,undefined" CACHE STRING "" FORCE)
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(SRD_SANITIZE)
  add_compile_options(-fsanitize=${SRD_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${SRD_SANITIZE})
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
# The service (docs/design.md §6): gRPC callback API over an embedded RocksDB.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(RocksDB CONFIG REQUIRED)

# The executables' allocator (core, a library, leaves that to its users): glibc's malloc gives
# large freed blocks back to the kernel and every fresh page then costs a fault, and faults of
# two threads serialise on the address space. gperftools' tcmalloc keeps them: measured in
# server_bench, features of a 3.6k-vertex shape 3x faster, and ingest 1 -> 2 workers 1.86x
# instead of 1.56x (README.md, the service).
option(SRD_USE_TCMALLOC "Link the executables with gperftools' tcmalloc_minimal" ON)
if(SRD_USE_TCMALLOC AND SRD_SANITIZE)
  message(FATAL_ERROR "SRD_SANITIZE=${SRD_SANITIZE} replaces the allocator: -DSRD_USE_TCMALLOC=OFF")
endif()
add_library(srd_allocator INTERFACE)
if(SRD_USE_TCMALLOC)
  find_library(TCMALLOC_MINIMAL_LIBRARY NAMES tcmalloc_minimal REQUIRED)
  target_link_libraries(srd_allocator INTERFACE ${TCMALLOC_MINIMAL_LIBRARY})
endif()

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
if(SRD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SRD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
