# scenes: procedural, seeded worlds; depends on core's geometry types only
file(GLOB KF_SCENES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(kf_scenes STATIC ${KF_SCENES_SOURCES})
target_include_directories(kf_scenes PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(kf_scenes PUBLIC kf_core)
kf_warnings(kf_scenes)
