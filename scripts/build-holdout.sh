#!/usr/bin/env bash
# The held-out dataset of the real-readings issue: the Intel Lab fields with
# 10 motes held out (configs/dataset/intel-lab-holdout.toml: StdRng(1) draws
# them), every grid kriged from the other 40 as the shipped fields are, the
# held-out motes' readings in holdout_{temperature,humidity}.npy. About 0.3 s;
# 4 MB; not committed (datasets/intel-lab-holdout/ is ignored by git).
#   IPP=PATH   the ipp binary (default: built with cargo, release)
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -z "${IPP:-}" ]]; then
  cargo build --release -q -p ipp-runner
  IPP=target/release/ipp
fi
"$IPP" dataset build --config configs/dataset/intel-lab-holdout.toml --out datasets/intel-lab-holdout
