#!/usr/bin/env python3
"""SciPy's side of the dissimilar-pair exact EMD benches (`emd exact dissimilar NAME N` in
benches/ops/emd.rs): reads the clouds the bench wrote (`DIR/NAME_N_{x,y}.npy`, float32 [N, 3]),
times `linear_sum_assignment(cdist(x, y))` (Euclidean cost in float64, as refbench.py's `emd`)
and writes `OUT/results_emdpairs_t<threads>.json` in refbench.py's result layout.

    python emd_pairs.py --pairs DIR --data OUT [--runs R] [--threads T]

SciPy's assignment is single-threaded; --threads is recorded only, so the file sits beside the
refbench results of the same run.
"""
import argparse
import glob
import json
import os
import platform
import re
import time

import numpy as np
import scipy
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist


def bench(fn, runs, warmup):
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    ts = np.array(ts)
    return {"median_ms": float(np.median(ts)), "min_ms": float(ts.min()), "max_ms": float(ts.max()),
            "runs": int(runs), "warmup": int(warmup)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    cases = []
    for fx in sorted(glob.glob(os.path.join(a.pairs, "*_x.npy"))):
        m = re.match(r"(.+)_(\d+)_x\.npy$", os.path.basename(fx))
        if not m:
            continue
        name, n = m.group(1), int(m.group(2))
        x = np.load(fx).astype(np.float64)
        y = np.load(fx[: -len("_x.npy")] + "_y.npy").astype(np.float64)
        c = cdist(x, y)
        r, col = linear_sum_assignment(c)
        first = bench(lambda: linear_sum_assignment(cdist(x, y)), 1, 0)["median_ms"]
        runs = a.runs if first < 10000 else 3
        total = bench(lambda: linear_sum_assignment(cdist(x, y)), runs, 0)
        cases.append({"pair": name, "N": n, "value_sum": float(c[r, col].sum()), "total": total})
        print(f"# {name} N={n}: {total['median_ms']:.1f} ms", flush=True)
    env = {"scipy": scipy.__version__, "numpy": np.__version__, "python": platform.python_version(),
           "torch": "", "nproc": os.cpu_count()}
    result = {"cmd": "emdpairs", "definition": "cdist (Euclidean, float64) + linear_sum_assignment",
              "cases": cases, "env": env}
    os.makedirs(a.data, exist_ok=True)
    with open(os.path.join(a.data, f"results_emdpairs_t{a.threads or os.cpu_count()}.json"), "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
