# core: algorithms and geometry types; depends on Eigen (plus header-only Random123) and PCL's surface module
# (qhull hulls in submap_policies.cpp only, kept private)
file(GLOB KF_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# the learned descriptor's network needs libtorch (Debian: libtorch-dev ships TorchConfig.cmake); without it the
# build works with the default descriptor and "learned" is an error that says so. The torch headers are heavy:
# only learned_descriptor_torch.cpp includes them, behind the plain learned_descriptor.hpp
find_package(Torch QUIET)
option(KF_WITH_TORCH "Build the learned descriptor with libtorch (found: ${Torch_FOUND})" ${Torch_FOUND})
if(NOT KF_WITH_TORCH)
  list(FILTER KF_CORE_SOURCES EXCLUDE REGEX "/learned_descriptor_torch\\.cpp$")
endif()
add_library(kf_core STATIC ${KF_CORE_SOURCES})
# the shipped weights, found from any working directory
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/learned_descriptor.cpp PROPERTIES COMPILE_DEFINITIONS
  "KF_LEARNED_WEIGHTS=\"${CMAKE_CURRENT_SOURCE_DIR}/models/learned_descriptor.pt\"")
if(KF_WITH_TORCH)
  if(NOT Torch_FOUND)
    message(FATAL_ERROR "KF_WITH_TORCH=ON but libtorch was not found (apt-get install libtorch-dev)")
  endif()
  target_compile_definitions(kf_core PRIVATE KF_WITH_TORCH)
  target_link_libraries(kf_core PRIVATE torch)
endif()
message(STATUS "kfsim: learned descriptor (libtorch) ${KF_WITH_TORCH}")
target_include_directories(kf_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${RANDOM123_INCLUDE_DIR})
# oneTBB: the persistent worker threads of the block driver (parallel_blocks.hpp); Embree links it too
find_package(TBB REQUIRED)
target_link_libraries(kf_core PUBLIC Eigen3::Eigen Threads::Threads)
target_link_libraries(kf_core PRIVATE TBB::tbb)
kf_warnings(kf_core)
# the library files only: PCL's imported targets would drag VTK and Qt into every core test
target_include_directories(kf_core SYSTEM PRIVATE ${PCL_SURFACE_INCLUDE_DIR})
target_link_libraries(kf_core PRIVATE ${PCL_SURFACE_LIBRARY} ${PCL_SEARCH_LIBRARY} ${PCL_KDTREE_LIBRARY}
                                      ${PCL_COMMON_LIBRARY})
