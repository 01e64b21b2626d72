#!/bin/bash
# Everything behind reports/external: simulates the bags, replays each into real DLIO and real FAST-LIO2 (replay.sh),
# runs the project's own strategies on the same bags (kfsim run --bag), checks kfsim score against evo
# (evo_check.sh) and collects the rows (collect.py). Needs install_ros1_deps.sh, build.sh and setup_evo.sh first.
# Not run by .ci/run. Takes about 20 minutes (each replay runs in real time).
#
#   tools/baselines/run_all.sh [OUT]     # default OUT: $KF_EXT/runs; the bags and datasets go to $KF_EXT/data
# Env: KFSIM (default $KF_EXT/bin/kfsim, else build/bin/kfsim), SKIP_DONE=1 (keep runs that have a summary.txt /
#      metrics.json), ROWS (rows file to write, default OUT/rows.csv).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/env.sh"
root=$(cd "$here/../.." && pwd)
KFSIM=${KFSIM:-$KF_EXT/bin/kfsim}
[[ -x "$KFSIM" ]] || KFSIM=$root/build/bin/kfsim
export KFSIM
out=${1:-$KF_EXT/runs} data=$KF_EXT/data
SKIP_DONE=${SKIP_DONE:-0}
mkdir -p "$out" "$data"

# bags (a scenario's dataset folder beside its bag: the truth kfsim score reads)
for s in campus forest campus_staggered forest_staggered; do
  [[ "$SKIP_DONE" == 1 && -f "$data/$s.bag" && -f "$data/${s}_ds/manifest.json" ]] && continue
  nice -n 10 "$KFSIM" simulate "$here/scenarios/$s.yaml" --out "$data/${s}_ds" --bag "$data/$s.bag" -j1 --force
done

# the real systems, one at a time (a replay runs in real time; OMP_NUM_THREADS=1)
replay() { # SYSTEM SCENARIO
  local dir=$out/$1_$2
  [[ "$SKIP_DONE" == 1 && -f "$dir/summary.txt" ]] && grep -q '^score_rc = 0' "$dir/summary.txt" && return 0
  "$here/replay.sh" "$1" "$data/$2.bag" "$dir" "$data/$2_ds" || echo "replay.sh $1 $2 failed (see $dir)" >&2
}
replay dlio campus
replay dlio forest
replay fastlio campus
replay fastlio forest
replay fastlio campus_staggered
replay fastlio forest_staggered

# the project's own strategies on the same bags (the built-in comparison, with `dlio`)
for s in campus forest; do
  dir=$out/kfsim_$s
  [[ "$SKIP_DONE" == 1 && -f "$dir/metrics.json" ]] && continue
  nice -n 10 "$KFSIM" run --bag "$data/$s.bag" --out "$dir" --force -j1 > "$out/kfsim_$s.log" 2>&1 ||
    echo "kfsim run --bag $s failed (see $out/kfsim_$s.log)" >&2
done

# kfsim score against evo's APE
for d in "$out"/dlio_* "$out"/fastlio_*; do
  [[ -f "$d/score/metrics.json" ]] || continue
  "$here/evo_check.sh" "$d/score" > "$d/evo_check.txt" 2>&1 || true
  cat "$d/evo_check.txt"
  if [[ -f "$d/score_tf/metrics.json" ]]; then
    "$here/evo_check.sh" "$d/score_tf" > "$d/evo_check_tf.txt" 2>&1 || true
    cat "$d/evo_check_tf.txt"
  fi
done
/usr/bin/python3 "$here/collect.py" "$out" > "${ROWS:-$out/rows.csv}"
cat "${ROWS:-$out/rows.csv}"
