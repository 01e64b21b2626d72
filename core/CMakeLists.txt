# core: algorithms and geometry types; depends on Eigen (plus header-only Random123) and PCL's surface module
# (qhull hulls in keyframes.cpp only, kept private)
file(GLOB KF_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(kf_core STATIC ${KF_CORE_SOURCES})
target_include_directories(kf_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${RANDOM123_INCLUDE_DIR})
target_link_libraries(kf_core PUBLIC Eigen3::Eigen Threads::Threads)
kf_warnings(kf_core)
# the library files only: PCL's imported targets would drag VTK and Qt into every core test
target_include_directories(kf_core SYSTEM PRIVATE ${PCL_SURFACE_INCLUDE_DIR})
target_link_libraries(kf_core PRIVATE ${PCL_SURFACE_LIBRARY} ${PCL_SEARCH_LIBRARY} ${PCL_KDTREE_LIBRARY}
                                      ${PCL_COMMON_LIBRARY})
