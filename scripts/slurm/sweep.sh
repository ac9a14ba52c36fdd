#!/usr/bin/env bash
# Runs a `tamer-lab simulate` sweep on a Slurm cluster: an array of N shards, then a merge.
#
#   scripts/slurm/sweep.sh --shards N [--out DIR] [--wait] [--sbatch OPT]... [--] SIMULATE_ARGS...
#
#   scripts/slurm/sweep.sh --shards 16 --out /shared/sweeps/dt-keys --wait -- \
#     --env mountain-car --condition deep-tamer --modality keys --seeds 160 --json
#
# Submits scripts/slurm/simulate-array.sh as `sbatch --array=0-(N-1)` (shard I runs
# `tamer-lab simulate SIMULATE_ARGS --shard I/N --out DIR`), then scripts/slurm/merge-job.sh
# with --dependency=afterok:<array job>, which writes DIR/merged.json (when SIMULATE_ARGS
# has --json) or DIR/merged.txt: exactly what `tamer-lab simulate SIMULATE_ARGS` prints.
# If a shard fails, the merge job is cancelled (--kill-on-invalid-dep=yes).
#
#   --shards N     number of array tasks (each takes every N-th seed)
#   --out DIR      where the seed files, merged.* and logs/ go; on a file system that every
#                  node shares. Must not hold an earlier sweep's files.
#                  Default: ./sweep-YYYYmmdd-HHMMSS
#   --wait         block until the merge job has finished (sbatch --wait); the exit status
#                  is then the sweep's
#   --sbatch OPT   one more option for both sbatch calls (repeatable), e.g.
#                  --sbatch --cpus-per-task=2 --sbatch --mem=4G
# sbatch's own variables work too: SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...
#
# TAMER_LAB: the tamer-lab binary the jobs run, at a path every node can run. Default:
# tamer-lab on PATH, else this checkout's target/release/tamer-lab, else target/debug/.
# Logs: DIR/logs/shard-<I>.{out,err} and DIR/logs/merge.{out,err}.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd -P)"
say() { printf 'sweep: %s\n' "$*"; }
die() { printf 'sweep: %s\n' "$*" >&2; exit 2; }
usage() { die "usage: $0 --shards N [--out DIR] [--wait] [--sbatch OPT]... [--] SIMULATE_ARGS... (see the comment at the top of $0)"; }

shards="" out="" wait=0 sbatch_opts=()
while (($#)); do
  case "$1" in
    --shards) (($# >= 2)) || usage; shards="$2"; shift 2 ;;
    --shards=*) shards="${1#*=}"; shift ;;
    --out) (($# >= 2)) || usage; out="$2"; shift 2 ;;
    --out=*) out="${1#*=}"; shift ;;
    --wait) wait=1; shift ;;
    --sbatch) (($# >= 2)) || usage; sbatch_opts+=("$2"); shift 2 ;;
    --sbatch=*) sbatch_opts+=("${1#*=}"); shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    --) shift; break ;;
    *) break ;;
  esac
done
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || die "--shards N is required, N a whole number >= 1 (got '${shards}')"
(($#)) || die "no simulate arguments: give them after the sweep's options, e.g. -- --seeds 160 --json"

# --json chooses the merge's output; the shards always write JSON seed files.
sim_args=() merge_args=() name=merged.txt
for arg in "$@"; do
  case "$arg" in
    --json) merge_args=(--json); name=merged.json ;;
    --shard | --shard=* | --out | --out=*) die "'$arg' is set by the sweep for each shard; leave it out" ;;
    *) sim_args+=("$arg") ;;
  esac
done

command -v sbatch >/dev/null || die "sbatch not found: run this on a machine of the Slurm cluster (a login node), or install Slurm's client commands (Debian: apt-get install slurm-client; scripts/setup.sh installs it with a local test cluster's daemons)"

tamer_lab="${TAMER_LAB:-}"
if [ -z "$tamer_lab" ]; then
  for candidate in "$(command -v tamer-lab || true)" "$here/../../target/release/tamer-lab" \
    "$here/../../target/debug/tamer-lab"; do
    if [ -n "$candidate" ] && [ -x "$candidate" ]; then tamer_lab="$candidate"; break; fi
  done
  [ -n "$tamer_lab" ] || die "no tamer-lab binary: build it (cargo build --release -p tamer-lab) or set TAMER_LAB to its path"
fi
[ -x "$tamer_lab" ] || tamer_lab="$(command -v "$tamer_lab" || true)"
if [ -z "$tamer_lab" ] || [ ! -x "$tamer_lab" ]; then
  die "TAMER_LAB='${TAMER_LAB:-}' is not an executable file"
fi
tamer_lab="$(cd "$(dirname "$tamer_lab")" && pwd -P)/$(basename "$tamer_lab")"

out="${out:-sweep-$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$out/logs"
out="$(cd "$out" && pwd -P)"
if compgen -G "$out/seed-*.json" >/dev/null || compgen -G "$out/merged.*" >/dev/null; then
  die "$out already holds a sweep's files (seed-*.json or merged.*): give a new --out"
fi

# The jobs find the binary and the directory in their environment.
export TAMER_LAB="$tamer_lab" SWEEP_OUT="$out" SWEEP_SHARDS="$shards"
job_id() { IFS=';' read -r id _ && [[ "$id" =~ ^[0-9]+$ ]] && printf '%s\n' "$id"; }

array_id="$(sbatch --parsable --export=ALL --array="0-$((shards - 1))" --job-name=tamer-sweep \
  --output="$out/logs/shard-%a.out" --error="$out/logs/shard-%a.err" "${sbatch_opts[@]}" \
  "$here/simulate-array.sh" "${sim_args[@]}" | job_id)" || die "submitting the array failed (sbatch's message is above)"
say "array job $array_id: $shards shards of: tamer-lab simulate$(printf ' %q' "${sim_args[@]}")"

merge=(sbatch --parsable --export=ALL --dependency="afterok:$array_id" --kill-on-invalid-dep=yes
  --job-name=tamer-sweep-merge --output="$out/logs/merge.out" --error="$out/logs/merge.err"
  "${sbatch_opts[@]}")
if ((wait == 0)); then
  merge_id="$("${merge[@]}" "$here/merge-job.sh" "${merge_args[@]}" | job_id)" ||
    die "submitting the merge job failed (sbatch's message is above); cancel the array with: scancel $array_id"
  say "merge job $merge_id runs when all shards have succeeded (follow with: squeue -j $array_id,$merge_id)"
  say "result: $out/$name   logs: $out/logs/"
  exit 0
fi

rc=0
"${merge[@]}" --wait "$here/merge-job.sh" "${merge_args[@]}" |
  { if merge_id="$(job_id)"; then
    say "merge job $merge_id: waiting for the shards and the merge..."
  else
    printf 'sweep: submitting the merge job failed; cancel the array with: scancel %s\n' "$array_id" >&2
  fi; cat >/dev/null; } ||
  rc=$?
if ((rc == 0)) && [ -s "$out/$name" ]; then
  say "result: $out/$name"
  exit 0
fi
# sbatch --wait exits 0 for a merge job cancelled because a shard failed: look at the file.
printf 'sweep: the sweep failed: no %s (sbatch --wait exited %s); logs in %s/logs/\n' \
  "$out/$name" "$rc" "$out" >&2
for log in "$out"/logs/*.err; do
  if [ -s "$log" ]; then printf '\n==== %s\n' "$log" >&2; tail -n 20 "$log" >&2; fi
done
exit 1
