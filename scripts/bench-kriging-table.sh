#!/usr/bin/env bash
# The kriging issue's benchmark table: ipp-geostat beside PyKrige 1.7.3 on
# the very same point sets, one after the other in one run, time (median
# of the reps) and peak resident memory of each process (/usr/bin/time).
# Rows: n = 50 on 32 x 32 (global, samples on nodes), n = 1000 on
# 200 x 200 (global, then k = 20 nearest against PyKrige's loop backend
# with n_closest_points = 20) and n = 10 000 on 500 x 500 with k = 20
# (scattered samples). Every task is "fit a spherical variogram, predict
# the grid". Prints a Markdown table.
#
# Usage: scripts/bench-kriging-table.sh [python-with-pykrige] [threads]
# (python: default python3; it needs `pip install pykrige==1.7.3`.
# threads: ipp's threads, default 2.)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-python3}
T=${2:-2}
"$PY" -c "import pykrige" || { echo "needs PyKrige: $PY -m pip install pykrige==1.7.3" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "needs /usr/bin/time (Debian: apt install time)" >&2; exit 2; }
cargo build --release -q -p ipp-runner
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
json() { "$PY" -c "import json,sys; print(json.loads(sys.stdin.read().strip().splitlines()[-1])['median_us'])"; }
echo "| n | grid | kriging | ipp ($T threads) | ipp peak | PyKrige 1.7.3 | PyKrige peak | PyKrige / ipp |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
row() { # n grid k(or -) ipp_reps py_reps scattered(0/1)
  local n=$1 grid=$2 k=$3 ireps=$4 preps=$5 sc=$6
  local extra=() pextra=()
  [ "$k" != - ] && extra+=(--neighbors "$k") && pextra+=(--neighbors "$k")
  [ "$sc" = 1 ] && extra+=(--scattered)
  local pts="$tmp/p_${n}_${grid}.json"
  /usr/bin/time -f %M -o "$tmp/ipp.mem" ./target/release/ipp bench krige --points "$n" --grid "$grid" \
    --threads "$T" --reps "$ireps" --save-points "$pts" "${extra[@]}" > "$tmp/ipp.out"
  local ius; ius=$(json < "$tmp/ipp.out")
  /usr/bin/time -f %M -o "$tmp/py.mem" "$PY" scripts/pykrige_bench.py --reps "$preps" --grid "$grid" \
    "${pextra[@]}" "$pts" > "$tmp/py.out"
  local pus; pus=$(json < "$tmp/py.out")
  "$PY" - "$n" "$grid" "$k" "$ius" "$(cat "$tmp/ipp.mem")" "$pus" "$(cat "$tmp/py.mem")" <<'PY'
import sys
n, grid, k, ius, imem, pus, pmem = sys.argv[1:]
ius, pus = float(ius), float(pus)
t = lambda us: f"{us:.1f} us" if us < 1e4 else (f"{us / 1e3:.1f} ms" if us < 1e6 else f"{us / 1e6:.2f} s")
mb = lambda kb: f"{int(kb) / 1024:.0f} MB"
how = "global" if k == "-" else f"k = {k}"
print(f"| {n} | {grid} | {how} | {t(ius)} | {mb(imem)} | {t(pus)} | {mb(pmem)} | {pus / ius:.1f}x |")
PY
}
row 50 32x32 - 2000 200 0
row 1000 200x200 - 3 1 1
row 1000 200x200 20 20 1 1
row 10000 500x500 20 3 1 1
