#!/bin/bash
# Puts evo (MichaelGrupp/evo, from source: it is not packaged in Debian 12) and its one dependency that Debian
# lacks, rosbags (ternaris/rosbags, pure Python, from source), beside the project, and writes wrapper scripts
# evo_ape, evo_rpe, evo_traj into $KF_EXT/bin that run them with Debian's python3 and its packages
# (install_ros1_deps.sh installs those). Not run by .ci/run.
#
#   tools/baselines/setup_evo.sh       # then: export PATH=$KF_EXT/bin:$PATH
# Env: EVO_SRC (default https://github.com/MichaelGrupp/evo.git), EVO_REV (default 26d0953, v1.36.5+),
#      ROSBAGS_SRC (default https://github.com/ternaris/rosbags.git), ROSBAGS_REV (default v0.11.1)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/env.sh"
EVO_SRC=${EVO_SRC:-https://github.com/MichaelGrupp/evo.git}
EVO_REV=${EVO_REV:-26d0953d4da0f0cb56f90ba6269a15e72f69d3ad}
ROSBAGS_SRC=${ROSBAGS_SRC:-https://github.com/ternaris/rosbags.git}
ROSBAGS_REV=${ROSBAGS_REV:-b7415a2}
mkdir -p "$KF_EXT/bin"
cd "$KF_EXT"
if [[ ! -d evo/.git ]]; then
  git clone -q --no-checkout "$EVO_SRC" evo
  git -C evo sparse-checkout set --no-cone '/*' '!/doc/'
fi
git -C evo checkout -q "$EVO_REV"
[[ -d rosbags/.git ]] || git clone -q --no-checkout "$ROSBAGS_SRC" rosbags
git -C rosbags checkout -q "$ROSBAGS_REV"
for tool in ape rpe traj; do
  cat > "bin/evo_$tool" <<W
#!/bin/sh
# evo_$tool from source ($KF_EXT/evo $(git -C evo rev-parse --short HEAD)) with Debian's python3
PYTHONPATH=$KF_EXT/evo:$KF_EXT/rosbags/src\${PYTHONPATH:+:\$PYTHONPATH} exec /usr/bin/python3 -c 'import sys; from evo.cli.entry_points import $tool; sys.argv[0] = "evo_$tool"; sys.exit($tool())' "\$@"
W
  chmod +x "bin/evo_$tool"
done
{
  echo "evo $(git -C evo rev-parse HEAD) $EVO_SRC"
  echo "rosbags $(git -C rosbags rev-parse HEAD) $ROSBAGS_SRC"
} > "$KF_EXT/evo_commits.txt"
cat "$KF_EXT/evo_commits.txt"
"$KF_EXT/bin/evo_ape" --help | head -3
