"""Tightness of certified tau* against the exact periodic limit on the linear corpus, for every method.

Run:  python benchmarks/tightness_table.py [--n 50] [--seed 20240601] [--methods closed-form tight lifted]

Writes one row per loop to ``benchmarks/tightness_table_n<N>.csv`` (kept in the repository: the per-loop
output behind the README's table) and prints the summary as the README's markdown table (median, minimum
and minimum over certified loops of ``tau*/exact``, certified count, loops above the exact limit).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hai_analysis.certify import certify_linear, exact_periodic_limit, linear_corpus

METHODS = ("closed-form", "tight", "lifted")
HERE = Path(__file__).resolve().parent


def run(n: int, seed: int, methods, timer: str, segments: int | None) -> pd.DataFrame:
    rows = []
    for loop in linear_corpus(n, seed=seed):
        exact = exact_periodic_limit(loop)
        row = {"loop": loop.name, "n": loop.n_states, "m": loop.B.shape[1], "exact": exact}
        for method in methods:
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


def summary(df: pd.DataFrame, methods) -> str:
    """The README's markdown table (an uncertified loop counts as ratio 0)."""
    lines = ["| method | median | min | min over certified | certified | above exact | median time |",
             "|---|---|---|---|---|---|---|"]
    for method in methods:
        r = df[f"{method} ratio"]
        ok = df[f"{method} status"] == "certified"
        lines.append(f"| {method} | {r.median():.3f} | {r.min():.3f} | "
                     f"{(r[ok].min() if ok.any() else float('nan')):.3f} | {int(ok.sum())}/{len(df)} | "
                     f"{int((r > 1).sum())} | {df[f'{method} s'].median():.1f} s |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--timer", default="elapsed", choices=("elapsed", "remaining"))
    ap.add_argument("--segments", type=int, default=None,
                    help="tight method's grid (default: by size, 12 segments up to 24 reduced rows)")
    a = ap.parse_args()
    df = run(a.n, a.seed, a.methods, a.timer, a.segments)
    out = HERE / f"tightness_table_n{a.n}.csv"
    df.to_csv(out, index=False, float_format="%.9g")
    print(f"\ncorpus: {len(df)} loops (n={a.n} random, seed={a.seed}, + classic); tight timer={a.timer}, "
          f"segments={a.segments or 'by size'}; per-loop rows in {out.relative_to(HERE.parent)}\n")
    print(summary(df, a.methods))


if __name__ == "__main__":
    main()
