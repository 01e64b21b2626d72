cmake_minimum_required(VERSION 3.22)
project(kfsim VERSION 0.1.0 LANGUAGES C CXX)

# one project, one option per part; core/ must build without Embree, MuJoCo or OSMesa
option(KF_BUILD_SIM "Build scenes/, sim/ and the kfsim program (needs Embree 3 and MuJoCo)" ON)
option(KF_BUILD_TESTS "Build the GoogleTest suites under tests/" ON)
option(KF_BUILD_BENCH "Build the Google Benchmark binaries under bench/" ON)
option(KF_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer (preset 'asan')" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# the sanitizer build: every target, with frame pointers for readable stacks; any UBSan report aborts the test
# that caused it (-fno-sanitize-recover), and tests/sanitizer.supp lists the leaks that are not ours (OSMesa)
# Eigen switches to its own aligned allocator under ASan (Memory.h, __SANITIZE_ADDRESS__), while Debian's PCL was
# built with malloc's alignment: a cloud that PCL's library grows and our code frees would then be freed by the
# wrong allocator (ASan: bad free in handmade_aligned_free). glibc's and ASan's malloc both align to 16 bytes, so
# the sanitizer build keeps malloc's alignment, like the libraries it links.
if(KF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_link_options(-fsanitize=address,undefined)
endif()

# warnings as errors for our own code only, in one place; under the sanitizers GCC 12 reports false
# maybe-uninitialized warnings inside libtorch's and Eigen's headers (the instrumentation defeats its flow
# analysis), so that one warning stays a warning there and only there
function(kf_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                           -Wno-missing-field-initializers -Werror)
  if(KF_SANITIZE)
    target_compile_options(${target} PRIVATE -Wno-error=maybe-uninitialized)
  endif()
endfunction()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)
# PCL: core uses pcl_surface (qhull hulls for the DLIO submap baseline); sim/reports use common and io;
# bench/gicp_bench compares against pcl::GeneralizedIterativeClosestPoint (registration, kdtree)
find_package(PCL 1.13 REQUIRED COMPONENTS common search surface io registration kdtree)

find_package(yaml-cpp REQUIRED)  # config files, read by kf_io (yaml_document.hpp, config_io.hpp)
find_package(nlohmann_json 3 REQUIRED)  # config and metrics JSON, written by kf_io (config_io.hpp) and above
add_subdirectory(core)
add_subdirectory(io)  # kf_io: config, dataset and output I/O without Embree or MuJoCo
if(KF_BUILD_SIM)
  find_package(embree 3 REQUIRED)
  find_package(mujoco REQUIRED)
  find_package(CLI11 REQUIRED)
  add_subdirectory(scenes)
  add_subdirectory(sim)
  add_subdirectory(reports)
endif()

if(KF_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(KF_BUILD_BENCH AND KF_BUILD_SIM)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
