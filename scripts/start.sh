#!/usr/bin/env bash
# Sets everything up (system packages, build, models) and opens the tamer-lab window on the
# demo protocol's start screen. Extra arguments go to tamer-lab instead, e.g.
#   scripts/start.sh gui --protocol study_protocols/mountain_car.json
#   scripts/start.sh env list
# On a machine without a display, run it under Xvfb: xvfb-run -a scripts/start.sh
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh release
exec "${CARGO_TARGET_DIR:-target}/release/tamer-lab" "$@"
