#!/usr/bin/env python3
"""The Python package's benchmarks (docs/python.md, docs/benchmarks.md),
measured side by side in one run, interleaved rep by rep:

1. Kriging from Python: `ipp.kriging.OrdinaryKriging(x, y, z,
   variogram_model="spherical").execute("grid", gx, gy)` against PyKrige
   1.7.3's same call, n = 5, 15, 50 samples at distinct cells of the shipped
   Intel Lab field 0, on the 32 x 32 grid (fit + predict, as an episode's
   refit).
2. Environment steps: `ipp.env.PlannerSelectionEnv` (RL-21's actions, the
   paper's hallucination reward, random actions) against the Python port's
   per-step work as it is quoted (four PyKrige refits per step: the
   hallucination reward tries both actions, each a fit and a grid
   prediction, plus the kriged map and variance the next choice reads),
   timed here with PyKrige on episodes of 4..15 samples of the same field.

usage: python scripts/bench_python.py [--reps R] [--steps S]
(needs `pip install "./crates/python[env]" pykrige==1.7.3`; run from the
repository root.) Prints a Markdown table.
"""
import argparse
import statistics
import time

import numpy as np
from pykrige.ok import OrdinaryKriging as PyKrigeOK

import ipp.datasets
import ipp.env
from ipp.kriging import OrdinaryKriging as IppOK

ap = argparse.ArgumentParser()
ap.add_argument("--reps", type=int, default=200)
ap.add_argument("--steps", type=int, default=1200)
args = ap.parse_args()

field = ipp.datasets.load("datasets/intel-lab").temperature[0]
g = np.arange(32.0)
rng = np.random.default_rng(2026)


def sample(n):
    cells = rng.choice(32 * 32, size=n, replace=False)
    x, y = (cells % 32).astype(float), (cells // 32).astype(float)
    return x, y, field[cells // 32, cells % 32].astype(float)


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


print("| task | ipp (Python) | PyKrige 1.7.3 / Python port | ratio |")
print("| --- | --- | --- | --- |")
for n in (5, 15, 50):
    x, y, z = sample(n)
    ti, tp = [], []

    def ours():
        return IppOK(x, y, z, variogram_model="spherical").execute("grid", g, g)

    def theirs():
        return PyKrigeOK(x, y, z, variogram_model="spherical").execute("grid", g, g)

    # Interleaved: each ipp call follows a PyKrige call (cold caches), as
    # in a script that does other work between calls.
    for _ in range(args.reps):
        ti.append(timed(ours))
        tp.append(timed(theirs))
    # Back to back: the same calls in runs of one kind (warm caches), as
    # in a loop of refits.
    bi = [timed(ours) for _ in range(args.reps)]
    bp = [timed(theirs) for _ in range(args.reps)]
    mi, mp = statistics.median(ti), statistics.median(tp)
    wi, wp = statistics.median(bi), statistics.median(bp)
    print(f"| n = {n}, fit + 32 x 32 grid, interleaved | {mi * 1e6:.0f} us | {mp * 1e6:.0f} us | {mp / mi:.0f}x |")
    print(f"| n = {n}, fit + 32 x 32 grid, back to back | {wi * 1e6:.0f} us | {wp * 1e6:.0f} us | {wp / wi:.0f}x |")

env = ipp.env.PlannerSelectionEnv(dataset="datasets/intel-lab", actions=(2, 1))
actions = np.random.default_rng(0)
steps, t_env = 0, 0.0
env.reset(seed=0)
t0 = time.perf_counter()
while steps < args.steps:
    _, _, done, _, _ = env.step(int(actions.integers(2)))
    steps += 1
    if done:
        env.reset()
t_env = (time.perf_counter() - t0) / steps

port = []
for _ in range(max(1, args.steps // 60)):
    for t in range(4, 16):  # an episode's decisions: 4..15 samples
        x, y, z = sample(t)
        port.append(timed(lambda: [PyKrigeOK(x, y, z, variogram_model="spherical").execute("grid", g, g)
                                   for _ in range(4)]))
t_port = statistics.mean(port)
print(f"| env step (RL-21, hallucination reward) | {t_env * 1e3:.3f} ms ({1 / t_env:.0f} steps/s) "
      f"| {t_port * 1e3:.2f} ms ({1 / t_port:.0f} steps/s; quoted: 13.5 ms) | {t_port / t_env:.0f}x |")
