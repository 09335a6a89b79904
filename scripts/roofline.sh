#!/usr/bin/env bash
# The roofline table of docs/benchmarks.md: each stage of "fit a spherical
# variogram, predict the grid" (n = 5, 15, 50 on 32 x 32; n = 1000 on
# 200 x 200) with its operation count, its bound at this machine's
# measured rates (scripts/fma_peak.c: FMA peak, square-root throughput,
# bandwidth), the measured time and the fraction of the bound; and, with a
# Python that has ipp installed, the Python layer's own cost.
#
# Usage: scripts/roofline.sh [python-with-ipp] [threads]
# (threads: the split prediction's, default 2.) Needs gcc. Prints Markdown.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-}
T=${2:-2}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
gcc -O3 -march=native -funroll-all-loops scripts/fma_peak.c -o "$tmp/fma"
"$tmp/fma" > "$tmp/bounds0" 2>/dev/null
cargo build --release -q -p ipp-geostat --example stages
# The peak is read again after each case (bounds1, bounds2, ...): on a
# shared host it drifts by tens of percent within minutes (one session read
# 40 to 68 double FMA per ns within the hour), and every reading's best is
# the bound below.
i=0
for c in "5 32 4000" "15 32 4000" "50 32 2000" "1000 200 20"; do
  # shellcheck disable=SC2086
  RAYON_NUM_THREADS=$T ./target/release/examples/stages $c >> "$tmp/stages"
  i=$((i + 1))
  "$tmp/fma" > "$tmp/bounds$i" 2>/dev/null
done
if [ -n "$PY" ] && "$PY" -c "import ipp.kriging" 2>/dev/null; then
  "$PY" - > "$tmp/python" <<'PY'
import json, time
import numpy as np
from ipp import _ipp
from ipp.kriging import OrdinaryKriging
def med2(f, g, reps=2000):
    # Both calls alternately in one loop, so that the host's drift between
    # minutes falls on both (two separate medians, minutes apart, once
    # gave a negative Python layer); medians of each, and of the
    # differences of adjacent pairs.
    for _ in range(200):
        f(); g()
    tf, tg, dd = [], [], []
    for _ in range(reps):
        s = time.perf_counter(); f(); a = time.perf_counter() - s
        s = time.perf_counter(); g(); b = time.perf_counter() - s
        tf.append(a); tg.append(b); dd.append(a - b)
    m = lambda t: sorted(t)[len(t) // 2]
    return m(tf), m(tg), m(dd)
rng = np.random.default_rng(0)
g = np.arange(32.0)
for n in (5, 15, 50):
    cells = rng.choice(1024, size=n, replace=False)
    x, y = (cells % 32).astype(float), (cells // 32).astype(float)
    z = 20 + 2 * np.sin(x / 6) * np.cos(y / 7) + 0.05 * x
    whole, raw, layer = med2(
        lambda: OrdinaryKriging(x, y, z, variogram_model="spherical").execute("grid", g, g),
        lambda: _ipp.OrdinaryKriging(x, y, z, "spherical", None, 6, 1.0, 0.0, True).grid(g, g, None),
    )
    print(json.dumps({"n": n, "whole_us": whole * 1e6, "rust_us": raw * 1e6, "layer_us": layer * 1e6}))
PY
fi
# Each rate is the best of the readings (before the stages and after each
# case): a low reading flatters every fraction below (one run here read
# 23.2 before the stages and 25.7 a minute later).
python3 - "$tmp"/bounds[0-9]* > "$tmp/bounds" <<'PY'
import sys
reads = [dict(l.split() for l in open(f)) for f in sys.argv[1:]]
for k in reads[0]:
    print(k, max(float(r[k]) for r in reads if k in r))
PY
python3 - "$tmp/bounds" "$tmp/stages" "$tmp/python" "$T" <<'PY'
import json, os, sys
bounds = dict(l.split() for l in open(sys.argv[1]))
fma = float(bounds.get("zmm_fma_per_ns", bounds["ymm_fma_per_ns"]))
sqrt = float(bounds["ymm_sqrt_per_ns"])
threads = int(sys.argv[4])
rows = [json.loads(l) for l in open(sys.argv[2])]
py = {}
if os.path.exists(sys.argv[3]):
    py = {d["n"]: d for d in map(json.loads, open(sys.argv[3]))}
print(f"Bounds (one core): {fma:.2f} double FMA per ns, {sqrt:.3f} square roots per ns, "
      f"{float(bounds['mem_read_gb_s']):.1f} GB/s from memory, {float(bounds['l2_read_gb_s']):.1f} GB/s from L2; "
      f"the split prediction on {threads} threads.\n")
print("| n, grid | stage | operations | bound | measured (median / best round) | fraction of the bound (best) |")
print("| --- | --- | --- | --- | --- | --- |")
for r in rows:
    stage, us, best, ops = r["stage"], r["median_us"], r["min_us"], r["ops"]
    bound = None
    if r["unit"] == "multiply-adds":
        # Called from outside rayon's pool (stages runs on its main
        # thread), the model splits a prediction from 2^20 multiply-adds
        # (kriging.rs: PARALLEL_WORK).
        split = "split" in stage or ("auto" in stage and ops >= 2**20)
        cores = threads if split else 1
        bound = ops / (fma * cores) / 1e3
    elif r["unit"] == "pairs":
        bound = ops / sqrt / 1e3  # one square root per pair (its distance)
    opstr = f"{ops:,.0f} {r['unit']}" if r["unit"] != "-" else "-"
    b = f"{bound:,.2f} us" if bound is not None else "-"
    frac = f"{100 * bound / best:.0f}%" if bound is not None else "-"
    print(f"| {r['n']}, {r['grid']} x {r['grid']} | {stage} | {opstr} | {b} | {us:,.2f} / {best:,.2f} us | {frac} |")
    if stage.startswith("fit + grid") and r["n"] in py:
        d = py[r["n"]]
        print(f"| {r['n']}, {r['grid']} x {r['grid']} | Python layer (whole call {d['whole_us']:.1f} us, "
              f"the extension's {d['rust_us']:.1f} us, timed alternately; median difference) | - | - | {d['layer_us']:.2f} us | - |")
PY
