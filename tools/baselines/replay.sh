#!/bin/bash
# Replays a `kfsim simulate --bag` bag into DLIO or FAST-LIO2 (built by build.sh) with its stock launch and
# parameters (only the topics, the extrinsics, FAST-LIO2's scan_line and pcd_save_en changed: OUT/config/changes.txt),
# records its odometry with `rosbag record`, measures the node's CPU time and peak memory, and scores the recorded
# trajectory with `kfsim score` against the bag's ground truth. Not run by .ci/run.
#
#   tools/baselines/replay.sh dlio|fastlio BAG OUT [DATASET]
#
# With DATASET (the folder `kfsim simulate --out` wrote beside the bag), the recorded odometry is written as TUM in
# the dataset's time (bag_tools.py odom_tum: messages stamped 0, published before the system initialised, and
# repeated stamps left out, and counted in summary.txt) and scored against the dataset, whose truth between scan
# stamps is the physics-rate base poses; without it, the recorded bag is scored against the bag's
# /ground_truth/sensor (interpolated between scans).
#
# Env: KF_WS (catkin workspace, default $KF_EXT/catkin_ws), KFSIM (default $KF_EXT/bin/kfsim, else build/bin/kfsim),
#      RATE (rosbag play rate, default 1), ROS_PORT (roscore port, default 11411: a master of its own),
#      THREADS (OMP_NUM_THREADS for the node, default 1), SCORE_ONLY=1 (score OUT/recorded.bag again, no replay),
#      FASTLIO_PCD_SAVE=1 (keep FAST-LIO2's stock pcd_save_en: true, to measure what it costs in memory).
# Writes OUT/: config/ (the launch and parameter files used), system.log, recorded.bag, cpu.txt, score/ (kfsim score's
# run folder), summary.txt (key = value lines).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/env.sh"
system=$1 bag=$(realpath "$2") out=$3 dataset=${4:-}
KF_WS=${KF_WS:-$KF_EXT/catkin_ws}
root=$(cd "$here/../.." && pwd)
KFSIM=${KFSIM:-$KF_EXT/bin/kfsim}
[[ -x "$KFSIM" ]] || KFSIM=$root/build/bin/kfsim
RATE=${RATE:-1} ROS_PORT=${ROS_PORT:-11411} THREADS=${THREADS:-1}
mkdir -p "$out"
out=$(realpath "$out")
SCORE_ONLY=${SCORE_ONLY:-0}
if [[ "$SCORE_ONLY" == 1 ]]; then rm -rf "$out/score" "$out/score_tf"; else rm -rf "$out/config" "$out/score" "$out/score_tf" "$out/recorded.bag"; fi
set +u
source "$KF_WS/devel/setup.bash"
set -u
export ROS_MASTER_URI=http://127.0.0.1:$ROS_PORT ROS_IP=127.0.0.1

read -r x y z qx qy qz qw < <(/usr/bin/python3 "$here/bag_tools.py" extrinsic "$bag")
rows=$(/usr/bin/python3 "$here/bag_tools.py" rows "$bag")
/usr/bin/python3 "$here/make_config.py" "$system" "$KF_WS/src" "$out/config" "$x" "$y" "$z" "$qx" "$qy" "$qz" "$qw" "$rows"
case "$system" in
  dlio)
    launch=$out/config/dlio.launch node_comm=dlio_odom_node
    odom=/robot/dlio/odom_node/odom frame=base
    topics=("$odom" /robot/dlio/odom_node/keyframes /tf) ;;
  fastlio)
    launch=$out/config/fastlio.launch node_comm=fastlio_mapping
    odom=/Odometry frame=base
    topics=("$odom") ;;
  *) echo "usage: $0 dlio|fastlio BAG OUT" >&2; exit 2 ;;
esac

if [[ "$SCORE_ONLY" != 1 ]]; then
pids=()
cleanup() { # stop what this script started, newest first, each by its own process group
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill -INT -- "-${pids[i]}" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "${pids[i]}" 2>/dev/null || break; sleep 0.2; done
    kill -TERM -- "-${pids[i]}" 2>/dev/null || true
  done
  pids=()
}
trap cleanup EXIT

setsid roscore -p "$ROS_PORT" > "$out/roscore.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do rosparam list > /dev/null 2>&1 && break; sleep 0.2; done
rosparam set use_sim_time true

OMP_NUM_THREADS=$THREADS setsid roslaunch "$launch" > "$out/system.log" 2>&1 &
launch_pid=$!
pids+=("$launch_pid")
node_pid=
for _ in $(seq 150); do
  node_pid=$(ps -o pid= -o comm= --ppid "$launch_pid" | awk -v c="$node_comm" '$2 == substr(c, 1, 15) { print $1 }' | head -1) || true
  [[ -n "$node_pid" ]] && break
  sleep 0.2
done
[[ -n "$node_pid" ]] || { echo "replay.sh: $node_comm did not start (see $out/system.log)" >&2; exit 1; }
sleep 3 # let it subscribe

