#!/bin/bash
# Installs Debian 12's ROS 1 packages that DLIO and FAST-LIO2 need to build and run, and the Python
# packages that evo needs to run from source. Run as root (or with sudo). Not run by .ci/run.
set -euo pipefail
SUDO=""
[[ "$(id -u)" = 0 ]] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
# ROS 1 (Debian's "ros-*" packages; ROS Noetic-era sources, 1.15/1.16)
$SUDO apt-get install -y --no-install-recommends \
  catkin ros-base-dev ros-core-dev python3-roslaunch python3-rosmaster python3-rosparam python3-rosbag \
  python3-rosnode python3-rostopic \
  libpcl-ros-dev libpcl-conversions-dev libpcl-msgs-dev libpcl-dev libeigen3-dev \
  libtf-dev libtf-conversions-dev libtf2-ros-dev libtf2-eigen-dev libtf2-sensor-msgs-dev libtf2-geometry-msgs-dev \
  libsensor-msgs-dev libnav-msgs-dev libgeometry-msgs-dev libstd-msgs-dev libvisualization-msgs-dev \
  ros-message-generation ros-message-runtime python3-genmsg python3-gencpp python3-genpy python3-rospy libpython3-dev \
  g++ cmake make time git
# evo from source (evo_check.sh): its Python dependencies as Debian packages
$SUDO apt-get install -y --no-install-recommends \
  python3-numpy python3-scipy python3-matplotlib python3-pandas python3-seaborn python3-natsort \
  python3-argcomplete python3-colorama python3-pil python3-pygments python3-yaml python3-packaging python3-numexpr \
  python3-apsw python3-lz4 python3-ruamel.yaml python3-typing-extensions python3-zstandard  # rosbags (from source)
