# io: reading and writing datasets without the simulator: staged output (output.hpp), folders of PCD scans, TUM
# pose files, descriptors.bin. Depends on core (geometry types) and PCL's io module (reading PCDs, any encoding);
# links neither Embree nor MuJoCo, so summarizing or replaying recorded data does not pull in the simulator.
file(GLOB KF_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(kf_io STATIC ${KF_IO_SOURCES})
target_include_directories(kf_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(kf_io SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(kf_io PUBLIC kf_core PRIVATE ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES})
kf_warnings(kf_io)
