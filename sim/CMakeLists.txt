# sim: sensors (Embree 3), vehicle (MuJoCo), scenario files, dataset writer
file(GLOB KF_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(kf_sim STATIC ${KF_SIM_SOURCES})
target_include_directories(kf_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(kf_sim SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(kf_sim PUBLIC kf_scenes kf_io embree mujoco::mujoco yaml-cpp nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::XXHASH ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES})
target_compile_definitions(kf_sim PRIVATE KF_VERSION="${PROJECT_VERSION}")
kf_warnings(kf_sim)
