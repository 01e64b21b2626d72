#!/bin/bash
# Compares `kfsim score`'s SE(3)-aligned ATE with evo's APE (evo_ape tum -a: Umeyama SE(3) alignment, no scale,
# translation part) on the very files kfsim score wrote: DIR/groundtruth_tum.txt and DIR/NAME/estimate_tum.txt.
# Exit 0 when they agree to 6 significant digits, 1 when not. Not run by .ci/run.
#
#   tools/baselines/evo_check.sh SCORE_DIR [NAME]     # NAME: the strategy folder (default: the only one)
# evo_ape from PATH (setup_evo.sh puts a source build's wrapper in $KF_EXT/bin, added to PATH here).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/env.sh"
export PATH=$PATH:$KF_EXT/bin
dir=$1
name=${2:-$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["strategies"][0]["name"])' "$dir/metrics.json")}
gt=$dir/groundtruth_tum.txt est=$dir/$name/estimate_tum.txt
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
evo_ape tum "$gt" "$est" -a -v --save_results "$tmp/evo.zip" --no_warnings > "$tmp/evo.log" 2>&1 ||
  { cat "$tmp/evo.log" >&2; exit 2; }
/usr/bin/python3 - "$tmp/evo.zip" "$dir/metrics.json" "$name" "$tmp/evo.log" <<'PY'
import json, math, sys, zipfile
z, metrics, name, log = sys.argv[1:5]
evo = json.loads(zipfile.ZipFile(z).read('stats.json'))
m = json.load(open(metrics))
s = next(s for s in m['strategies'] if s['name'] == name)
ate = s['metrics']['ate']['se3_aligned']
ours, theirs = ate['rmse_m'], evo['rmse']
same6 = '%.6g' % ours == '%.6g' % theirs
rel = abs(ours - theirs) / max(abs(theirs), 1e-300)
import re
found = re.search(r'Found (\d+) of max\. (\d+) possible matching', open(log).read())
print('kfsim score se3_aligned.rmse_m %.12g (%d poses)' % (ours, ate['matched']))
print('evo_ape -a rmse                %.12g (%s poses matched)' % (theirs, found.group(1) if found else '?'))
print('relative difference %.3g; 6 significant digits %s: %s' % (rel, 'agree' if same6 else 'DIFFER', '%.6g' % ours))
sys.exit(0 if same6 else 1)
PY
