"""Benchmark of the exact-discretisation fast path (issue 9): ``flow_solver="integrate"`` vs ``"auto"``.

The mission is the linear HAI loop (:func:`hai_analysis.library.linear_hai_loop`, relative triggers on
two samplers), which qualifies: ``"auto"`` takes the exact path there.  Timed in the same process, in
interleaved pairs (A B, B A, ...) after one warm-up call of each, so that both sides see the same
machine load:

* one mission (``cold_start``, 30 s, about 90 samples);
* a batch of 100 missions (perturbed ``cold_start`` states, 15 s) through ``Simulator.run_batch``.

Medians of wall time and the per-pair ratio ``integrate / exact`` are written to
``benchmarks/exact_flow.md``, with the largest jump-time difference between the two paths.

Run::

    .venv/bin/python benchmarks/exact_flow.py
"""

from __future__ import annotations

import platform
import sys
from pathlib import Path

import numpy as np

from _bench_common import interleaved  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hai_analysis.library import linear_hai_initial_state, linear_hai_loop
from hai_analysis.simulate import SimulationSettings, Simulator

#: Interleaved pairs of the single mission and of the batch.
SINGLE_PAIRS, BATCH_PAIRS = 10, 3
SINGLE_HORIZON, BATCH_HORIZON = 30.0, 15.0
BATCH_SIZE = 100
OUT = Path(__file__).with_name("exact_flow.md")


def _batch_states(z0: np.ndarray) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [z0 + np.r_[rng.normal(scale=0.2, size=2), np.zeros(z0.size - 2)] for _ in range(BATCH_SIZE)]


def main() -> int:
    loop = linear_hai_loop()
    z0 = linear_hai_initial_state(loop, "cold_start")
    integ = Simulator(loop.hybrid, SimulationSettings(flow_solver="integrate"))
    exact = Simulator(loop.hybrid, SimulationSettings(flow_solver="auto"))
    assert exact.flow_solver == "exact", exact.flow_solver
    single = interleaved(lambda: integ.run(z0, SINGLE_HORIZON), lambda: exact.run(z0, SINGLE_HORIZON), SINGLE_PAIRS)
    states = _batch_states(z0)
    batch = interleaved(lambda: integ.run_batch(states, BATCH_HORIZON, threads=1),
                        lambda: exact.run_batch(states, BATCH_HORIZON, threads=1), BATCH_PAIRS)
    a, b = single["a_last"], single["b_last"]
    dt_single = float(np.max(np.abs(a.sample_t - b.sample_t))) if a.n_jumps == b.n_jumps else float("nan")
    same = [x.n_jumps == y.n_jumps for x, y in zip(batch["a_last"], batch["b_last"])]
    dt_batch = max(float(np.max(np.abs(x.sample_t - y.sample_t), initial=0.0))
                   for x, y, s in zip(batch["a_last"], batch["b_last"], same) if s)
    rows = []
    for name, res, what in (("one mission", single, f"cold_start, {SINGLE_HORIZON:g} s, {b.n_jumps} samples"),
                            ("batch", batch, f"{BATCH_SIZE} missions, {BATCH_HORIZON:g} s, "
                                             f"{sum(t.n_jumps for t in batch['b_last'])} samples")):
        med_a, med_b = np.median(res["a_wall"]), np.median(res["b_wall"])
        rows.append(f"| {name} ({what}) | {len(res['ratio'])} | {med_a * 1e3:.1f} | {med_b * 1e3:.1f} | "
                    f"{1 / np.median(res['ratio']):.2f} |")
    text = "\n".join([
        "# Exact-discretisation fast path (issue 9)",
        "",
        "Linear HAI loop (`linear_hai`, relative triggers, two samplers); `flow_solver=\"integrate\"` (CVODES,",
        "default tolerances) vs `\"auto\"` (the exact path: matrix exponentials).  Interleaved pairs in one",
        "process after one warm-up call each; medians of wall time.",
        "",
        "| run | pairs | integrate [ms] | exact [ms] | speed-up (median of integrate / exact per pair) |",
        "|---|---|---|---|---|",
        *rows,
        "",
        f"Largest jump-time difference between the paths: {dt_single:.1e} s (one mission), {dt_batch:.1e} s "
        f"(batch; {sum(same)}/{len(same)} missions with the same number of samples).",
        "",
        f"Machine: {platform.machine()}, {platform.python_version()}; command: "
        "`.venv/bin/python benchmarks/exact_flow.py`.",
        "",
    ])
    OUT.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
