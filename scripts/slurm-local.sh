#!/usr/bin/env bash
# A one-node Slurm on this machine, for `arrest sweep --slurm` and its test.
#   scripts/slurm-local.sh up     install slurm-wlm and munge (Debian), write a one-node
#                                 slurm.conf for localhost, start munged, slurmctld and slurmd,
#                                 wait until `sinfo` shows the node idle (idempotent)
#   scripts/slurm-local.sh down   stop them
# Needs root or sudo. Known to work with Debian 12's slurm-wlm 22.05: munged runs as user
# munge; slurmctld and slurmd as root (SlurmUser=root); proctrack/linuxproc and task/none, and
# no cgroup.conf (22.05 has no CgroupPlugin=disabled and slurmd refuses to start with it).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
CONF=/etc/slurm/slurm.conf

running() { pgrep -x "$1" >/dev/null 2>&1; }

idle() { sinfo -h -o "%T" 2>/dev/null | grep -qE "^(idle|mixed|allocated)"; }

up() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
      slurm-wlm munge >/dev/null
  fi
  if [ ! -s /etc/munge/munge.key ]; then
    $SUDO mkdir -p /etc/munge
    $SUDO dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  fi
  $SUDO chown munge:munge /etc/munge/munge.key
  $SUDO chmod 400 /etc/munge/munge.key
  $SUDO mkdir -p /run/munge /var/log/munge /var/lib/munge
  $SUDO chown munge:munge /run/munge /var/log/munge /var/lib/munge
  if ! running munged; then
    $SUDO -u munge /usr/sbin/munged 2>/dev/null || $SUDO runuser -u munge -- /usr/sbin/munged
  fi
  $SUDO mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
  local node
  node=$(slurmd -C | head -1 | sed 's/ UpTime=.*//')
  local host
  host=$(hostname)
  local want
  want=$(cat <<CONF
# written by arrest's scripts/slurm-local.sh
ClusterName=arrest-local
SlurmctldHost=${host}
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
${node}
PartitionName=local Nodes=${host} Default=YES MaxTime=INFINITE State=UP
CONF
)
  if [ ! -f "$CONF" ] || [ "$(cat "$CONF")" != "$want" ]; then
    echo "$want" | $SUDO tee "$CONF" >/dev/null
    $SUDO rm -f /etc/slurm/cgroup.conf
    if running slurmctld; then $SUDO pkill -x slurmctld || true; sleep 1; fi
    if running slurmd; then $SUDO pkill -x slurmd || true; sleep 1; fi
  fi
  running slurmctld || $SUDO slurmctld
  running slurmd || $SUDO slurmd
  for _ in $(seq 1 60); do
    if idle; then
      echo "slurm up: $(sinfo -h -o '%N %T %c CPUs')"
      return 0
    fi
    # A node that came back from a restart may be 'down' or 'drained': resume it.
    $SUDO scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true
    sleep 1
  done
  echo "slurm did not become idle; sinfo says: $(sinfo 2>&1)" >&2
  exit 1
}

down() {
  $SUDO pkill -x slurmd 2>/dev/null || true
  $SUDO pkill -x slurmctld 2>/dev/null || true
  $SUDO pkill -x munged 2>/dev/null || true
  echo "slurm down"
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  *) echo "usage: $0 up|down" >&2; exit 2 ;;
esac
