#!/usr/bin/env bash
# The distance price lambda of configs/rl/beyond/*-l005.toml, from the train
# split only (configs/beyond-lambda.toml): the slope of the chord between
# LS-1 and LS-2 in the improvement reward's units,
#   lambda = mean over episodes of (RMSE_LS-1 - RMSE_LS-2) / RMSE_seeds
#          / mean over episodes of (distance_LS-2 - distance_LS-1) / diagonal,
# final values after the budget, the same episode (field, run) for both.
# At that price LS-1 and LS-2 earn the same return on average, so a
# selector gains only where it beats the chord between them.
#   IPP=PATH   the ipp binary (default: built with cargo, release)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/beyond-lambda
if [[ -z "${IPP:-}" ]]; then
  cargo build --release -q -p ipp-runner
  IPP=target/release/ipp
fi
"$IPP" eval --config configs/beyond-lambda.toml --out "$OUT" > /dev/null
# steps.csv: method,field,run,step,x,y,rmse,distance; the grid is 32 x 32.
awk -F, -v diag="$(awk 'BEGIN{print sqrt(31*31*2)}')" '
  NR == 1 { next }
  { k = $2 "," $3 }
  $4 == 3 { seeds[k] = $7 }
  $4 == 15 && $1 == "LS-1" { r1[k] = $7; d1[k] = $8 }
  $4 == 15 && $1 == "LS-2" { r2[k] = $7; d2[k] = $8 }
  END {
    for (k in r1) { n++; g += (r1[k] - r2[k]) / seeds[k]; d += (d2[k] - d1[k]) / diag }
    printf "episodes %d: LS-2 gains %.4f of the RMSE after the seeds over LS-1 for %.3f more diagonals: lambda = %.4f\n", n, g / n, d / n, g / d
  }' "$OUT/steps.csv"
