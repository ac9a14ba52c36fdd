#!/usr/bin/env bash
# One shard of a `tamer-lab simulate` sweep, run as a task of a Slurm job array:
#
#   TAMER_LAB=/shared/bin/tamer-lab SWEEP_OUT=/shared/sweeps/run1 \
#     sbatch --array=0-7 scripts/slurm/simulate-array.sh --condition deep-tamer --seeds 160
#
# Task I of an array of N tasks runs
#   $TAMER_LAB simulate ARGS... --shard I/N --out $SWEEP_OUT
# which simulates the seeds s with (s - first seed) mod N = I and writes one
# $SWEEP_OUT/seed-<s>.json for each. When all tasks are done,
#   $TAMER_LAB simulate merge $SWEEP_OUT [--json]
# prints what the unsharded `tamer-lab simulate ARGS... [--json]` prints.
# scripts/slurm/sweep.sh submits the array and the merge job in one go.
#
# Environment (sbatch hands the submitting shell's environment to the job):
#   TAMER_LAB     the tamer-lab binary, at a path every node can run (default: tamer-lab
#                 on PATH)
#   SWEEP_OUT     the directory for the seed files, on a file system every node shares
#                 (default: sweep-out in the directory sbatch was run from)
#   SWEEP_SHARDS  the number of shards N (default: the array's size, and the array must
#                 then be exactly 0-(N-1); a %limit such as --array=0-99%10 is fine).
#                 Set it to rerun some shards: SWEEP_SHARDS=16 sbatch --array=3,7 ...
# The task's ID is its shard.
#SBATCH --job-name=tamer-sweep
set -euo pipefail

die() { printf 'simulate-array: %s\n' "$*" >&2; exit 2; }

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] || [ -z "${SLURM_ARRAY_TASK_COUNT:-}" ]; then
  die "not a task of a job array: submit with sbatch --array=0-(N-1) (or use scripts/slurm/sweep.sh)"
fi
if [ -n "${SWEEP_SHARDS:-}" ]; then
  count="$SWEEP_SHARDS"
  if ! [[ "$count" =~ ^[1-9][0-9]*$ ]] || ((SLURM_ARRAY_TASK_ID >= count)); then
    die "task $SLURM_ARRAY_TASK_ID is not a shard of SWEEP_SHARDS='$count' (shards are 0-(N-1))"
  fi
else
  count="$SLURM_ARRAY_TASK_COUNT"
  if [ "${SLURM_ARRAY_TASK_MIN:-0}" -ne 0 ] || [ "${SLURM_ARRAY_TASK_MAX:-0}" -ne $((count - 1)) ]; then
    die "the array is ${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?} with $count tasks: use --array=0-$((count - 1)), or set SWEEP_SHARDS to run some shards of a larger sweep"
  fi
fi

tamer_lab="${TAMER_LAB:-tamer-lab}"
out="${SWEEP_OUT:-sweep-out}"
command -v "$tamer_lab" >/dev/null ||
  die "tamer-lab binary '$tamer_lab' not found on $(hostname): set TAMER_LAB to a path every node sees"
mkdir -p "$out"

shard="$SLURM_ARRAY_TASK_ID/$count"
printf 'simulate-array: shard %s on %s: %q simulate%s --shard %s --out %q\n' \
  "$shard" "$(hostname)" "$tamer_lab" "$(printf ' %q' "$@")" "$shard" "$out"
exec "$tamer_lab" simulate "$@" --shard "$shard" --out "$out"
