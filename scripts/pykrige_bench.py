#!/usr/bin/env python3
"""Times PyKrige 1.7.3 on exactly the task of `ipp bench krige`: fit a
spherical variogram and predict the 32x32 grid, on point sets saved by
`ipp bench krige --save-points FILE`. Prints one JSON line per file.

Optional tooling: needs `pip install pykrige==1.7.3`; nothing in the build
or the tests needs Python.

usage: scripts/pykrige_bench.py [--reps R] [--grid NX[xNY]] [--neighbors K] points_5.json ...
(--grid: the grid `ipp bench krige --grid` predicted; default 32x32.
--neighbors K: `n_closest_points=K` with the "loop" backend, PyKrige's
moving window, as `ipp bench krige --neighbors K`. The JSON line adds the
process's peak resident memory so far, in MB.)
"""
import argparse
import json
import statistics
import time

import numpy as np
from pykrige.ok import OrdinaryKriging

ap = argparse.ArgumentParser()
ap.add_argument("--reps", type=int, default=200)
ap.add_argument("--grid", default="32x32")
ap.add_argument("--neighbors", type=int, default=None)
ap.add_argument("files", nargs="+")
args = ap.parse_args()
nx, _, ny = args.grid.partition("x")
gx, gy = np.arange(float(nx)), np.arange(float(ny or nx))
for path in args.files:
    with open(path) as f:
        d = json.load(f)
    x, y, z = (np.asarray(d[k], dtype=float) for k in ("xs", "ys", "zs"))
    times = []
    for _ in range(args.reps):
        t = time.perf_counter()
        ok = OrdinaryKriging(x, y, z, variogram_model="spherical")
        if args.neighbors is None:
            ok.execute("grid", gx, gy)
        else:
            ok.execute("grid", gx, gy, backend="loop", n_closest_points=args.neighbors)
        times.append((time.perf_counter() - t) * 1e6)
    import resource
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"points": len(x), "neighbors": args.neighbors, "grid": [len(gx), len(gy)], "median_us": statistics.median(times), "peak_mb": round(peak_mb)}))
