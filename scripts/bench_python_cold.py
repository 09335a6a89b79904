#!/usr/bin/env python3
"""What a cold ipp.kriging call pays (docs/benchmarks.md, "From Python:
the cold call"): each stage of `OrdinaryKriging(x, y, z,
variogram_model="spherical").execute("grid", g, g)` at n = 15 (samples at
distinct cells of Intel Lab field 0, the 32 x 32 grid, as
scripts/bench_python.py), timed warm and after other work between calls:
reading 1, 4, 16 or 64 MB (evicting the caches up to L3), a PyKrige call,
a burst of allocations (numpy's, freed: the allocator's state), a 5 ms
sleep (the core idle). Medians of --reps calls, microseconds.

usage: python scripts/bench_python_cold.py [--reps R]
(needs `pip install "./crates/python[test]"`; run from the repository root.)
"""
import argparse
import time

import numpy as np
from pykrige.ok import OrdinaryKriging as PyKrigeOK

import ipp.datasets
from ipp import _ipp
from ipp.kriging import OrdinaryKriging

ap = argparse.ArgumentParser()
ap.add_argument("--reps", type=int, default=150)
args = ap.parse_args()

field = ipp.datasets.load("datasets/intel-lab").temperature[0]
rng = np.random.default_rng(2026)
cells = rng.choice(32 * 32, size=15, replace=False)
x, y = (cells % 32).astype(float), (cells // 32).astype(float)
z = field[cells // 32, cells % 32].astype(float)
g = np.arange(32.0)
model = _ipp.OrdinaryKriging(x, y, z, "spherical", None, 6, 1.0, 0.0, True)
params = list(model.variogram_model_parameters)
wrapped = OrdinaryKriging(x, y, z, variogram_model="spherical")
flat = np.zeros(1024)
bufs = {mb: np.ones((mb << 20) // 8) for mb in (1, 4, 16, 64)}

stages = [
    ("whole call (Python)", lambda: OrdinaryKriging(x, y, z, variogram_model="spherical").execute("grid", g, g)),
    ("Rust: fit + factor", lambda: _ipp.OrdinaryKriging(x, y, z, "spherical", None, 6, 1.0, 0.0, True)),
    ("Rust: factor (given variogram)", lambda: _ipp.OrdinaryKriging(x, y, z, "spherical", params, 6, 1.0, 0.0, True)),
    ("Rust: grid prediction", lambda: model.grid(g, g, None)),
    ("Python constructor (with the Rust fit + factor)", lambda: OrdinaryKriging(x, y, z, variogram_model="spherical")),
    ("Python execute (with the grid prediction)", lambda: wrapped.execute("grid", g, g)),
    ("Python: two masked views", lambda: (flat.reshape(32, 32).view(np.ma.MaskedArray),
                                          flat.reshape(32, 32).view(np.ma.MaskedArray))),
    ("Python: a no-op call", lambda: None),
]


def spin(seconds=0.005):
    # Time on this core touching almost nothing: what time alone costs.
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def alloc():
    junk = [np.empty(20000) for _ in range(200)]
    del junk


between = [("warm", None)] + [(f"{mb} MB read", (lambda b=b: b.sum())) for mb, b in bufs.items()] + [
    ("PyKrige call", lambda: PyKrigeOK(x, y, z, variogram_model="spherical").execute("grid", g, g)),
    ("allocations", alloc),
    ("5 ms sleep", lambda: time.sleep(0.005)),
    ("5 ms spin", spin),
]

print("| stage | " + " | ".join(name for name, _ in between) + " |")
print("| --- |" + " --- |" * len(between))
for name, f in stages:
    row = []
    for _, before in between:
        ts = []
        for _ in range(args.reps):
            if before is not None:
                before()
            t = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t)
        ts.sort()
        row.append(f"{ts[len(ts) // 2] * 1e6:.1f}")
    print(f"| {name} | " + " | ".join(row) + " |")

print()
print("| spin before each call | whole call, median | p10 | p90 |")
print("| --- | --- | --- | --- |")
whole = stages[0][1]
for gap in (0.0, 1e-4, 3e-4, 1e-3, 2e-3, 5e-3, 2e-2):
    ts = []
    for _ in range(args.reps):
        spin(gap)
        t = time.perf_counter()
        whole()
        ts.append(time.perf_counter() - t)
    ts.sort()
    q10, q50, q90 = (f"{ts[int(f * (len(ts) - 1))] * 1e6:.1f}" for f in (0.1, 0.5, 0.9))
    print(f"| {gap * 1e3:g} ms | {q50} | {q10} | {q90} |")
