"""Benchmark of the exact-discretisation fast path (issue 9): ``flow_solver="integrate"`` vs exact.

Two loops, each timed in the same process, in interleaved pairs (A B, B A, ...) after one warm-up
call of each, so that both sides see the same machine load:

* the linear HAI loop (:func:`hai_analysis.library.linear_hai_loop`, relative triggers on two
  samplers), which qualifies with constant forcing: one mission (``cold_start``, 30 s, about 90
  samples) and a batch of 100 missions (perturbed ``cold_start`` states, 15 s) through
  ``Simulator.run_batch``;
* the paper's search-and-rescue loop (:func:`hai_analysis.library.search_and_rescue`), whose flow
  qualifies with sinusoidal forcing (the moving formation centre as a linear exosystem): mission A
  at ``tau = 1`` for 40 s, with the paper's 10 agents (augmented matrix of 52 rows) and with 40 agents
  (112 rows); both above ``EXACT_AUTO_MAX_DIMENSION`` (48), which the batch cost sets (see its comment).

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
from hai_analysis.library import (SearchRescueConfig, linear_hai_initial_state, linear_hai_loop,
                                  mission_initial_state, search_and_rescue)
from hai_analysis.simulate import SimulationSettings, Simulator

#: Interleaved pairs of the single missions and of the batch.
SINGLE_PAIRS, BATCH_PAIRS = 10, 3
SINGLE_HORIZON, BATCH_HORIZON, MISSION_HORIZON = 30.0, 15.0, 40.0
BATCH_SIZE = 100
#: Swarm sizes of the search-and-rescue rows (the paper's, and one above the automatic limit).
SWARM_SIZES = (10, 40)
OUT = Path(__file__).with_name("exact_flow.md")


def _batch_states(z0: np.ndarray) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [z0 + np.r_[rng.normal(scale=0.2, size=2), np.zeros(z0.size - 2)] for _ in range(BATCH_SIZE)]


def _jump_gap(a, b) -> str:
    return f"{float(np.max(np.abs(a.sample_t - b.sample_t))):.1e}" if a.n_jumps == b.n_jumps else "different counts"


def _row(name: str, res: dict) -> str:
    med_a, med_b = np.median(res["a_wall"]), np.median(res["b_wall"])
    return (f"| {name} | {len(res['ratio'])} | {med_a * 1e3:.1f} | {med_b * 1e3:.1f} | "
            f"{1 / np.median(res['ratio']):.2f} |")


def main() -> int:
    rows, gaps = [], []
    loop = linear_hai_loop()
    z0 = linear_hai_initial_state(loop, "cold_start")
    integ = Simulator(loop.hybrid, SimulationSettings(flow_solver="integrate"))
    exact = Simulator(loop.hybrid, SimulationSettings(flow_solver="auto"))
    assert exact.flow_solver == "exact", exact.flow_solver
    single = interleaved(lambda: integ.run(z0, SINGLE_HORIZON), lambda: exact.run(z0, SINGLE_HORIZON), SINGLE_PAIRS)
    rows.append(_row(f"linear HAI, one mission (cold_start, {SINGLE_HORIZON:g} s, {single['b_last'].n_jumps} "
                     "samples)", single))
    gaps.append(f"linear HAI one mission {_jump_gap(single['a_last'], single['b_last'])} s")
    states = _batch_states(z0)
    batch = interleaved(lambda: integ.run_batch(states, BATCH_HORIZON, threads=1),
                        lambda: exact.run_batch(states, BATCH_HORIZON, threads=1), BATCH_PAIRS)
    rows.append(_row(f"linear HAI, batch ({BATCH_SIZE} missions, {BATCH_HORIZON:g} s, "
                     f"{sum(t.n_jumps for t in batch['b_last'])} samples)", batch))
    same = [x.n_jumps == y.n_jumps for x, y in zip(batch["a_last"], batch["b_last"])]
    worst = max(float(np.max(np.abs(x.sample_t - y.sample_t), initial=0.0))
                for x, y, s in zip(batch["a_last"], batch["b_last"], same) if s)
    gaps.append(f"linear HAI batch {worst:.1e} s ({sum(same)}/{len(same)} missions with the same number of samples)")
    for n_agents in SWARM_SIZES:
        sr = search_and_rescue(SearchRescueConfig(n_agents=n_agents))
        x0 = mission_initial_state(sr, "A")
        params = {"tau_p": 1.0, "tau_c": 1.0}
        a = Simulator(sr.hybrid, SimulationSettings(flow_solver="integrate"))
        b = Simulator(sr.hybrid, SimulationSettings(flow_solver="exact"))
        auto = Simulator(sr.hybrid).flow_solver
        dim = b._affine.dimension
        res = interleaved(lambda: a.run(x0, MISSION_HORIZON, params=params),
                          lambda: b.run(x0, MISSION_HORIZON, params=params), SINGLE_PAIRS)
        rows.append(_row(f"search and rescue, {n_agents} agents (M = {dim} rows; auto: {auto}), mission A, "
                         f"tau = 1, {MISSION_HORIZON:g} s, {res['b_last'].n_jumps} samples", res))
        gaps.append(f"search and rescue {n_agents} agents {_jump_gap(res['a_last'], res['b_last'])} s")
    text = "\n".join([
        "# Exact-discretisation fast path (issue 9)",
        "",
        "`flow_solver=\"integrate\"` (CVODES, default tolerances) vs the exact path (matrix exponentials; the",
        "search-and-rescue loop's moving centre as a linear exosystem).  Interleaved pairs in one process",
        "after one warm-up call each; medians of wall time.  `\"auto\"` integrates above 48 rows",
        "(`EXACT_AUTO_MAX_DIMENSION`): the exact path's cost grows as the cube of the augmented matrix, and a",
        "batch of members with different matrices thrashes its propagator cache.",
        "",
        "| run | pairs | integrate [ms] | exact [ms] | speed-up (median of integrate / exact per pair) |",
        "|---|---|---|---|---|",
        *rows,
        "",
        "Largest jump-time difference between the paths: " + "; ".join(gaps) + ".",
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
