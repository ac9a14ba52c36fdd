#!/usr/bin/env bash
# The last job of a sweep (scripts/slurm/sweep.sh submits it with
# --dependency=afterok:<the array's job id>): merges the seed files of $SWEEP_OUT into
#   $SWEEP_OUT/merged.json   with --json: `tamer-lab simulate merge $SWEEP_OUT --json`
#   $SWEEP_OUT/merged.txt    without it
# which is exactly what the unsharded `tamer-lab simulate ARGS... [--json]` prints. The file
# appears whole or not at all (written beside it, then renamed).
#
# Environment: TAMER_LAB and SWEEP_OUT as for simulate-array.sh. Arguments: [--json].
#SBATCH --job-name=tamer-sweep-merge
set -euo pipefail

die() { printf 'merge-job: %s\n' "$*" >&2; exit 2; }

tamer_lab="${TAMER_LAB:-tamer-lab}"
out="${SWEEP_OUT:-sweep-out}"
name=merged.txt
for arg in "$@"; do
  case "$arg" in
    --json) name=merged.json ;;
    *) die "unknown argument '$arg' (only --json)" ;;
  esac
done
command -v "$tamer_lab" >/dev/null ||
  die "tamer-lab binary '$tamer_lab' not found on $(hostname): set TAMER_LAB to a path every node sees"

if ! "$tamer_lab" simulate merge "$out" "$@" >"$out/$name.partial"; then
  rm -f "$out/$name.partial"
  die "tamer-lab simulate merge $out $* failed (its message is above)"
fi
mv -f "$out/$name.partial" "$out/$name"
printf 'merge-job: wrote %s\n' "$out/$name"
