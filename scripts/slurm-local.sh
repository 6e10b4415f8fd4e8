#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, for tests and for trying deploy/slurm/ by hand.
#
#   scripts/slurm-local.sh start    # install if needed, configure, start munged + slurmctld + slurmd
#   scripts/slurm-local.sh status   # exit 0 when the node answers and is usable
#   scripts/slurm-local.sh stop     # stop the daemons this script started (by their PIDs)
#
# Needs root (it writes /etc/slurm/slurm.conf and runs the daemons as root so that jobs can run as
# root too, as CI does). `start` when the cluster is already up is a no-op, and start/stop/start
# works in one session: that is how the integration test and CI use it.
#
# Why it looks like this (Debian 12, slurm-wlm 22.05):
# - controller and node are both `$(hostname)`, addressed as 127.0.0.1: nothing leaves the machine;
# - proctrack/linuxproc + task/none and NO cgroup.conf: cgroup plugins are not usable in a
#   container, and a cgroup.conf with `CgroupPlugin=disabled` makes this slurmd version fail;
# - ReturnToService=2: a node that was down (e.g. after an unclean stop) comes back by itself;
# - PID files live in $STATE_DIR so that `stop` kills exactly the processes `start` made.
set -euo pipefail
# The daemons are in /usr/sbin, which a non-login PATH may lack.
export PATH=$PATH:/usr/sbin:/sbin

STATE_DIR=${NEUROMORPH_SLURM_STATE:-/run/neuromorph-slurm}
SPOOL_DIR=${NEUROMORPH_SLURM_SPOOL:-/var/spool/neuromorph-slurm}
CONF=/etc/slurm/slurm.conf
LOG_DIR=/var/log/slurm
TIMEOUT=${NEUROMORPH_SLURM_TIMEOUT:-60}
MARKER="# written by neuromorph scripts/slurm-local.sh"
NODE=$(hostname)

die() { echo "slurm-local: $*" >&2; exit 1; }
log() { echo "slurm-local: $*" >&2; }

# Exits with the reason and where to look; the daemons log only to their files.
fail() {
  echo "slurm-local: $*; see $LOG_DIR/slurmctld.log and $LOG_DIR/slurmd.log:" >&2
  tail -n 5 "$LOG_DIR"/slurm*.log >&2 || true
  exit 1
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

node_state() { sinfo -h -n "$NODE" -o %t 2>/dev/null | head -n1; }

# Usable = controller answers and the node is idle/mixed/allocated (not down, drained or unknown).
cluster_up() {
  alive "$STATE_DIR/slurmctld.pid" && alive "$STATE_DIR/slurmd.pid" || return 1
  case "$(node_state)" in idle* | mix* | alloc* | comp*) return 0 ;; *) return 1 ;; esac
}

install_if_missing() {
  command -v slurmctld >/dev/null && command -v munged >/dev/null && return 0
  log "installing slurm-wlm and munge with apt"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

setup_munge() {
  # Another munged (e.g. a system service) already answering is fine: reuse it.
  if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then return 0; fi
  if [ ! -s /etc/munge/munge.key ]; then
    install -d -o munge -g munge -m 0700 /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  fi
  chown munge:munge /etc/munge/munge.key
  chmod 0400 /etc/munge/munge.key
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
  rm -f /run/munge/munged.pid
  # --force: a stale socket left by a killed munged would otherwise stop it from starting.
  runuser -u munge -- munged --force --pid-file=/run/munge/munged.pid
  local _
  for _ in $(seq 50); do
    [ -s /run/munge/munged.pid ] && break
    sleep 0.1
  done
  cp /run/munge/munged.pid "$STATE_DIR/munged.pid"
  munge -n | unmunge >/dev/null || die "munged does not answer (see /var/log/munge/munged.log)"
}

write_conf() {
  if [ -f "$CONF" ] && ! grep -qF "$MARKER" "$CONF"; then
    die "$CONF exists and was not written by this script; refusing to overwrite it"
  fi
  [ ! -f /etc/slurm/cgroup.conf ] || log "warning: /etc/slurm/cgroup.conf exists; this slurmd may refuse to start"
  install -d -m 0755 /etc/slurm "$LOG_DIR" "$SPOOL_DIR/ctld" "$SPOOL_DIR/d"
  cat >"$CONF" <<EOF
$MARKER
ClusterName=neuromorph
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
StateSaveLocation=$SPOOL_DIR/ctld
SlurmdSpoolDir=$SPOOL_DIR/d
SlurmctldPidFile=$STATE_DIR/slurmctld.pid
SlurmdPidFile=$STATE_DIR/slurmd.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
  [ "$(id -u)" -eq 0 ] || die "must run as root"
  install -d -m 0755 "$STATE_DIR"
  if cluster_up; then
    log "already up: $(sinfo -h -n "$NODE" -o '%P %t %C')"
    return 0
  fi
  install_if_missing
  write_conf
  setup_munge
  # -c: start from a clean job state; a previous session's jobs are of no use to this one.
  alive "$STATE_DIR/slurmctld.pid" || slurmctld -c || fail "slurmctld did not start"
  alive "$STATE_DIR/slurmd.pid" || slurmd || fail "slurmd did not start"
  local t0=$SECONDS
  until cluster_up; do
    ((SECONDS - t0 < TIMEOUT)) || fail "node $NODE not idle after ${TIMEOUT}s (state: '$(node_state)')"
    sleep 0.5
  done
  log "up in $((SECONDS - t0))s: $(sinfo -h -n "$NODE" -o '%P %t %C')"
}

# Sends TERM to the process in PIDFILE, waits up to 10 s, then KILL.
stop_one() {
  local f=$1 pid _
  [ -f "$f" ] || return 0
  pid=$(cat "$f")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 100); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  fi
  rm -f "$f"
}

stop() {
  # slurmd first: it reports to the controller while it shuts down.
  stop_one "$STATE_DIR/slurmd.pid"
  stop_one "$STATE_DIR/slurmctld.pid"
  stop_one "$STATE_DIR/munged.pid"
  log "stopped"
}

status() {
  local d
  for d in munged slurmctld slurmd; do
    if alive "$STATE_DIR/$d.pid"; then echo "$d: running (pid $(cat "$STATE_DIR/$d.pid"))"; else echo "$d: not running"; fi
  done
  if cluster_up; then sinfo; return 0; fi
  return 1
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) die "usage: $0 start|stop|status" ;;
esac
