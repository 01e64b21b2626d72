#!/usr/bin/env bash
# Ouster's own SDK reads kfsim's datasets: builds ouster-sdk 0.10.0's ouster_client (beside the project, in WORK),
# simulates a dual-return and a single-return OS1-128 scan with kfsim, and runs check_meta.cpp on both: the SDK
# parses metadata.json (profile RNG19_RFL8_SIG16_NIR16_DUAL or LEGACY, RANGE2 present or not) and its points from
# the PCD's range and range2 equal the PCD's x y z and x2 y2 z2 within 1e-4 m (exit 1 otherwise).
#   tools/ouster_sdk/run.sh SDK_GIT_DIR [WORK]     e.g. SDK_GIT_DIR=/path/to/ouster-sdk (a clone with its history)
# Needs libjsoncpp-dev libcurl4-openssl-dev libspdlog-dev libfmt-dev libeigen3-dev, and build/bin/kfsim.
set -euo pipefail
sdk_git=${1:?usage: run.sh SDK_GIT_DIR [WORK]}
work=${2:-/tmp/kfsim_ouster_sdk}
here=$(cd "$(dirname "$0")" && pwd)
kfsim=$here/../../build/bin/kfsim
commit=2898060f  # Release 20231031 0.10.0 (#565): the newest release that builds with Debian 12's packages
mkdir -p "$work/sdk"
[ -f "$work/sdk/CMakeLists.txt" ] || git -C "$sdk_git" archive "$commit" | tar -x -C "$work/sdk"
cmake -S "$work/sdk" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DBUILD_VIZ=OFF -DBUILD_PCAP=OFF -DBUILD_OSF=OFF \
  -DBUILD_EXAMPLES=OFF -DBUILD_TESTING=OFF > "$work/cmake.log"
make -C "$work/build" -j2 ouster_client > "$work/make.log"
g++ -std=c++14 -O2 -Wall -DEIGEN_MAX_ALIGN_BYTES=32 -DSPDLOG_COMPILED_LIB -DSPDLOG_FMT_EXTERNAL -DSPDLOG_SHARED_LIB \
  -DFMT_SHARED -I "$work/sdk/ouster_client/include" -isystem "$work/sdk/ouster_client/include/optional-lite" \
  -isystem /usr/include/eigen3 -isystem /usr/include/jsoncpp "$here/check_meta.cpp" -o "$work/check_meta" \
  "$work/build/ouster_client/libouster_client.a" -ljsoncpp -lcurl -lspdlog -lfmt -lpthread
cat > "$work/dual.yaml" <<'YAML'
name: dual
duration: 0.3
scene: {type: forest}
lidar: {model: os1-128, columns: 1024, rate_hz: 10, footprint: {sub_rays: 7, dual_returns: true}}
YAML
cat > "$work/single.yaml" <<'YAML'
name: single
duration: 0.3
scene: {type: hallway}
lidar: {model: os1-128, columns: 1024, rate_hz: 10}
YAML
for n in dual single; do "$kfsim" simulate "$work/$n.yaml" --out "$work/${n}_ds" --force > /dev/null; done
"$work/check_meta" dual "$work/dual_ds/metadata.json" "$work/dual_ds/scans/000000.pcd" \
  single "$work/single_ds/metadata.json" "$work/single_ds/scans/000000.pcd"
