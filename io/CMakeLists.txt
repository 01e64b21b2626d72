# io: reading and writing datasets, configs and results without the simulator: config YAML/JSON over fields()
# (config_io.hpp), a run's metrics.json as types (run_metrics.hpp), staged output (output.hpp), folders of PCD
# scans, TUM pose files, descriptors.bin, ROS 1 bags (bag.hpp). Depends on core (geometry types) and PCL's io module (reading
# PCDs, any encoding); links neither Embree nor MuJoCo, so summarizing or replaying recorded data does not pull in
# the simulator. ROS 2 bags (FILE.mcap: mcap.hpp, src/bag_mcap.cpp) are written and read from the MCAP
# specification with Debian's libzstd (chunks) and zlib (CRC-32): always built, no ROS library needed.
file(GLOB KF_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER KF_IO_SOURCES EXCLUDE REGEX "/bag(_unavailable)?\\.cpp$")

# ROS 1 bags, optional: Debian's librosbag-dev (rosbag_storage) and the message headers (libsensor-msgs-dev,
# libgeometry-msgs-dev, libnav-msgs-dev, libtf2-msgs-dev, libstd-msgs-dev). Found by path, not pkg-config: Debian's
# rosbag_storage.pc requires a pluginlib.pc that is not shipped. Without them kfsim builds and --bag says so.
option(KF_WITH_ROSBAG "Read and write ROS 1 bags (needs librosbag-dev and the ROS message headers)" ON)
set(KF_ROSBAG_FOUND OFF)
if(KF_WITH_ROSBAG)
  find_path(KF_ROSBAG_INCLUDE_DIR rosbag/bag.h)
  find_path(KF_ROS_MSGS_INCLUDE_DIR sensor_msgs/PointCloud2.h)
  find_path(KF_ROS_NAV_INCLUDE_DIR nav_msgs/Odometry.h)
  find_path(KF_ROS_TF2_INCLUDE_DIR tf2_msgs/TFMessage.h)
  # rosbag/bag.h includes pluginlib (ROS 2 layout on Debian: /usr/include/<pkg>/<pkg>/...)
  find_path(KF_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
  find_path(KF_CLASS_LOADER_INCLUDE_DIR class_loader/class_loader.hpp PATH_SUFFIXES class_loader)
  find_path(KF_RCPPUTILS_INCLUDE_DIR rcpputils/shared_library.hpp PATH_SUFFIXES rcpputils)
  find_path(KF_RCUTILS_INCLUDE_DIR rcutils/types.h PATH_SUFFIXES rcutils)
  find_path(KF_AMENT_INDEX_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp PATH_SUFFIXES ament_index_cpp)
  find_library(KF_ROSBAG_STORAGE_LIB rosbag_storage)
  find_library(KF_ROSCPP_SERIALIZATION_LIB roscpp_serialization)
  find_library(KF_ROSTIME_LIB rostime)
  find_library(KF_CPP_COMMON_LIB cpp_common)
  find_library(KF_CONSOLE_BRIDGE_LIB console_bridge)
  set(kf_rosbag_parts KF_ROSBAG_INCLUDE_DIR KF_ROS_MSGS_INCLUDE_DIR KF_ROS_NAV_INCLUDE_DIR KF_ROS_TF2_INCLUDE_DIR
      KF_PLUGINLIB_INCLUDE_DIR KF_CLASS_LOADER_INCLUDE_DIR KF_RCPPUTILS_INCLUDE_DIR KF_RCUTILS_INCLUDE_DIR
      KF_AMENT_INDEX_INCLUDE_DIR KF_ROSBAG_STORAGE_LIB KF_ROSCPP_SERIALIZATION_LIB KF_ROSTIME_LIB KF_CPP_COMMON_LIB KF_CONSOLE_BRIDGE_LIB)
  set(KF_ROSBAG_FOUND ON)
  foreach(part ${kf_rosbag_parts})
    if(NOT ${part})
      message(STATUS "kfsim: ROS bags off: ${part} not found (install librosbag-dev and the message headers)")
      set(KF_ROSBAG_FOUND OFF)
    endif()
  endforeach()
endif()
if(KF_ROSBAG_FOUND)
  message(STATUS "kfsim: ROS bags on (rosbag_storage: ${KF_ROSBAG_STORAGE_LIB})")
  # the ROS 1 message headers use std::allocator<void>::rebind (gone in C++20): this one file is C++17
  add_library(kf_io_bag OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/src/bag.cpp)
  set_target_properties(kf_io_bag PROPERTIES CXX_STANDARD 17)
  target_include_directories(kf_io_bag PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/core/include)
  target_include_directories(kf_io_bag SYSTEM PRIVATE ${KF_ROSBAG_INCLUDE_DIR} ${KF_ROS_MSGS_INCLUDE_DIR}
                             ${KF_PLUGINLIB_INCLUDE_DIR} ${KF_CLASS_LOADER_INCLUDE_DIR} ${KF_RCPPUTILS_INCLUDE_DIR}
                             ${KF_RCUTILS_INCLUDE_DIR} ${KF_AMENT_INDEX_INCLUDE_DIR})
  target_link_libraries(kf_io_bag PRIVATE Eigen3::Eigen)
  kf_warnings(kf_io_bag)
else()
  list(APPEND KF_IO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/bag_unavailable.cpp)
endif()

find_path(KF_ZSTD_INCLUDE_DIR zstd.h REQUIRED)
find_library(KF_ZSTD_LIB zstd REQUIRED)
find_package(ZLIB REQUIRED)

add_library(kf_io STATIC ${KF_IO_SOURCES})
target_include_directories(kf_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(kf_io SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(kf_io PUBLIC kf_core yaml-cpp nlohmann_json::nlohmann_json PRIVATE ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES}
                      ${KF_ZSTD_LIB} ZLIB::ZLIB)
target_include_directories(kf_io SYSTEM PRIVATE ${KF_ZSTD_INCLUDE_DIR})
if(KF_ROSBAG_FOUND)
  target_sources(kf_io PRIVATE $<TARGET_OBJECTS:kf_io_bag>)
  target_link_libraries(kf_io PRIVATE ${KF_ROSBAG_STORAGE_LIB} ${KF_ROSCPP_SERIALIZATION_LIB} ${KF_ROSTIME_LIB}
                        ${KF_CPP_COMMON_LIB} ${KF_CONSOLE_BRIDGE_LIB})
endif()
kf_warnings(kf_io)
