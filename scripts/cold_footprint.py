#!/usr/bin/env python3
"""What an ipp.kriging call has to fetch when it runs cold
(docs/benchmarks.md, "What a cold call fetches"): the cache lines of code
and data that `OrdinaryKriging(x, y, z, variogram_model="spherical")
.execute("grid", g, g)` at n = 15 (the call of scripts/bench_python_cold.py)
misses in a cache the size of one core's L2, by owner (ipp's Rust, the
Rust crates under it, CPython, libc, the libraries without debug
information: numpy's, scipy's), after the L2 was evicted (a 2 MB read) or
after a PyKrige call. Counted by valgrind's cachegrind (a simulated
cache, no prefetchers: misses are lines touched, not time), as the
difference between runs with more and fewer calls, and between runs with
and without the ipp call, so start-up and the work between calls cancel.
Also counts the call's minor page faults, natively.

usage: python scripts/cold_footprint.py [--l2 BYTES] [--lo N] [--hi N]
(needs valgrind and `pip install "./crates/python[test]"`; run from the
repository root; about three minutes on two cores.)
"""
import argparse
import collections
import os
import resource
import shutil
import subprocess
import sys
import tempfile

import numpy as np


def setup():
    import ipp.datasets
    from ipp.kriging import OrdinaryKriging
    from pykrige.ok import OrdinaryKriging as PyKrigeOK

    field = ipp.datasets.load("datasets/intel-lab").temperature[0]
    rng = np.random.default_rng(2026)
    cells = rng.choice(32 * 32, size=15, replace=False)
    x, y = (cells % 32).astype(float), (cells // 32).astype(float)
    z = field[cells // 32, cells % 32].astype(float)
    g = np.arange(32.0)
    buf = np.ones((2 << 20) // 8)

    def call():
        return OrdinaryKriging(x, y, z, variogram_model="spherical").execute("grid", g, g)

    def pykrige():
        return PyKrigeOK(x, y, z, variogram_model="spherical").execute("grid", g, g)

    return call, {"read": lambda: buf.sum(), "pykrige": pykrige}


def driver(before, with_call, reps):
    import gc

    call, between = setup()
    # Past CPython's specialisation of the call's bytecode (it rewrites
    # code objects during their first executions).
    for _ in range(50):
        call()
    for _ in range(3):
        between[before]()
        call()
    gc.collect()
    gc.disable()
    for _ in range(reps):
        between[before]()
        if with_call:
            call()
    os._exit(0)


def load(path):
    """Per (source file, function): the event counts of a cachegrind file."""
    events, costs = None, {}
    fl = fn = None
    for line in open(path):
        if line.startswith("events:"):
            events = line.split()[1:]
        elif line.startswith("fl="):
            fl = line[3:].strip()
        elif line.startswith("fn="):
            fn = line[3:].strip()
        elif line[:1].isdigit():
            v = [int(t) for t in line.split()[1:]]
            add(costs.setdefault((fl, fn), [0] * len(events)), v)  # trailing zeros may be left out
    return events, costs


def add(into, v):
    for i, x in enumerate(v):
        into[i] += x


def owner(fl):
    # Rust's by source file, whatever crate the code was inlined from.
    if fl.endswith(".rs"):
        return "Rust (ipp, pyo3, numpy, faer, pulp, std)"
    if "Python-3" in fl or "cpython" in fl.lower() or "/Python/" in fl or "/Objects/" in fl:
        return "CPython"
    if fl == "???":
        return "no debug information (numpy, scipy, ...)"
    return "libc and the loader"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--l2", type=int, default=512 * 1024, help="simulated last-level cache: one core's L2")
    ap.add_argument("--lo", type=int, default=5)
    ap.add_argument("--hi", type=int, default=25)
    ap.add_argument("--driver", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.driver:
        driver(args.driver[0], args.driver[1] == "1", int(args.driver[2]))
    if not 1 <= args.lo < args.hi:
        sys.exit(f"cold_footprint.py: --lo {args.lo} --hi {args.hi}: expected 1 <= lo < hi")

    if shutil.which("valgrind") is None:
        sys.exit("cold_footprint.py: valgrind not found (Debian: apt install valgrind)")
    call, between = setup()
    for before in ("read", "pykrige"):
        faults = []
        for _ in range(50):
            between[before]()
            a = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            call()
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - a)
        print(f"minor page faults per call after a {before}: {sum(faults) / len(faults):.2f}")

    with tempfile.TemporaryDirectory() as tmp:
        for before in ("read", "pykrige"):
            footprint(args, tmp, before)


def footprint(args, tmp, before):
    """Runs the four cachegrind drivers for `before` and prints its tables."""
    runs = {}
    procs = []
    for with_call in ("0", "1"):
        for reps in (args.lo, args.hi):
            out = f"{tmp}/cg.{before}.{with_call}.{reps}"
            runs[(with_call, reps)] = out
            procs.append(subprocess.Popen(
                ["valgrind", "--tool=cachegrind", "--cache-sim=yes", f"--LL={args.l2},16,64",
                 f"--cachegrind-out-file={out}", sys.executable, __file__, "--driver", before, with_call, str(reps)],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                # OpenBLAS's idle threads spin (PyKrige's solves), counted
                # by valgrind as if on the call's path; string hashes
                # fixed, so that every run has the same dict layouts.
                env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}))
    failed = [out for p, out in zip(procs, runs.values()) if p.wait() != 0]
    if failed:
        sys.exit(f"cold_footprint.py: valgrind failed for {', '.join(failed)} "
                 "(run that driver by hand to see why)")
    loaded = {k: load(v) for k, v in runs.items()}
    events = loaded[("1", args.hi)][0]
    keys = set().union(*(c for _, c in loaded.values()))
    span = args.hi - args.lo

    def per_call(k):
        def at(w, r):
            c = loaded[(w, r)][1].get(k)
            return c if c is not None else [0] * len(events)
        return [((a - b) - (c - d)) / span for a, b, c, d in
                zip(at("1", args.hi), at("1", args.lo), at("0", args.hi), at("0", args.lo))]

    cost = {k: per_call(k) for k in keys}
    ev = {e: i for i, e in enumerate(events)}
    groups = collections.defaultdict(lambda: [0.0] * len(events))
    for (fl, fn), v in cost.items():
        add(groups[owner(fl or "???")], v)
    total = [sum(g[i] for g in groups.values()) for i in range(len(events))]
    print(f"\nAfter a {before} (per call; cache lines of 64 B missed in a {args.l2 // 1024} KiB cache):\n")
    print("| owner | instructions | L1i misses | code lines | data lines |")
    print("| --- | --- | --- | --- | --- |")
    for name, g in sorted(groups.items(), key=lambda kv: -kv[1][ev["ILmr"]]) + [("all", total)]:
        data = g[ev["DLmr"]] + g[ev["DLmw"]]
        print(f"| {name} | {g[ev['Ir']]:.0f} | {g[ev['I1mr']]:.0f} | {g[ev['ILmr']]:.0f} | {data:.0f} |")
    rust = collections.defaultdict(lambda: [0.0] * len(events))
    for (fl, fn), v in cost.items():
        if owner(fl or "???").startswith("Rust"):
            add(rust[fn], v)
    touched = sum(1 for v in rust.values() if v[ev["ILmr"]] >= 0.5)
    print(f"\nRust functions with code lines missed: {touched}; the ten with most (code, data lines):")
    for fn, v in sorted(rust.items(), key=lambda kv: -kv[1][ev["ILmr"]])[:10]:
        print(f"  {v[ev['ILmr']]:6.0f} {v[ev['DLmr']] + v[ev['DLmw']]:6.0f}  {fn[:100]}")
    libc = sorted(((fn, v) for (fl, fn), v in cost.items() if owner(fl or "???").startswith("libc")),
                  key=lambda kv: -(kv[1][ev["DLmr"]] + kv[1][ev["DLmw"]]))[:3]
    print("libc's most data lines: " + ", ".join(f"{fn} {v[ev['DLmr']] + v[ev['DLmw']]:.0f}" for fn, v in libc))


if __name__ == "__main__":
    main()
