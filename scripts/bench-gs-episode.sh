#!/usr/bin/env bash
# One GS episode (3 seeds + 12 GS samples, OK refitted after each sample),
# ipp and PyKrige side by side on the same fields, in one run.
# Usage: scripts/bench-gs-episode.sh [python-with-pykrige]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-python3}
cargo build --release -q -p ipp-runner
for f in 2 50; do
  ./target/release/ipp bench episode --field "$f" --reps 1000 | tail -n 1
  if "$PY" -c "import pykrige" 2>/dev/null; then
    "$PY" scripts/pykrige_gs_episode.py --field "$f" --reps 20
  fi
done
