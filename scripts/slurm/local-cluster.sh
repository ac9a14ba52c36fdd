#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for trying and testing the sweep scripts.
#
#   scripts/slurm/local-cluster.sh start DIR   # write a config into DIR, start the daemons,
#                                              # wait until the node is idle
#   scripts/slurm/local-cluster.sh stop DIR    # cancel its jobs, stop the daemons
#   scripts/slurm/local-cluster.sh env DIR     # print `export SLURM_CONF=...` for a shell
#
# Everything lives in DIR (created if needed): etc/slurm.conf, a munge key and socket in
# munge/, slurmctld's state in state/, slurmd's spool in spool/, the pid files in run/ and
# the daemons' logs in log/ (munged's in munge/). Nothing outside DIR is written, so several clusters
# can run side by side: each takes the first two free TCP ports from 6817 upwards. The
# client commands (sbatch, squeue, sinfo, scancel) find the cluster through SLURM_CONF:
#
#   export SLURM_CONF=DIR/etc/slurm.conf
#
# Run as root (slurmd starts jobs as their submitting user). Needs the Debian packages
# slurmctld slurmd slurm-client munge (scripts/setup.sh installs them). No systemd or
# cgroups are needed: processes are tracked with proctrack/linuxproc and TaskPlugin is
# task/none. The node gets this machine's CPU count and 90% of its memory.
# SLURM_LOCAL_TIMEOUT (seconds, default 60) bounds the wait for the node to become idle; on
# a timeout the daemons' logs are printed and the cluster is stopped again.
set -euo pipefail
PATH="$PATH:/usr/sbin:/sbin"

die() { printf 'local-cluster: %s\n' "$*" >&2; exit 1; }
usage() { die "usage: $0 start|stop|env DIR"; }

(($# == 2)) || usage
action="$1"
if [ "$action" = stop ] && [ ! -d "$2" ]; then exit 0; fi
mkdir -p "$2"
dir="$(cd "$2" && pwd -P)"
conf="$dir/etc/slurm.conf"

# The pid in FILE, if that process is still alive.
live_pid() {
  local pid
  [ -s "$1" ] || return 1
  pid="$(cat "$1")"
  [[ "$pid" =~ ^[0-9]+$ ]] && kill -0 "$pid" 2>/dev/null && printf '%s\n' "$pid"
}

# Sends TERM to the process in FILE, waits up to SECONDS (default 10), then KILL.
stop_pid_file() {
  local pid i
  pid="$(live_pid "$1")" || { rm -f "$1"; return 0; }
  kill -TERM "$pid" 2>/dev/null || true
  for ((i = 0; i < ${2:-10} * 10; i++)); do
    kill -0 "$pid" 2>/dev/null || { rm -f "$1"; return 0; }
    sleep 0.1
  done
  kill -KILL "$pid" 2>/dev/null || true
  rm -f "$1"
}

stop_cluster() {
  local i
  if live_pid "$dir/run/slurmctld.pid" >/dev/null; then
    # Cancel what still runs, so no job's processes outlive slurmd.
    SLURM_CONF="$conf" scancel --full --quiet --user="$(id -un)" 2>/dev/null || true
    for ((i = 0; i < 50; i++)); do
      [ -z "$(SLURM_CONF="$conf" squeue -h -t running,completing -o %i 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  stop_pid_file "$dir/run/slurmd.pid"
  stop_pid_file "$dir/run/slurmctld.pid"
  # munged takes 2-5 s to wind down its threads, and has nothing worth saving here.
  stop_pid_file "$dir/munge/munged.pid" 1
}

show_logs() {
  local log
  for log in "$dir/munge/munged.log" "$dir/log/slurmctld.log" "$dir/log/slurmd.log"; do
    printf '\n==== %s (last 40 lines)\n' "$log" >&2
    tail -n 40 "$log" >&2 2>/dev/null || printf '(none)\n' >&2
  done
}

port_in_use() { (: <"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

start_cluster() {
  local tool missing=() host cpus mem_kib mem_mib port i state
  for tool in munged mungekey slurmctld slurmd sbatch sinfo squeue scancel; do
    command -v "$tool" >/dev/null || missing+=("$tool")
  done
  ((${#missing[@]} == 0)) || die "not installed: ${missing[*]}. Run scripts/setup.sh (as root), or: apt-get install slurmctld slurmd slurm-client munge"
  [ "$(id -u)" -eq 0 ] || die "run as root: slurmd must be able to start jobs as their user"
  if live_pid "$dir/run/slurmctld.pid" >/dev/null || live_pid "$dir/munge/munged.pid" >/dev/null; then
    die "a cluster already runs in $dir: run '$0 stop $dir' first"
  fi

  mkdir -p "$dir/etc" "$dir/munge" "$dir/state" "$dir/spool" "$dir/run" "$dir/log"
  chmod 755 "$dir/munge" # clients of every user must reach the socket; the key stays 0600
  rm -f "$dir/munge/munge.key"
  mungekey --create --keyfile="$dir/munge/munge.key"
  chmod 600 "$dir/munge/munge.key"
  munged --force --socket="$dir/munge/munge.socket.2" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munged.seed" </dev/null >>"$dir/log/start.log" 2>&1 ||
    { show_logs; die "munged did not start"; }

  host="$(hostname -s)"
  cpus="$(nproc)"
  mem_kib="$(awk '/^MemTotal:/ { print $2 }' /proc/meminfo)"
  mem_mib=$((mem_kib * 9 / 10240))
  port=6817
  while port_in_use "$port" || port_in_use "$((port + 1))"; do
    port=$((port + 2))
    ((port < 7017)) || die "no two free ports between 6817 and 7017"
  done

  cat >"$conf" <<EOF
# Written by scripts/slurm/local-cluster.sh: a one-node cluster for tests.
ClusterName=tamerlocal
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket.2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1,bf_interval=1
# sbatch --wait polls every 2 s only while that is at most half of MinJobAge (else 8, 32 s)
MinJobAge=4
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mib State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

  export SLURM_CONF="$conf"
  slurmctld -f "$conf" -i </dev/null >>"$dir/log/start.log" 2>&1 ||
    { show_logs; stop_cluster; die "slurmctld did not start"; }
  slurmd -f "$conf" -N "$host" </dev/null >>"$dir/log/start.log" 2>&1 ||
    { show_logs; stop_cluster; die "slurmd did not start"; }

  for ((i = 0; i < ${SLURM_LOCAL_TIMEOUT:-60} * 5; i++)); do
    state="$(sinfo -h -N -n "$host" -o %T 2>/dev/null || true)"
    if [ "$state" = idle ]; then
      printf 'local-cluster: node %s idle (%s CPUs, %s MiB) after %s s; export SLURM_CONF=%s\n' \
        "$host" "$cpus" "$mem_mib" "$((i / 5))" "$conf" >&2
      return 0
    fi
    sleep 0.2
  done
  printf 'local-cluster: the node is "%s", not idle, after %s s\n' "${state:-unknown}" \
    "${SLURM_LOCAL_TIMEOUT:-60}" >&2
  cat "$dir/log/start.log" >&2 2>/dev/null || true
  show_logs
  stop_cluster
  die "the cluster did not come up"
}

case "$action" in
  start) start_cluster ;;
  stop) stop_cluster ;;
  env) printf 'export SLURM_CONF=%q\n' "$conf" ;;
  *) usage ;;
esac
