#!/usr/bin/env bash
# A long fuzz campaign of every reader (crates/experiment/tests/fuzz.rs):
# CASES random edits of a valid file per reader (default 100000; CI runs
# 24), each must give Ok or a one-line error, never a panic. Prints the
# cases and the wall time.
#   scripts/fuzz.sh            # 100000 cases per reader
#   CASES=5000 scripts/fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/.."
CASES="${CASES:-100000}"
start=$(date +%s)
PROPTEST_CASES="$CASES" cargo test --release -p ipp-experiment --test fuzz -- --test-threads 2
echo "fuzz: 11 readers x $CASES cases in $(( $(date +%s) - start )) s"
