"""Tightness of certified tau* against the exact periodic limit on the linear corpus, for every method.

Run:  python benchmarks/tightness_table.py [--n 50] [--seed 20240601] [--methods closed-form tight lifted]
                                            [--timeout SECONDS] [--merge]

Writes one row per loop to ``benchmarks/tightness_table_n<N>.csv`` (kept in the repository: the per-loop
output behind the README's table) and prints the summary as the README's markdown table (median, minimum
and minimum over certified loops of ``tau*/exact``, certified count, loops above the exact limit).

``--timeout`` runs every (loop, method) attempt in a forked child killed after that many seconds (status
``timeout``, counted as ratio 0 like any uncertified loop).  ``--merge`` keeps the columns of methods not
run from an existing CSV of the same corpus (so one method can be re-run alone), and the summary covers
every method in the file.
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


def _attempt(loop, method: str, timer: str, segments: int | None, timeout: float) -> tuple[float, str, float]:
    """``(tau* or 0, status, seconds)`` of one certification, in a killed-on-timeout child if ``timeout``."""
    t0 = time.perf_counter()
    if timeout > 0 and segments is None and timer == "elapsed":
        from completeness_corpus import run_attempt        # the same forked-child runner (benchmarks/ is on the path)

        res = run_attempt(loop, method, timeout, check=False)
        tau = res.get("tau_star") or 0.0
        return float(tau), res["status"], time.perf_counter() - t0
    if timeout > 0:
        raise SystemExit("--timeout needs the default --timer and --segments")
    cert = certify_linear(loop, method, segments=segments, timer=timer)
    return (cert.tau_star if cert.certified else 0.0), cert.status.value, time.perf_counter() - t0


def run(n: int, seed: int, methods, timer: str, segments: int | None, timeout: float = 0.0) -> pd.DataFrame:
    rows = []
    for loop in linear_corpus(n, seed=seed):
        exact = exact_periodic_limit(loop)
        row = {"loop": loop.name, "n": loop.n_states, "m": loop.B.shape[1], "exact": exact}
        for method in methods:
            tau, status, wall = _attempt(loop, method, timer, segments, timeout)
            row[f"{method} tau*"] = tau
            row[f"{method} ratio"] = tau / exact if np.isfinite(exact) and exact > 0 else np.nan
            row[f"{method} status"] = status
            row[f"{method} s"] = wall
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
    ap.add_argument("--timeout", type=float, default=0.0, help="seconds per attempt (0: no limit)")
    ap.add_argument("--merge", action="store_true", help="keep other methods' columns of an existing CSV")
    a = ap.parse_args()
    df = run(a.n, a.seed, a.methods, a.timer, a.segments, a.timeout)
    out = HERE / f"tightness_table_n{a.n}.csv"
    methods = list(a.methods)
    if a.merge and out.exists():
        old = pd.read_csv(out)
        if list(old["loop"]) != list(df["loop"]):
            raise SystemExit(f"--merge: {out.name} holds another corpus (loops differ); run without --merge")
        for method in METHODS:
            cols = [c for c in old.columns if c.startswith(f"{method} ")]
            if method not in methods and cols:
                df[cols] = old[cols].to_numpy()
                methods.append(method)
        methods = [m for m in METHODS if m in methods]
        df = df[["loop", "n", "m", "exact"] + [f"{m} {c}" for m in methods for c in ("tau*", "ratio", "status", "s")]]
    df.to_csv(out, index=False, float_format="%.9g")
    print(f"\ncorpus: {len(df)} loops (n={a.n} random, seed={a.seed}, + classic); tight timer={a.timer}, "
          f"segments={a.segments or 'by size'}; per-loop rows in {out.relative_to(HERE.parent)}\n")
    print(summary(df, methods))


if __name__ == "__main__":
    main()
