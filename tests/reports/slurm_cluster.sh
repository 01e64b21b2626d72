#!/bin/bash
# A single-node Slurm cluster in a temporary folder, for tests (needs root, slurm-wlm and munge):
#   slurm_cluster.sh start DIR   munged, slurmctld and slurmd on localhost, configured and kept in DIR; waits until
#                                sinfo shows the node idle; prints "export SLURM_CONF=DIR/slurm.conf"
#   slurm_cluster.sh stop DIR    stops the three daemons (by the pid files in DIR)
# Exit 77 when a binary is missing (the caller skips), 1 when the cluster does not come up.
set -u
cmd=${1:-}
dir=${2:-}
[ -n "$cmd" ] && [ -n "$dir" ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }

stop() {
  for p in slurmd slurmctld munged; do
    if [ -f "$dir/$p.pid" ]; then
      pid=$(cat "$dir/$p.pid")
      kill "$pid" 2>/dev/null
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null
      rm -f "$dir/$p.pid"
    fi
  done
}

if [ "$cmd" = stop ]; then stop; exit 0; fi
[ "$cmd" = start ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }

for b in munged mungekey slurmctld slurmd sinfo sbatch; do
  command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] || { echo "missing: $b (install slurm-wlm and munge)"; exit 77; }
done
[ "$(id -u)" = 0 ] || { echo "not root: a test cluster needs root (SlurmUser=root)"; exit 77; }
export PATH="$PATH:/usr/sbin"
mkdir -p "$dir/state" "$dir/spool" "$dir/log"
chmod 700 "$dir"

# munge: a fresh key and a daemon with its socket in DIR
mungekey --create --keyfile="$dir/munge.key" --force >/dev/null 2>&1 ||
  { dd if=/dev/urandom of="$dir/munge.key" bs=1024 count=1 2>/dev/null; }
chmod 400 "$dir/munge.key"
munged --socket="$dir/munge.socket" --key-file="$dir/munge.key" --pid-file="$dir/munged.pid" \
  --log-file="$dir/log/munged.log" --seed-file="$dir/munged.seed" --force ||
  { echo "munged did not start:"; cat "$dir/log/munged.log"; exit 1; }

mem_mb=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
cat > "$dir/slurm.conf" <<CONF
ClusterName=kfsimtest
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=$((6817 + RANDOM % 2000 * 2))
SlurmdPort=$((6818 + RANDOM % 2000 * 2))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
MaxArraySize=10001
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
NodeName=localhost CPUs=2 RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -D -i >"$dir/log/slurmctld.out" 2>&1 &
echo $! > "$dir/slurmctld.pid"
slurmd -D >"$dir/log/slurmd.out" 2>&1 &
echo $! > "$dir/slurmd.pid"

# the node idle within 60 s
for _ in $(seq 120); do
  if sinfo -h -N -o '%T' 2>/dev/null | grep -qx idle; then echo "export SLURM_CONF=$SLURM_CONF"; exit 0; fi
  sleep 0.5
done
echo "the cluster did not come up; logs:"
tail -n 20 "$dir"/log/*
stop
exit 1
