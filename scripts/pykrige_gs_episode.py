#!/usr/bin/env python3
"""The GS episode of `ipp bench episode` in Python with PyKrige 1.7.3: seeds
(1,1), (2,2), (3,3), then 12 samples at the unvisited cell of largest
kriging variance + N(0, 1e-12) noise, spherical OK refitted on all samples
after every sample and the 32x32 grid predicted. Prints one JSON line.

Optional tooling (pip install pykrige==1.7.3); nothing in the build needs it.
usage: scripts/pykrige_gs_episode.py [--field K] [--reps R] [--dataset DIR]
"""
import argparse
import json
import statistics
import time

import numpy as np
from pykrige.ok import OrdinaryKriging

ap = argparse.ArgumentParser()
ap.add_argument("--dataset", default="datasets/intel-lab")
ap.add_argument("--field", type=int, default=0)
ap.add_argument("--reps", type=int, default=10)
args = ap.parse_args()
truth = np.load(f"{args.dataset}/temperature.npy")[args.field]  # [y, x]
g = np.arange(32.0)


def episode(rng):
    cells = [(1, 1), (2, 2), (3, 3)]
    rmse = None
    while True:
        xs = np.array([c[0] for c in cells], float)
        ys = np.array([c[1] for c in cells], float)
        zs = np.array([truth[c[1], c[0]] for c in cells])
        ok = OrdinaryKriging(xs, ys, zs, variogram_model="spherical")
        mean, var = ok.execute("grid", g, g)
        rmse = float(np.sqrt(np.mean((np.asarray(mean) - truth) ** 2)))
        if len(cells) == 15:
            return rmse
        kv = np.asarray(var) + rng.normal(0.0, 1e-6, size=(32, 32))
        for (x, y) in cells:
            kv[y, x] = -np.inf
        y, x = np.unravel_index(np.argmax(kv), kv.shape)
        cells.append((int(x), int(y)))


times = []
for rep in range(args.reps):
    rng = np.random.default_rng(rep)
    t = time.perf_counter()
    episode(rng)
    times.append((time.perf_counter() - t) * 1e6)
print(json.dumps({"method": "GS", "field": args.field, "median_us": statistics.median(times), "implementation": "PyKrige"}))
