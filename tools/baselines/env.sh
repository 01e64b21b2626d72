# shellcheck shell=bash
# Sourced by the scripts in tools/baselines: Debian's ROS 1 lives in /usr, and its Python modules (catkin_pkg,
# rospy, rosbag, ...) only in Debian's /usr/bin/python3, so put /usr/bin first (a pyenv or venv python3 earlier on
# PATH cannot import them).
export PATH=/usr/bin:/bin:$PATH
export KF_EXT=${KF_EXT:-/work/ext}
export ROS_HOME=${ROS_HOME:-$KF_EXT/ros_home}
export ROS_LOG_DIR=${ROS_LOG_DIR:-$ROS_HOME/log}
