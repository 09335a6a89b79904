#!/usr/bin/env bash
# Kriging speed, side by side in one run: ipp's criterion bench, ipp's CLI
# bench and (when PyKrige is importable) PyKrige on the same task.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p ipp-runner
for n in 5 15 50; do ./target/release/ipp bench krige --points "$n" --reps 500 | tail -n 1; done
if python3 -c "import pykrige" 2>/dev/null; then python3 scripts/pykrige_bench.py; fi
cargo bench -p ipp-geostat --bench kriging
