#!/bin/bash
# Builds DLIO and FAST-LIO2 from their own sources in a catkin workspace beside the project (never inside it),
# against Debian 12's ROS 1 packages (tools/baselines/install_ros1_deps.sh). Not run by .ci/run.
#
#   tools/baselines/build.sh [WORKSPACE]          # default WORKSPACE: $KF_EXT/catkin_ws, KF_EXT default /work/ext
#
# Sources (a git URL or a local clone / bare mirror for `git clone`), and the commits checked out:
#   DLIO_SRC     default https://github.com/vectr-ucla/direct_lidar_inertial_odometry.git   DLIO_REV     fc8d183
#   FASTLIO_SRC  default https://github.com/hku-mars/FAST_LIO.git                          FASTLIO_REV  7cc4175
#   IKDTREE_SRC  default https://github.com/hku-mars/ikd-Tree.git   (FAST_LIO's submodule include/ikd-Tree; the
#                commit FAST_LIO pins is checked out)
# Writes WORKSPACE/commits.txt (the commit of each source built) and WORKSPACE/build.log.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/env.sh"
WS=${1:-$KF_EXT/catkin_ws}
DLIO_SRC=${DLIO_SRC:-https://github.com/vectr-ucla/direct_lidar_inertial_odometry.git}
DLIO_REV=${DLIO_REV:-fc8d183f18cdcfb9bb4fc754c6d373cedc4cbd04}
FASTLIO_SRC=${FASTLIO_SRC:-https://github.com/hku-mars/FAST_LIO.git}
FASTLIO_REV=${FASTLIO_REV:-7cc4175de6f8ba2edf34bab02a42195b141027e9}
IKDTREE_SRC=${IKDTREE_SRC:-https://github.com/hku-mars/ikd-Tree.git}
JOBS=${JOBS:-2}

mkdir -p "$WS/src"
cd "$WS/src"
clone() { # clone SRC DIR REV: without doc/ (images only, not needed to build; a mirror may lack them)
  if [[ ! -d "$2/.git" ]]; then
    git clone -q --no-checkout "$1" "$2"
    git -C "$2" sparse-checkout set --no-cone '/*' '!/doc/'
  fi
  git -C "$2" checkout -q "$3"
}
clone "$DLIO_SRC" direct_lidar_inertial_odometry "$DLIO_REV"
clone "$FASTLIO_SRC" FAST_LIO "$FASTLIO_REV"
ikd_rev=$(git -C FAST_LIO ls-tree HEAD include/ikd-Tree | awk '{print $3}')
if [[ ! -f FAST_LIO/include/ikd-Tree/ikd_Tree.h ]]; then
  rm -rf FAST_LIO/include/ikd-Tree
  git clone -q --no-checkout "$IKDTREE_SRC" FAST_LIO/include/ikd-Tree
fi
git -C FAST_LIO/include/ikd-Tree checkout -q "$ikd_rev"

# livox_ros_driver: FAST_LIO depends on it only for two message types; a minimal package holding only them
# (definitions as in Livox-SDK/livox_ros_driver msg/CustomMsg.msg and msg/CustomPoint.msg).
mkdir -p livox_ros_driver/msg
cat > livox_ros_driver/msg/CustomPoint.msg <<'MSG'
# Livox costom pointcloud format.

uint32 offset_time      # offset time relative to the base time
float32 x               # X axis, unit:m
float32 y               # Y axis, unit:m
float32 z               # Z axis, unit:m
uint8 reflectivity      # reflectivity, 0~255
uint8 tag               # livox tag
uint8 line              # laser number in lidar
MSG
cat > livox_ros_driver/msg/CustomMsg.msg <<'MSG'
# Livox publish pointcloud msg format.

Header header             # ROS standard message header
uint64 timebase           # The time of first point
uint32 point_num          # Total number of pointclouds
uint8  lidar_id           # Lidar device id number
uint8[3]  rsvd            # Reserved use
CustomPoint[] points      # Pointcloud data
MSG
cat > livox_ros_driver/package.xml <<'XML'
<?xml version="1.0"?>
<package format="2">
  <name>livox_ros_driver</name>
  <version>0.0.0</version>
  <description>Only the CustomMsg and CustomPoint messages of Livox's livox_ros_driver (for FAST_LIO).</description>
  <maintainer email="nobody@example.com">kfsim tools/baselines</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>std_msgs</depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
</package>
XML
cat > livox_ros_driver/CMakeLists.txt <<'CM'
cmake_minimum_required(VERSION 3.10)
project(livox_ros_driver)
find_package(catkin REQUIRED COMPONENTS std_msgs message_generation)
add_message_files(FILES CustomPoint.msg CustomMsg.msg)
generate_messages(DEPENDENCIES std_msgs)
catkin_package(CATKIN_DEPENDS std_msgs message_runtime)
CM

# Patches for Debian 12's compilers and PCL (README.md, "Patches"), as edits rather than diff files, so that no
# line of the systems' sources is kept in this project; each is idempotent.
# 1: <sys/vtimes.h> is gone from glibc 2.36, and nothing uses it
sed -i '\|#include <sys/vtimes.h>|d' direct_lidar_inertial_odometry/include/dlio/dlio.h
# 2: PCL 1.13's Ptr is std::shared_ptr: every boost::make_shared (all of PCL clouds and indices) becomes std::
sed -i 's/boost::make_shared/std::make_shared/g' direct_lidar_inertial_odometry/src/dlio/odom.cc \
  direct_lidar_inertial_odometry/src/dlio/map.cc

{
  echo "direct_lidar_inertial_odometry $(git -C direct_lidar_inertial_odometry rev-parse HEAD) $DLIO_SRC"
  echo "FAST_LIO $(git -C FAST_LIO rev-parse HEAD) $FASTLIO_SRC"
  echo "ikd-Tree $(git -C FAST_LIO/include/ikd-Tree rev-parse HEAD) $IKDTREE_SRC"
  echo "patches: dlio 1 (no sys/vtimes.h), dlio 2 (std::make_shared); fast_lio none"
  echo "local changes (git status):"
  git -C direct_lidar_inertial_odometry status --short --untracked-files=no
  git -C FAST_LIO status --short --untracked-files=no
} > "$WS/commits.txt"

cd "$WS"
# Neither package makes its libraries depend on its generated message headers (save_pcd.h, Pose6D.h), so a
# parallel build can compile them first and fail: generate the messages first, then build everything.
args=(-DCMAKE_BUILD_TYPE=Release -DPYTHON_EXECUTABLE=/usr/bin/python3 -j"$JOBS")
{
  nice -n 10 catkin_make "${args[@]}" direct_lidar_inertial_odometry_generate_messages_cpp \
    fast_lio_generate_messages_cpp livox_ros_driver_generate_messages_cpp
  nice -n 10 catkin_make "${args[@]}"
} 2>&1 | tee "$WS/build.log"
echo "built: source $WS/devel/setup.bash"
