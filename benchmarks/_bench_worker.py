"""Subprocess worker of the swarm-size rows: build, compile and run at one ``n_a``.

Run by :mod:`run_all` in a fresh process per swarm size, so that the peak
memory (``ru_maxrss``) belongs to that size alone and a size that exceeds its
time budget can be killed without losing the sizes before it.  Every stage
rewrites the JSON file ``--out`` as soon as it finishes, so a killed worker
still reports the stages it completed::

    .venv/bin/python benchmarks/_bench_worker.py --n-agents 100 --horizon 40 --out /tmp/n100.json

The model is built with the default ``assembly="auto"`` (the swarm's detection and cohesion terms
pair by pair up to ``PAIRWISE_MAX_AGENTS`` agents, in matrix form above, as every user gets them);
``--assembly pairwise`` or ``vectorised`` forces one construction, to compare the two.

Stages: ``import`` (``hai_analysis`` imported), ``build``
(``search_and_rescue(config)``: the CasADi graph and its frozen Functions),
``compile`` (``Simulator(loop.hybrid)``: the integrators and mapped guards),
``run`` (one mission M^A, ``tau = 1``, after compilation; the median of
:data:`RUN_REPEATS_SMALL` runs up to :data:`SMALL_SWARM` agents, else one)
and ``baseline`` (the scipy baseline on the same mission, one run).  Memory is the peak
resident set size (``VmHWM``) after each stage; the model's share is the peak minus the
peak after the import.

The model refuses ``n_agents`` above its documented size range
(``SIZE_RANGES``, 2..200 today); to measure the growth beyond it the worker
raises that upper limit in its own process only, and records that it did.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

#: Up to this many agents a mission is run RUN_REPEATS_SMALL times (median); above it once.
SMALL_SWARM = 100
#: Runs of one mission at small swarm sizes.
RUN_REPEATS_SMALL = 3
#: The mission and tau of the swarm-size rows.
MISSION, TAU = "A", 1.0


def _rss_mb() -> float:
    """Peak resident set size of this process so far (MB).

    Read from ``VmHWM`` in /proc/self/status: it starts afresh with the new
    address space of ``exec``, while ``ru_maxrss`` keeps the peak of the
    forking parent (the benchmark driver), which would hide the worker's own.
    ``ru_maxrss`` is the fallback where /proc is missing.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0      # kB
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments and run the stages, writing ``--out`` after each."""
    parser = argparse.ArgumentParser(description="one swarm size of the scaling benchmark")
    parser.add_argument("--n-agents", type=int, required=True)
    parser.add_argument("--horizon", type=float, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--assembly", choices=("auto", "pairwise", "vectorised"), default="auto",
                        help="construction of the detection and cohesion terms (default: the model's auto)")
    args = parser.parse_args(argv)
    rec: dict = {"n_agents": args.n_agents, "horizon": args.horizon, "mission": MISSION, "tau": TAU,
                 "stages_done": [], "rss_start_mb": _rss_mb()}

    def done(stage: str, **values) -> None:
        rec.update(values)
        rec["stages_done"].append(stage)
        rec["rss_peak_mb"] = _rss_mb()
        args.out.write_text(json.dumps(rec, indent=1))

    t0 = time.perf_counter()
    from hai_analysis.library import SearchRescueConfig, mission_initial_state, search_and_rescue
    from hai_analysis.library import _search_rescue_params as srp
    from hai_analysis.library._swarm_terms import resolve_assembly
    from hai_analysis.simulate import Simulator
    done("import", import_s=time.perf_counter() - t0, rss_after_import_mb=_rss_mb())

    lo, hi = srp.SIZE_RANGES["n_agents"]
    if args.n_agents > hi:
        srp.SIZE_RANGES["n_agents"] = (lo, args.n_agents)   # this process only; recorded
        rec["size_range_raised"] = f"n_agents range {lo}..{hi} raised to {args.n_agents} in the worker"
    cfg = SearchRescueConfig(n_agents=args.n_agents, assembly=args.assembly)
    rec["assembly"] = args.assembly
    rec["assembly_used"] = resolve_assembly(args.assembly, args.n_agents)
    t0 = time.perf_counter()
    loop = search_and_rescue(cfg)
    done("build", build_s=time.perf_counter() - t0, n_z=loop.n_z)

    t0 = time.perf_counter()
    sim = Simulator(loop.hybrid)
    done("compile", compile_s=time.perf_counter() - t0)

    params = {"tau_p": TAU, "tau_c": TAU}
    z0 = mission_initial_state(loop, MISSION, params=params)
    repeats = RUN_REPEATS_SMALL if args.n_agents <= SMALL_SWARM else 1
    walls, traj = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = sim.run(z0, (0.0, args.horizon), params=params)
        walls.append(time.perf_counter() - t0)
        rec["run_walls_s"] = walls
    done("run", run_s=float(np.median(walls)), run_walls_s=walls, n_samples=int(traj.n_jumps),
         termination=traj.termination.name, n_points=int(traj.t.size))

    if not args.no_baseline:
        from scipy_baseline import BaselineModel, simulate_mission

        model = BaselineModel.from_config(cfg, params)
        t0 = time.perf_counter()
        arc = simulate_mission(model, MISSION, args.horizon)
        wall = time.perf_counter() - t0
        same = (arc.sample_component.size == traj.sample_component.size
                and bool(np.array_equal(arc.sample_component, traj.sample_component)))
        dt = float(np.max(np.abs(arc.sample_t - traj.sample_t))) if same and arc.sample_t.size else None
        done("baseline", baseline_s=wall, baseline_same_samplers=same, baseline_max_dt=dt)


if __name__ == "__main__":
    main()
