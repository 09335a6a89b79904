#!/usr/bin/env python3
"""Times PyKrige 1.7.3 on the same task as `ipp bench krige` (fit a spherical
variogram + predict the 32x32 grid) at n = 5, 15, 50, for the ratio table.
Optional: needs `pip install pykrige==1.7.3`; nothing in the build needs Python."""
import time, numpy as np, statistics, sys
from pykrige.ok import OrdinaryKriging
rng=np.random.default_rng(0)
g=np.arange(32.0)
def field(x,y): return 20+2*np.sin(x/6)*np.cos(y/7)+0.05*x-0.03*y
for n in (5,15,50):
    cells=rng.permutation(1024)[:n]; x=(cells%32).astype(float); y=(cells//32).astype(float); z=field(x,y)
    ts=[]
    for r in range(200):
        t=time.perf_counter(); ok=OrdinaryKriging(x,y,z,variogram_model='spherical'); m,v=ok.execute('grid',g,g); ts.append((time.perf_counter()-t)*1e6)
    print(n, round(statistics.median(ts),1))
