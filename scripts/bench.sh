#!/usr/bin/env bash
# Kriging speed side by side in one run: `ipp bench krige` and, when PyKrige
# is importable, PyKrige on the very same point sets; then the criterion
# bench. Usage: scripts/bench.sh [python]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-python3}
cargo build --release -q -p ipp-runner
tmp=$(mktemp -d)
for n in 5 15 50; do
  ./target/release/ipp bench krige --points "$n" --reps 2000 --save-points "$tmp/points_$n.json" | tail -n 1
done
if "$PY" -c "import pykrige" 2>/dev/null; then
  "$PY" scripts/pykrige_bench.py "$tmp"/points_5.json "$tmp"/points_15.json "$tmp"/points_50.json
fi
rm -rf "$tmp"
cargo bench -p ipp-geostat --bench kriging
