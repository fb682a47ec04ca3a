"""Issue 8 "completeness": certification rate on a seeded corpus of stable loops with 2-30 states,
including badly scaled variants; never above the exact periodic limit.

Run::

    nice -n 5 .venv/bin/python benchmarks/completeness_corpus.py            # full corpus (see the .md)
    .venv/bin/python benchmarks/completeness_corpus.py --quick --out /tmp/q # 6 small loops, a smoke test

Corpus (seed ``--seed``): the two classic loops and 58 random LQR loops with 2-8 states
(:func:`~hai_analysis.certify.random_loop`, 1-3 inputs), 25 with 9-16 states (1-4 inputs), 15 with
17-30 states (1-8 inputs): 100 base loops.  A seeded subset of ``--scaled`` base loops (spread over
the three size bands) gets badly scaled variants: time-scaled ``A, B -> s A, s B`` for
``s`` in 1e-6, 1e-3, 1e3, 1e6 (the exact limit scales by ``1/s``) and coordinate-scaled
``(T^-1 A T, T^-1 B, K, C T)`` with ``T = diag(10^u)``, ``u`` a random permutation of points spanning
[-3, 3] (``coord-1e3``) and [-6, 6] (``coord-1e6``) (the exact limit is unchanged).  ``exact_ref`` is the
base loop's exact limit carried through the scaling (mathematically equal to the variant's).

Methods: the closed form on every loop; the tight method on every loop whose reduced SDP has at
most 24 rows (in a seeded random order, each solve under ``--tight-timeout`` and all of them under
``--tight-budget``: what the budget leaves is recorded "skipped (budget)"), and on at most
``--big-tight`` loops of 25-40 rows (the others "skipped (cost)"); lifted (``--methods ... lifted``) on
every loop (at most ``LIFTED_MAX_STATES`` states; ``--resume --methods lifted`` keeps the other methods'
rows).  Every certified certificate is rechecked by :func:`~hai_analysis.certify.verify`.  Each attempt
runs in a forked child with a wall-time limit: a child that raises anything but ParameterError is a
"crash" (message and traceback recorded), one that dies is a "crash" too, one that runs out of time a
"timeout".

Output: one row per (loop, method) in ``completeness_corpus.csv`` and the summary in
``completeness_corpus.md``, both rewritten atomically after every attempt (a killed run keeps what it
did; ``--resume`` continues it).  Nothing here asserts a timing.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import math
import multiprocessing as mp
import os
import platform
import shlex
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hai_analysis._errors import ParameterError
from hai_analysis.certify import LinearLoop, certify_linear, classic_loops, exact_periodic_limit, random_loop, verify
from hai_analysis.certify.linear._tight import TIGHT_FULL_GRID_MAX_ROWS, TIGHT_MAX_ROWS, reduced_rows

HERE = Path(__file__).resolve().parent
METHODS = ("closed-form", "tight", "lifted")
#: (band, number of loops, state range, largest input count).
BANDS = (("2-8", 60, (2, 8), 3), ("9-16", 25, (9, 16), 4), ("17-30", 15, (17, 30), 8))
TIME_SCALES = (1e-6, 1e-3, 1e3, 1e6)
#: Coordinate scalings: name -> half-width of the exponent range of T's diagonal.
COORD_SCALES = {"coord-1e3": 3.0, "coord-1e6": 6.0}
LIFTED_MAX_STATES = 30
#: A certificate may exceed the exact limit carried from the base loop by this relative amount (rounding of
#: the variant's own exact limit) before it counts as "above exact_ref"; against the variant's own computed
#: exact limit the test is strict.
REF_REL_TOL = 1e-9
FIELDS = ("loop", "band", "kind", "base", "scale", "n", "m", "rows", "norm_A", "norm_B", "exact", "exact_ref",
          "method", "status", "tau_star", "ratio", "verified", "above_exact", "above_exact_ref", "wall_s",
          "verify_s", "reason")
SKIPPED_COST, SKIPPED_BUDGET, SKIPPED_SIZE = "skipped (cost)", "skipped (budget)", "skipped (size)"
TIMEOUT, CRASH = "timeout", "crash"


@dataclass
class Entry:
    loop: LinearLoop
    band: str
    kind: str            # base, classic, time, coord-1e3, coord-1e6
    base: str
    scale: str
    exact_ref: float | None = None


def band_of(n: int) -> str:
    for name, _, (lo, hi), _ in BANDS:
        if lo <= n <= hi:
            return name
    return "other"


def time_scaled(loop: LinearLoop, s: float) -> LinearLoop:
    return LinearLoop(s * loop.A, s * loop.B, loop.K, loop.C, name=f"{loop.name}-t{s:g}")


def coord_scaled(loop: LinearLoop, t: np.ndarray, kind: str) -> LinearLoop:
    Ti = np.diag(1.0 / t)
    return LinearLoop(Ti @ loop.A @ np.diag(t), Ti @ loop.B, loop.K, loop.C @ np.diag(t), name=f"{loop.name}-{kind}")


def build_corpus(seed: int, n_scaled: int, quick: bool = False) -> list[Entry]:
    """The seeded corpus (``quick``: 6 small loops)."""
    rng = np.random.default_rng(seed)
    base: list[Entry] = [Entry(lp, "2-8", "classic", lp.name, "") for lp in classic_loops().values()]
    if quick:
        for i, (ns, ni) in enumerate(((2, 1), (3, 2))):
            lp = random_loop(rng, ns, ni, name=f"q{i}-n{ns}m{ni}")
            base.append(Entry(lp, band_of(ns), "base", lp.name, ""))
        tab = base[0].loop
        return base + [Entry(time_scaled(tab, 1e-6), "2-8", "time", tab.name, "1e-06"),
                       Entry(coord_scaled(tab, np.array([1e-6, 1e6]), "coord-1e6"), "2-8", "coord-1e6", tab.name,
                             "1e-06..1e+06")]
    i = 0
    for band, count, (lo, hi), max_in in BANDS:
        for _ in range(count - (2 if band == "2-8" else 0)):
            ns = int(rng.integers(lo, hi + 1))
            ni = int(rng.integers(1, min(max_in, ns) + 1))
            lp = random_loop(rng, ns, ni, name=f"r{i:03d}-n{ns}m{ni}")
            base.append(Entry(lp, band, "base", lp.name, ""))
            i += 1
    # the scaled subset: spread over the bands in proportion 6 : 2 : 2 (of 10)
    picks = []
    per_band = {"2-8": max(1, round(0.6 * n_scaled)), "9-16": max(0, round(0.2 * n_scaled))}
    per_band["17-30"] = max(0, n_scaled - per_band["2-8"] - per_band["9-16"])
    for band, k in per_band.items():
        idx = [j for j, e in enumerate(base) if e.band == band and e.kind == "base"]
        picks += sorted(int(x) for x in rng.choice(idx, size=min(k, len(idx)), replace=False))
    scaled = []
    for j in picks:
        e = base[j]
        for s in TIME_SCALES:
            scaled.append(Entry(time_scaled(e.loop, s), e.band, "time", e.loop.name, f"{s:g}"))
        for kind, w in COORD_SCALES.items():
            n = e.loop.n_states
            u = rng.permutation(np.linspace(-w, w, n))
            scaled.append(Entry(coord_scaled(e.loop, 10.0 ** u, kind), e.band, kind, e.loop.name,
                                f"1e{-w:+.0f}..1e{w:+.0f}"))
    return base + scaled


# --- one attempt, in a forked child ---------------------------------------------------------------------

def _attempt(loop: LinearLoop, method: str, conn, check: bool = True) -> None:
    out = {}
    try:
        t0 = time.perf_counter()
        cert = certify_linear(loop, method)
        out["wall_s"] = time.perf_counter() - t0
        out["status"] = cert.status.value
        out["reason"] = cert.reason
        out["tau_star"] = cert.tau_star if cert.certified else None
        if cert.certified and check:
            t1 = time.perf_counter()
            rep = verify(cert, loop)
            out["verify_s"] = time.perf_counter() - t1
            out["verified"] = bool(rep.accepted)
            if not rep.accepted:
                out["reason"] = f"{cert.reason}; VERIFY {rep.message()}"
    except ParameterError as exc:
        out.update(status="refused", reason=f"ParameterError: {exc}")
    except BaseException as exc:  # noqa: BLE001 -- every other exception is a crash, recorded with its traceback
        tb = traceback.format_exc().strip().splitlines()
        out.update(status=CRASH, reason=f"{type(exc).__name__}: {exc} | {' / '.join(tb[-6:])}")
    conn.send(out)
    conn.close()


def run_attempt(loop: LinearLoop, method: str, timeout: float, check: bool = True) -> dict:
    """``certify_linear`` (+ ``verify`` when ``check``) in a forked child, killed after ``timeout`` seconds."""
    ctx = mp.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    t0 = time.perf_counter()
    proc = ctx.Process(target=_attempt, args=(loop, method, send, check), daemon=True)
    proc.start()
    send.close()
    out = None
    if recv.poll(timeout):
        try:
            out = recv.recv()
        except EOFError:
            out = None
    wall = time.perf_counter() - t0
    if proc.is_alive():
        proc.kill()
    proc.join(5)
    if out is None:
        if wall >= timeout:
            return {"status": TIMEOUT, "reason": f"no answer within {timeout:g} s (child killed)", "wall_s": wall}
        return {"status": CRASH, "reason": f"child died without an answer (exit code {proc.exitcode})",
                "wall_s": wall}
    return out


# --- output --------------------------------------------------------------------------------------------

def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.9g}"
    return str(v)


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_csv(path: Path, rows: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k)) for k in FIELDS})
    os.replace(tmp, path)


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _is_skip(status: str) -> bool:
    return str(status).startswith("skipped")


def _group_table(rows, methods, key, keys) -> list[str]:
    head = "| method | " + " | ".join(keys) + " |"
    out = [head, "|---" * (len(keys) + 1) + "|"]
    for method in methods:
        cells = []
        for k in keys:
            sel = [r for r in rows if r["method"] == method and r[key] == k]
            att = [r for r in sel if not _is_skip(r["status"])]
            ok = sum(r["status"] == "certified" for r in att)
            skip = len(sel) - len(att)
            cells.append(f"{ok}/{len(att)}" + (f" (+{skip} skipped)" if skip else "") if sel else "-")
        out.append(f"| {method} | " + " | ".join(cells) + " |")
    return out


def summary_md(rows: list[dict], meta: dict) -> str:
    methods = [m for m in METHODS if any(r["method"] == m for r in rows)]
    loops = {}
    for r in rows:
        loops.setdefault(r["loop"], r)
    n_loops = len(loops)
    L = ["# Completeness on a seeded corpus (issue 8)", "",
         f"Target: certification rate 100 % on a seeded corpus of at least 100 stable loops with 2-30 states, "
         "including badly scaled ones; never above the exact limit.", "",
         f"* date: {meta['date']}; status: **{meta['state']}**",
         f"* machine: {meta['nproc']} usable cores ({meta['cpu']}), shared with other jobs; "
         f"Python {platform.python_version()}",
         f"* command: `{meta['command']}`",
         f"* corpus: {n_loops} loops (seed {meta['seed']}): "
         + ", ".join(f"{sum(1 for r in loops.values() if r['kind'] == k)} {k}"
                     for k in ("classic", "base", "time", "coord-1e3", "coord-1e6")
                     if any(r['kind'] == k for r in loops.values()))
         + "; by size: " + ", ".join(f"{sum(1 for r in loops.values() if r['band'] == b)} with {b} states"
                                      for b, *_ in BANDS),
         f"* ||A||_2 over the corpus: {min(_num(r['norm_A']) for r in loops.values()):.2e} .. "
         f"{max(_num(r['norm_A']) for r in loops.values()):.2e}",
         f"* wall time of the run so far: {meta['elapsed']:.0f} s; tight: per-attempt limit "
         f"{meta['tight_timeout']:g} s, total budget {meta['tight_budget']:g} s, at most {meta['big_tight']} "
         f"loop(s) of {TIGHT_FULL_GRID_MAX_ROWS + 1}-{TIGHT_MAX_ROWS} reduced rows", ""]
    if meta.get("note"):
        L += [meta["note"], ""]
    L += ["## Per method", "",
          "| method | attempted | certified | rate | verified / certified | not certified | timeout | crash "
          "| above exact | above exact_ref | skipped | median tau*/exact | min tau*/exact | median time |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for method in methods:
        sel = [r for r in rows if r["method"] == method]
        att = [r for r in sel if not _is_skip(r["status"])]
        cert = [r for r in att if r["status"] == "certified"]
        ver = sum(r["verified"] in (True, "True") for r in cert)
        tout = sum(r["status"] == TIMEOUT for r in att)
        crash = sum(r["status"] == CRASH for r in att)
        notc = len(att) - len(cert) - tout - crash
        above = sum(r["above_exact"] in (True, "True") for r in cert)
        above_ref = sum(r["above_exact_ref"] in (True, "True") for r in cert)
        ratios = [_num(r["ratio"]) for r in cert if np.isfinite(_num(r["ratio"]))]
        times = [_num(r["wall_s"]) for r in att if np.isfinite(_num(r["wall_s"]))]
        rate = f"{100 * len(cert) / len(att):.1f} %" if att else "-"
        L.append(f"| {method} | {len(att)} | {len(cert)} | {rate} | {ver}/{len(cert)} | {notc} | {tout} | {crash} "
                 f"| {above} | {above_ref} | {len(sel) - len(att)} | "
                 + (f"{np.median(ratios):.3f} | {np.min(ratios):.3g}" if ratios else "- | -")
                 + (f" | {np.median(times):.1f} s |" if times else " | - |"))
    L += ["", "## Certified / attempted by size band (states)", ""]
    L += _group_table(rows, methods, "band", [b for b, *_ in BANDS])
    L += ["", "## Certified / attempted by scaling kind", ""]
    kinds = [k for k in ("classic", "base", "time", "coord-1e3", "coord-1e6") if any(r["kind"] == k for r in rows)]
    L += _group_table(rows, methods, "kind", kinds)
    L += ["", "## Time scaling: certified / attempted by s", ""]
    L += _group_table([r for r in rows if r["kind"] == "time"], methods, "scale",
                      sorted({r["scale"] for r in rows if r["kind"] == "time"}, key=_num))
    # consistency of the exact limit across scalings
    dev = [abs(_num(r["exact"]) - _num(r["exact_ref"])) / _num(r["exact_ref"]) for r in loops.values()
           if r["kind"] in ("time", "coord-1e3", "coord-1e6") and np.isfinite(_num(r["exact_ref"]))
           and np.isfinite(_num(r["exact"])) and _num(r["exact_ref"]) > 0]
    if dev:
        L += ["", f"Exact periodic limit of a scaled variant vs the base loop's carried through the scaling: "
              f"max relative difference {max(dev):.2e} over {len(dev)} variants "
              f"(median {np.median(dev):.2e})."]
    bad = [r for r in rows if not _is_skip(r["status"]) and r["status"] != "certified"]
    bad += [r for r in rows if r["status"] == "certified" and (r["verified"] not in (True, "True")
                                                              or r["above_exact"] in (True, "True"))]
    L += ["", "## Every attempt that did not certify (or certified but failed a check)", ""]
    if not bad:
        L.append("None.")
    else:
        L += ["| loop | kind | n | m | rows | method | status | time | reason |", "|---|---|---|---|---|---|---|---|---|"]
        for r in bad:
            reason = str(r["reason"]).replace("|", "/")[:300]
            L.append(f"| {r['loop']} | {r['kind']} {r['scale']} | {r['n']} | {r['m']} | {r['rows']} | {r['method']} "
                     f"| {r['status']} | {_num(r['wall_s']):.0f} s | {reason} |")
    skipped = {}
    for r in rows:
        if _is_skip(r["status"]):
            skipped.setdefault((r["method"], r["status"]), []).append(r)
    if skipped:
        L += ["", "## Not attempted", ""]
        for (method, status), rs in sorted(skipped.items()):
            L.append(f"* {method}, {status}: {len(rs)} loops (reduced rows "
                     f"{min(int(_num(r['rows'])) for r in rs)}-{max(int(_num(r['rows'])) for r in rs)}; by band: "
                     + ", ".join(f"{b}: {sum(r['band'] == b for r in rs)}" for b, *_ in BANDS) + ")")
    L += ["", "Columns of the CSV: " + ", ".join(FIELDS) + ". `ratio` = tau*/exact (the variant's own computed "
          "exact limit); `above_exact` compares tau* with it strictly, `above_exact_ref` with the base loop's "
          f"limit carried through the scaling (relative tolerance {REF_REL_TOL:g})."]
    return "\n".join(L) + "\n"


# --- the run -------------------------------------------------------------------------------------------

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="6 small loops (a smoke test)")
    ap.add_argument("--seed", type=int, default=20260808)
    ap.add_argument("--scaled", type=int, default=10, help="base loops given scaled variants (6 per variant)")
    ap.add_argument("--methods", nargs="+", default=["closed-form", "tight"], choices=METHODS)
    ap.add_argument("--cf-timeout", type=float, default=300.0, help="seconds per closed-form attempt")
    ap.add_argument("--tight-timeout", type=float, default=120.0, help="seconds per tight attempt (<= 24 rows)")
    ap.add_argument("--tight-budget", type=float, default=1500.0, help="total seconds for tight attempts")
    ap.add_argument("--big-tight", type=int, default=2, help="tight attempts on loops of 25-40 reduced rows")
    ap.add_argument("--big-timeout", type=float, default=600.0, help="seconds per tight attempt of 25-40 rows")
    ap.add_argument("--lifted-timeout", type=float, default=300.0)
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--note", default="", help="a sentence for the summary (e.g. why the tight subset was cut)")
    ap.add_argument("--resume", action="store_true", help="keep the attempts of an existing CSV in --out")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = a.out / "completeness_corpus.csv", a.out / "completeness_corpus.md"
    t_start = time.perf_counter()
    meta = {"date": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
            "nproc": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "cpu": cpu_model(), "command": " ".join(["python", "benchmarks/completeness_corpus.py"]
                                                    + [shlex.quote(x) for x in (argv or sys.argv[1:])]),
            "seed": a.seed, "tight_timeout": a.tight_timeout, "tight_budget": a.tight_budget,
            "big_tight": a.big_tight, "state": "running", "elapsed": 0.0, "note": a.note}
    corpus = build_corpus(a.seed, a.scaled, a.quick)
    done = {}
    if a.resume and csv_path.exists():
        for r in read_csv(csv_path):       # a method not asked for keeps all its rows, skips included
            if not _is_skip(r["status"]) or r["method"] not in a.methods:
                done[(r["loop"], r["method"])] = r
    info = {}
    for e in corpus:
        lp = e.loop
        prev = next((r for (nm, _), r in done.items() if nm == lp.name), None)
        exact = _num(prev["exact"]) if prev else exact_periodic_limit(lp)
        info[lp.name] = {"loop": lp.name, "band": e.band, "kind": e.kind, "base": e.base, "scale": e.scale,
                         "n": lp.n_states, "m": lp.B.shape[1], "rows": reduced_rows(lp),
                         "norm_A": float(np.linalg.norm(lp.A, 2)), "norm_B": float(np.linalg.norm(lp.B, 2)),
                         "exact": exact}
    for e in corpus:       # the base loop's exact limit carried through the scaling
        r = info[e.loop.name]
        if e.kind == "time":
            r["exact_ref"] = info[e.base]["exact"] / float(e.scale)
        elif e.kind.startswith("coord"):
            r["exact_ref"] = info[e.base]["exact"]
        else:
            r["exact_ref"] = r["exact"]
    rows: dict[tuple[str, str], dict] = {}
    kept = {m for _, m in done}
    order = [(e.loop.name, m) for m in METHODS if m in a.methods or m in kept for e in corpus]
    for key in order:
        rows[key] = {**info[key[0]], "method": key[1], "status": "pending"}
    for key, r in done.items():
        if key in rows:
            rows[key].update({k: r[k] for k in ("status", "tau_star", "ratio", "verified", "above_exact",
                                                "above_exact_ref", "wall_s", "verify_s", "reason")})

    def flush(state="running"):
        meta["state"], meta["elapsed"] = state, time.perf_counter() - t_start
        out = [r for r in rows.values() if r["status"] != "pending"]
        write_csv(csv_path, out)
        write_atomic(md_path, summary_md(out, meta))

    by_name = {e.loop.name: e for e in corpus}
    rng = np.random.default_rng(a.seed + 1)

    def record(key, res):
        r = rows[key]
        r.update({"status": res.get("status"), "reason": res.get("reason", ""), "wall_s": res.get("wall_s"),
                  "verify_s": res.get("verify_s"), "verified": res.get("verified"), "tau_star": res.get("tau_star")})
        tau = res.get("tau_star")
        if tau is not None:
            ex, ref = r["exact"], r["exact_ref"]
            r["ratio"] = tau / ex if np.isfinite(ex) and ex > 0 else math.nan
            r["above_exact"] = bool(tau > ex)
            r["above_exact_ref"] = bool(np.isfinite(ref) and tau > ref * (1 + REF_REL_TOL))
        print(f"[{time.perf_counter() - t_start:7.0f} s] {key[0]:28s} {key[1]:11s} rows {r['rows']:2d} "
              f"{r['status']:16s} ratio {_num(r.get('ratio')):.3f} {_num(r['wall_s']):6.1f} s", flush=True)
        flush()

    def pending(key):
        return rows[key]["status"] == "pending"

    # closed form: every loop
    if "closed-form" in a.methods:
        for e in corpus:
            key = (e.loop.name, "closed-form")
            if pending(key):
                record(key, run_attempt(e.loop, "closed-form", a.cf_timeout))
    # lifted: every loop (LIFTED_MAX_STATES)
    if "lifted" in a.methods:
        for e in corpus:
            key = (e.loop.name, "lifted")
            if not pending(key):
                continue
            if e.loop.n_states > LIFTED_MAX_STATES:
                rows[key].update(status=SKIPPED_SIZE, reason=f"lifted run only up to {LIFTED_MAX_STATES} states")
                continue
            record(key, run_attempt(e.loop, "lifted", a.lifted_timeout))
    # tight: <= 24 rows in a seeded random order under the budget; then at most big_tight loops of 25-40 rows
    if "tight" in a.methods:
        small = [e for e in corpus if info[e.loop.name]["rows"] <= TIGHT_FULL_GRID_MAX_ROWS]
        big = sorted((e for e in corpus if TIGHT_FULL_GRID_MAX_ROWS < info[e.loop.name]["rows"] <= TIGHT_MAX_ROWS),
                     key=lambda e: (info[e.loop.name]["rows"], e.loop.name))
        for e in corpus:
            if info[e.loop.name]["rows"] > TIGHT_MAX_ROWS:
                rows[(e.loop.name, "tight")].update(
                    status=SKIPPED_SIZE, reason=f"reduced SDP above {TIGHT_MAX_ROWS} rows (refused by design)")
        t_tight = time.perf_counter() - sum(_num(rows[(e.loop.name, "tight")].get("wall_s")) or 0.0
                                            for e in corpus if not pending((e.loop.name, "tight"))
                                            and np.isfinite(_num(rows[(e.loop.name, "tight")].get("wall_s"))))
        for j in rng.permutation(len(small)):
            e = small[int(j)]
            key = (e.loop.name, "tight")
            if not pending(key):
                continue
            left = a.tight_budget - (time.perf_counter() - t_tight)
            if left <= 0:
                rows[key].update(status=SKIPPED_BUDGET, reason=f"tight budget of {a.tight_budget:g} s spent")
                continue
            limit = min(a.tight_timeout, max(left, 1.0))
            res = run_attempt(e.loop, "tight", limit)
            if res["status"] == TIMEOUT and limit < a.tight_timeout:     # cut by the budget, not by its own limit
                res = {**res, "status": SKIPPED_BUDGET,
                       "reason": f"tight budget ran out {limit:.0f} s into the attempt (limit {a.tight_timeout:g} s)"}
            record(key, res)
        n_big = sum(1 for e in big if not pending((e.loop.name, "tight"))
                    and not _is_skip(rows[(e.loop.name, "tight")]["status"]))
        for e in big:
            key = (e.loop.name, "tight")
            if not pending(key):
                continue
            if n_big < a.big_tight:
                n_big += 1
                record(key, run_attempt(e.loop, "tight", a.big_timeout))
            else:
                rows[key].update(status=SKIPPED_COST, reason=f"{info[e.loop.name]['rows']} reduced rows: several "
                                 f"minutes per loop; {a.big_tight} such loop(s) attempted")
    for key in rows:
        if pending(key):
            rows[key].update(status=SKIPPED_BUDGET, reason="not reached")
    flush("complete")
    print(md_path.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
