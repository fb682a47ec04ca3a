"""Tightness of certified tau* against the exact periodic limit on the linear corpus.

Run:  /tmp/venv/bin/python benchmarks/tightness_table.py [--n 50] [--seed 20240601] [--timer elapsed]
Prints one row per loop and the summary (median and minimum tau*/exact per method).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from hai_analysis.certify import certify_linear, exact_periodic_limit, linear_corpus

METHODS = ("closed-form", "tight")


def run(n: int, seed: int, timer: str, segments: int) -> pd.DataFrame:
    rows = []
    for loop in linear_corpus(n, seed=seed):
        exact = exact_periodic_limit(loop)
        row = {"loop": loop.name, "n": loop.n_states, "m": loop.B.shape[1], "exact": exact}
        for method in METHODS:
            t0 = time.perf_counter()
            cert = certify_linear(loop, method, segments=segments, timer=timer)
            tau = cert.tau_star if cert.certified else 0.0
            row[f"{method} tau*"] = tau
            row[f"{method} ratio"] = tau / exact if np.isfinite(exact) and exact > 0 else np.nan
            row[f"{method} status"] = cert.status.value
            row[f"{method} s"] = time.perf_counter() - t0
        rows.append(row)
        print(pd.DataFrame([row]).to_string(header=not len(rows) - 1, index=False, float_format="%.4g"), flush=True)
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--timer", default="elapsed", choices=("elapsed", "remaining"))
    ap.add_argument("--segments", type=int, default=12)
    a = ap.parse_args()
    df = run(a.n, a.seed, a.timer, a.segments)
    print()
    print(f"corpus: {len(df)} loops (n={a.n} random, seed={a.seed}, + classic); tight timer={a.timer}, "
          f"segments={a.segments}")
    for method in METHODS:
        r = df[f"{method} ratio"]
        print(f"{method:12s} tau*/exact: median {r.median():.3f}  min {r.min():.3f}  max {r.max():.3f}  "
              f"certified {int((df[f'{method} status'] == 'certified').sum())}/{len(df)}  "
              f"exceeds exact: {int((r > 1).sum())}")


if __name__ == "__main__":
    main()