setsid rosbag record -O "$out/recorded.bag" "${topics[@]}" > "$out/record.log" 2>&1 &
record_pid=$!
pids+=("$record_pid")
sleep 2
read -r u0 s0 < <(awk '{ print $14, $15 }' "/proc/$node_pid/stat")
start=$(date +%s.%N)
rosbag play --clock -r "$RATE" "$bag" > "$out/play.log" 2>&1
sleep 3 # the last scans
alive=yes
if [[ -r "/proc/$node_pid/stat" ]]; then
  read -r u1 s1 < <(awk '{ print $14, $15 }' "/proc/$node_pid/stat")
  hwm=$(awk '/^VmHWM/ { print $2 }' "/proc/$node_pid/status")
else
  alive=no u1=$u0 s1=$s0 hwm=0
fi
end=$(date +%s.%N)
tck=$(getconf CLK_TCK)
scans=$(/usr/bin/python3 "$here/bag_tools.py" count "$bag" /ouster/points)
cpu_s=$(awk -v a="$u0" -v b="$s0" -v c="$u1" -v d="$s1" -v t="$tck" 'BEGIN { printf "%.2f", (c + d - a - b) / t }')
cleanup # stop recording before reading the bag
trap - EXIT
{
  echo "system = $system"
  echo "node_alive_at_end = $alive"
  echo "node_cpu_s = $cpu_s"
  echo "scans_in_bag = $scans"
  echo "cpu_ms_per_scan = $(awk -v c="$cpu_s" -v n="$scans" 'BEGIN { printf "%.2f", 1000 * c / n }')"
  echo "peak_rss_kib = $hwm"
  echo "replay_wall_s = $(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')"
  echo "omp_num_threads = $THREADS"
  echo "rate = $RATE"
} > "$out/cpu.txt"
fi # SCORE_ONLY
[[ -f "$out/recorded.bag" ]] || { echo "replay.sh: no recorded.bag (see $out/record.log)" >&2; exit 1; }
rosbag info "$out/recorded.bag" > "$out/recorded_info.txt" 2>&1 || true

score_args=()
sed -i '/^keyframes = \|^scans_processed = /d' "$out/cpu.txt"
if [[ "$system" == dlio ]]; then
  kf=$(/usr/bin/python3 "$here/bag_tools.py" keyframes "$out/recorded.bag" /robot/dlio/odom_node/keyframes "$out/keyframes.txt")
  echo "keyframes = $kf" >> "$out/cpu.txt"
  /usr/bin/python3 "$here/bag_tools.py" tf_tum "$out/recorded.bag" robot/odom robot/base_link "$out/scan_poses_tum.txt"
  echo "scans_processed = $(wc -l < "$out/scan_poses_tum.txt")" >> "$out/cpu.txt"
  [[ -s "$out/keyframes.txt" ]] && score_args+=(--keyframes "$out/keyframes.txt")
else
  echo "scans_processed = $(/usr/bin/python3 "$here/bag_tools.py" count "$out/recorded.bag" "$odom")" >> "$out/cpu.txt"
fi
cp "$out/cpu.txt" "$out/summary.txt"
set +e
if [[ -n "$dataset" ]]; then
  offset=$(/usr/bin/python3 "$here/bag_tools.py" time_offset "$bag")
  echo "odom_tum = $(/usr/bin/python3 "$here/bag_tools.py" odom_tum "$out/recorded.bag" "$odom" "$out/odom_tum.txt" "$offset")" >> "$out/summary.txt"
  if [[ -s "$out/keyframes.txt" ]]; then
    awk -v o="$offset" '{ split($1, p, "."); printf "%d.%s\n", p[1] - o / 1e9, p[2] }' "$out/keyframes.txt" > "$out/keyframes_sim.txt"
    score_args=(--keyframes "$out/keyframes_sim.txt")
  fi
  "$KFSIM" score "$dataset" --estimate "$out/odom_tum.txt" --format tum --frame "$frame" --name "$system" \
    --no-snapshots "${score_args[@]}" --out "$out/score" > "$out/score.log" 2>&1
  if [[ "$system" == dlio ]]; then
    # DLIO's per-scan poses: the odom -> base_link transform it broadcasts on /tf once per scan processed
    /usr/bin/python3 "$here/bag_tools.py" tf_tum "$out/recorded.bag" robot/odom robot/base_link "$out/scan_poses_tum.txt" "$offset"
    "$KFSIM" score "$dataset" --estimate "$out/scan_poses_tum.txt" --format tum --frame base --name dlio_tf \
      --no-snapshots "${score_args[@]}" --out "$out/score_tf" > "$out/score_tf.log" 2>&1 ||
      echo "replay.sh: kfsim score of DLIO's /tf poses failed (see $out/score_tf.log)" >&2
  fi
else
  "$KFSIM" score "$bag" --estimate "$out/recorded.bag" --format bag --topic "$odom" --frame "$frame" --name "$system" \
    --no-snapshots "${score_args[@]}" --out "$out/score" > "$out/score.log" 2>&1
fi
rc=$?
set -e
echo "score_rc = $rc" >> "$out/summary.txt"
cat "$out/summary.txt"
[[ $rc -eq 0 ]] || { echo "replay.sh: kfsim score failed (see $out/score.log)" >&2; tail -5 "$out/score.log" >&2; exit 1; }
