"""The benchmark rows of issue 9, one function per group; :mod:`run_all` calls them.

Every function returns a list of row dicts::

    {"group": ..., "id": ..., "label": ..., "status": "ok" | "over budget" | "skipped" | "error" | "refused",
     "command": how it was measured, "measures": {name: stats dict or number}, "notes": [...]}

Timings are wall seconds (``time.perf_counter``) unless a measure says CPU;
statistics are medians with min–max and quartiles over the repeats
(:func:`_bench_common.stats`).  "toolkit vs scipy" ratios are baseline time
over toolkit time, computed pair by pair from interleaved runs (A B, B A, ...)
in the same process: above 1 the toolkit is faster.
"""

from __future__ import annotations

import cProfile
import json
import pstats
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Callable

import numpy as np

from _bench_common import (ERROR, OK, OVER_BUDGET, REFUSED, ROOT, SKIPPED, Budget, interleaved, run_process,
                           stats, timed)
from scipy_baseline import BaselineModel, simulate_mission

#: The sweep whose commander population seeds the batch rows and whose full run is the sweep row.
SWEEP_SPEC = ROOT / "examples" / "sweep_example.toml"
#: The CLI of the toolkit in this environment.
CLI = str(Path(sys.executable).with_name("hai-analysis"))
#: Missions and taus of the paper (Table I) covered by the one-mission and batch rows.
MISSION_NAMES = ("A", "B", "C")
MISSION_TAUS = (0.1, 1.0)
#: A mission in the sample log: the baseline agrees with the toolkit when sample times differ by at most this (s).
AGREEMENT_TOL = 1e-8
#: Missions of the first (probe) call of a batch API, from which the whole batch's time is projected.
BATCH_PROBE = 50
#: Functions listed from the profile of one mission.
PROFILE_TOP = 12


def _row(group: str, rid: str, label: str, command: str, status: str = OK, **extra) -> dict:
    row = {"group": group, "id": rid, "label": label, "status": status, "command": command,
           "measures": {}, "notes": []}
    row.update(extra)
    return row


def _guarded(group: str, rid: str, label: str, command: str, fn: Callable[[dict], None]) -> dict:
    """Run ``fn(row)``; an exception becomes an ``error`` row with its message (the run goes on)."""
    row = _row(group, rid, label, command)
    try:
        fn(row)
    except Exception as exc:  # a benchmark row must never stop the others
        row["status"] = ERROR
        row["notes"].append(f"{type(exc).__name__}: {exc}".strip()[:600])
        row["traceback"] = traceback.format_exc()[-3000:]
    return row


def _toolkit():
    """The toolkit's pieces used in process (imported here so the import row stays in a fresh process)."""
    from hai_analysis import simulate as simulate_pkg
    from hai_analysis.library import mission_initial_state, search_and_rescue

    return simulate_pkg, search_and_rescue, mission_initial_state


def _sample_agreement(traj, arc) -> float | None:
    """Largest sample-time difference, or None when the sampler sequences differ."""
    if traj.sample_component.shape != arc.sample_component.shape or \
            not np.array_equal(traj.sample_component, arc.sample_component):
        return None
    return float(np.max(np.abs(traj.sample_t - arc.sample_t))) if arc.sample_t.size else 0.0


# ------------------------------------------------------------------- one mission
def one_mission_rows(horizon: float, repeats: int) -> list[dict]:
    """One mission of M^A, M^B, M^C at tau = 0.1 and 1: toolkit ``Simulator.run`` vs the scipy baseline."""
    simulate_pkg, search_and_rescue, mission_initial_state = _toolkit()
    rows = []
    loop = search_and_rescue()
    sim = simulate_pkg.Simulator(loop.hybrid)          # compiled once, outside the timing
    for mission in MISSION_NAMES:
        for tau in MISSION_TAUS:
            params = {"tau_p": tau, "tau_c": tau}
            command = (f"Simulator(search_and_rescue().hybrid).run(mission_initial_state(loop, {mission!r}, params), "
                       f"(0, {horizon:g}), params) vs scipy_baseline.simulate_mission(BaselineModel.from_config("
                       f"overrides=params), {mission!r}, {horizon:g}); interleaved, {repeats} pairs after a warm-up")

            def fill(row, mission=mission, params=params):
                z0 = mission_initial_state(loop, mission, params=params)
                model = BaselineModel.from_config(overrides=params)
                res = interleaved(lambda: sim.run(z0, (0.0, horizon), params=params),
                                  lambda: simulate_mission(model, mission, horizon), repeats)
                traj, arc = res["a_last"], res["b_last"]
                dt = _sample_agreement(traj, arc)
                row["measures"] = {
                    "toolkit_s": stats(res["a_wall"]), "baseline_s": stats(res["b_wall"]),
                    "toolkit_cpu_s": stats(res["a_cpu"]), "baseline_cpu_s": stats(res["b_cpu"]),
                    "speedup_vs_scipy": stats(res["ratio"]),
                    "samples": int(traj.n_jumps), "max_sample_dt_s": dt,
                    "toolkit_points": int(traj.t.size), "baseline_rhs_calls": int(arc.n_rhs),
                }
                if dt is None or dt > AGREEMENT_TOL:
                    row["notes"].append(f"baseline and toolkit disagree on the samples (max dt {dt})")

            rows.append(_guarded("one mission", f"mission_{mission}_tau{tau:g}",
                                 f"M^{mission}, tau = {tau:g}, {horizon:g} s", command, fill))
    return rows


# ------------------------------------------------------------------------ batches
def commander_runs(n: int) -> list[tuple[str, float, dict]]:
    """``n`` seeded missions: commander ``c`` of the sweep's population, mission and tau cycled.

    Commander ``c`` gets the traits ``SweepSpec.commander_kappa(c)`` of
    ``examples/sweep_example.toml`` (seed 2024), mission ``"ABC"[c % 3]`` and
    ``tau = (0.1, 1)[(c // 3) % 2]``.
    """
    from hai_analysis.validate import SweepSpec

    spec = SweepSpec.from_toml(SWEEP_SPEC)
    runs = []
    for c in range(n):
        tau = MISSION_TAUS[(c // len(MISSION_NAMES)) % len(MISSION_TAUS)]
        runs.append((MISSION_NAMES[c % len(MISSION_NAMES)], tau,
                     {**spec.commander_kappa(c), "tau_p": tau, "tau_c": tau}))
    return runs


def _batch_api(simulate_pkg):
    """The batch entry point of ``hai_analysis.simulate`` if there is one: (label, callable or None)."""
    if hasattr(simulate_pkg.Simulator, "run_batch"):
        return "Simulator.run_batch", "run_batch"
    if hasattr(simulate_pkg, "simulate_batch"):
        return "simulate_batch", "simulate_batch"
    return "Python loop over Simulator.run (no batch API in hai_analysis.simulate)", None


def batch_rows(sizes: tuple[int, ...], horizon: float, budget_s: float, baseline_sizes: tuple[int, ...]) -> list[dict]:
    """Batches of seeded missions through the toolkit (batch API or a loop) and, for some sizes, the baseline."""
    simulate_pkg, search_and_rescue, mission_initial_state = _toolkit()
    label, api = _batch_api(simulate_pkg)
    rows = []
    for n in sizes:
        command = (f"{label}: {n} missions of {horizon:g} s, commanders c = 0..{n - 1} of {SWEEP_SPEC.name} "
                   f"(seed 2024), mission 'ABC'[c % 3], tau (0.1, 1)[(c // 3) % 2]; one pass, budget {budget_s:g} s "
                   "per side; the loop and its compilation built before the clock starts")

        def fill(row, n=n):
            runs = commander_runs(n)
            loop = search_and_rescue()
            sim = simulate_pkg.Simulator(loop.hybrid)
            row["api"] = label
            tk = _toolkit_batch(sim, loop, mission_initial_state, runs, horizon, budget_s, api, row)
            row["measures"].update(tk)
            if n in baseline_sizes and api is not None:     # the batch API against the plain loop, same run
                lp = _toolkit_batch(sim, loop, mission_initial_state, runs, horizon, budget_s, None, row)
                row["measures"].update({"loop_total_s": lp["toolkit_total_s"], "loop_completed": lp["completed"],
                                        "loop_per_mission_s": lp["toolkit_per_mission_s"]})
            if n in baseline_sizes:
                bl = _baseline_batch(runs, horizon, budget_s)
                row["measures"].update(bl)
                if tk.get("completed") == n and bl.get("baseline_completed") == n:
                    row["measures"]["speedup_vs_scipy"] = bl["baseline_total_s"] / tk["toolkit_total_s"]
            if tk.get("completed", 0) < n:
                row["status"] = OVER_BUDGET
                row["notes"].append(f"toolkit: {tk.get('completed', 0)} of {n} missions within the {budget_s:g} s "
                                    f"budget; projected total {tk.get('projected_total_s', float('nan')):.0f} s "
                                    "(missions done x median time per mission)")
            if n in baseline_sizes and row["measures"].get("baseline_completed", n) < n:
                row["notes"].append(f"baseline: {row['measures']['baseline_completed']} of {n} within the budget")

        rows.append(_guarded("batch", f"batch_{n}", f"{n} missions, seeded commanders", command, fill))
    return rows


def _toolkit_batch(sim, loop, mission_initial_state, runs, horizon, budget_s, api, row) -> dict:
    params = [loop.param_values(p) for _, _, p in runs]
    if api is not None:
        try:
            return _batch_call(sim, loop, mission_initial_state, runs, params, horizon, budget_s, api, row)
        except Exception as exc:        # an API of another shape or unfinished: fall back to the loop, say so
            row["api"] += f" (call failed: {type(exc).__name__}: {exc}; fell back to a loop over Simulator.run)"
    budget, walls = Budget(budget_s), []
    w0, cpu0 = time.perf_counter(), time.process_time()
    for (m, _, _), p in zip(runs, params):
        if budget.exceeded():
            break
        wall, _, _ = timed(lambda: sim.run(mission_initial_state(loop, m, params=p), (0.0, horizon), params=p))
        walls.append(wall)
    out = {"toolkit_total_s": time.perf_counter() - w0, "toolkit_cpu_s": time.process_time() - cpu0,
           "toolkit_per_mission_s": stats(walls), "completed": len(walls)}
    if len(walls) < len(runs):
        out["projected_total_s"] = float(np.median(walls)) * len(runs) if walls else None
    return out


def _batch_call(sim, loop, mission_initial_state, runs, params, horizon, budget_s, api, row) -> dict:
    """Time the batch API: a probe of :data:`BATCH_PROBE` missions first, the whole batch if it fits the budget."""
    fn = getattr(sim, api) if api == "run_batch" else getattr(sys.modules["hai_analysis.simulate"], api)

    def call(k: int):
        z0s = np.array([mission_initial_state(loop, m, params=p) for (m, _, _), p in zip(runs[:k], params[:k])])
        args = (z0s, (0.0, horizon)) if api == "run_batch" else (loop.hybrid, z0s, (0.0, horizon))
        return fn(*args, params=np.array(params[:k]))

    n = len(runs)
    probe = min(n, BATCH_PROBE)
    wall, cpu, _ = timed(lambda: call(probe))
    out = {"probe_missions": probe, "probe_s": wall}
    if probe == n:
        return {**out, "toolkit_total_s": wall, "toolkit_cpu_s": cpu, "completed": n}
    projected = wall * n / probe
    if projected > budget_s:
        return {**out, "toolkit_total_s": wall, "completed": probe, "projected_total_s": projected}
    wall, cpu, _ = timed(lambda: call(n))
    return {**out, "toolkit_total_s": wall, "toolkit_cpu_s": cpu, "completed": n}


def _baseline_batch(runs, horizon, budget_s) -> dict:
    budget, walls = Budget(budget_s), []
    w0 = time.perf_counter()
    for m, _, p in runs:
        if budget.exceeded():
            break
        wall, _, _ = timed(lambda: simulate_mission(BaselineModel.from_config(overrides=p), m, horizon))
        walls.append(wall)
    return {"baseline_total_s": time.perf_counter() - w0, "baseline_per_mission_s": stats(walls), "baseline_completed": len(walls)}


# --------------------------------------------------------------------- swarm size
def scaling_rows(sizes: tuple[int, ...], horizon: float, budget_s: float, baseline: bool) -> list[dict]:
    """Build, compile, run and peak memory at each ``n_a``, each size in a fresh worker process."""
    worker = Path(__file__).with_name("_bench_worker.py")
    rows = []
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "rec.json"
            cmd = [sys.executable, str(worker), "--n-agents", str(n), "--horizon", str(horizon), "--out", str(out)]
            if not baseline:
                cmd.append("--no-baseline")
            shown = ["python", str(worker.relative_to(ROOT))] + cmd[2:]
            row = _row("swarm size", f"agents_{n}", f"n_a = {n}", " ".join(shown).replace(tmp, "TMP")
                       + f"  (fresh process, budget {budget_s:g} s)")
            proc = run_process(cmd, timeout=budget_s)
            rec = json.loads(out.read_text()) if out.exists() else {}
        done = rec.get("stages_done", [])
        row["stages_done"] = done
        m = row["measures"]
        for key in ("build_s", "compile_s", "run_s", "baseline_s", "rss_peak_mb", "rss_after_import_mb", "n_z",
                    "n_samples", "baseline_max_dt", "import_s"):
            if key in rec:
                m[key] = rec[key]
        if "run_walls_s" in rec:
            m["run_walls_s"] = stats(rec["run_walls_s"])
        if "rss_peak_mb" in rec and "rss_after_import_mb" in rec and "build" in done:
            m["rss_model_mb"] = rec["rss_peak_mb"] - rec["rss_after_import_mb"]
        if rec.get("size_range_raised"):
            row["notes"].append(rec["size_range_raised"])
        if proc["timed_out"]:
            row["status"] = OVER_BUDGET
            row["notes"].append(f"killed after {budget_s:g} s; stages completed: {', '.join(done) or 'none'}")
        elif proc["returncode"] != 0:
            row["status"] = ERROR
            row["notes"].append(proc["stderr"].strip().splitlines()[-1][:600] if proc["stderr"].strip() else
                                f"exit {proc['returncode']}")
        rows.append(row)
    return rows


def loglog_fit(rows: list[dict], key: str) -> dict | None:
    """Least-squares slope of ``log(measure)`` against ``log(n_a)`` over the sizes that measured it."""
    pts = [(int(r["id"].split("_")[1]), r["measures"][key]) for r in rows
           if key in r["measures"] and r["measures"][key] and r["measures"][key] > 0]
    if len(pts) < 2:
        return None
    n, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    slope, intercept = np.polyfit(n, y, 1)
    return {"exponent": float(slope), "prefactor": float(np.exp(intercept)), "sizes": [p[0] for p in pts]}


def plot_scaling(rows: list[dict], fits: dict, path: Path) -> None:
    """Log-log plot of build, compile, run (and baseline) time and model memory against ``n_a``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context({"font.size": 9}):
        fig, (ax, ax_mem) = plt.subplots(1, 2, figsize=(10, 4))
        for key, label, marker in (("build_s", "build", "o"), ("compile_s", "compile", "s"),
                                   ("run_s", "run one 40 s mission", "^"), ("baseline_s", "scipy baseline run", "v")):
            pts = [(int(r["id"].split("_")[1]), r["measures"][key]) for r in rows if r["measures"].get(key)]
            if not pts:
                continue
            n, y = zip(*pts)
            fit = fits.get(key)
            text = f"{label} (slope {fit['exponent']:.2f})" if fit else label
            line, = ax.loglog(n, y, marker=marker, label=text)
            if fit:
                grid = np.geomspace(min(n), max(n), 20)
                ax.loglog(grid, fit["prefactor"] * grid ** fit["exponent"], ls=":", color=line.get_color())
        over = [int(r["id"].split("_")[1]) for r in rows if r["status"] == OVER_BUDGET]
        for n in over:
            ax.axvline(n, color="grey", ls="--", lw=0.8)
            ax.text(n, ax.get_ylim()[1], " over budget", rotation=90, va="top", fontsize=7, color="grey")
        ax.set_xlabel("agents n_a")
        ax.set_ylabel("wall time (s)")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
        pts = [(int(r["id"].split("_")[1]), r["measures"]["rss_model_mb"]) for r in rows
               if r["measures"].get("rss_model_mb")]
        if pts:
            n, y = zip(*pts)
            ax_mem.loglog(n, y, marker="o")
        ax_mem.set_xlabel("agents n_a")
        ax_mem.set_ylabel("peak RSS above the import (MB)")
        ax_mem.grid(True, which="both", alpha=0.3)
        fig.suptitle("search and rescue: growth with the swarm size (one mission M^A, tau = 1)")
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)


# ---------------------------------------------------------------- certify, sweep
def cli_rows(group: str, jobs: list[tuple[str, str, list[str], float]]) -> list[dict]:
    """Run CLI commands ``(id, label, args, budget)`` in fresh processes; wall time of the whole command."""
    rows = []
    for rid, label, args, budget_s in jobs:
        cmd = [CLI] + args
        row = _row(group, rid, label, "hai-analysis " + " ".join(args) + f"  (fresh process, budget {budget_s:g} s)")
        proc = run_process(cmd, timeout=budget_s)
        row["measures"] = {"wall_s": proc["wall_s"], "cpu_s": proc["child_cpu_s"], "exit_code": proc["returncode"]}
        tail = (proc["stdout"].strip() or proc["stderr"].strip()).splitlines()
        if proc["timed_out"]:
            row["status"] = OVER_BUDGET
            row["notes"].append(f"killed after {budget_s:g} s")
        elif proc["returncode"] == 2:
            row["status"] = REFUSED
            row["notes"].append(" ".join(proc["stderr"].strip().splitlines()[-2:])[:600])
        elif proc["returncode"] not in (0, 1):
            row["status"] = ERROR
            row["notes"].append(" ".join(proc["stderr"].strip().splitlines()[-2:])[:600])
        elif tail:
            row["notes"].append("output: " + " | ".join(tail[:3])[:600])
        rows.append(row)
    return rows


def sweep_row(budget_s: float) -> list[dict]:
    """The full sweep of examples/sweep_example.toml through the CLI, in a fresh output folder."""
    from hai_analysis.validate import SweepSpec
    from hai_analysis.validate._sweep_runs import chunk_plan

    spec = SweepSpec.from_toml(SWEEP_SPEC)
    n_tasks, n_runs = len(chunk_plan(spec)), spec.n_runs
    with tempfile.TemporaryDirectory() as tmp:
        args = ["sweep", str(SWEEP_SPEC.relative_to(ROOT)), "--out", tmp, "--quiet"]
        row = _row("sweep", "sweep_example", f"full sweep of {SWEEP_SPEC.name} ({n_runs} runs, {n_tasks} tasks)",
                   "hai-analysis " + " ".join(args).replace(tmp, "TMP") + f"  (fresh process, budget {budget_s:g} s)")
        proc = run_process([CLI] + args, timeout=budget_s)
        parts = sum(1 for _ in Path(tmp).glob("parts-*/*.parquet"))
        has_table = (Path(tmp) / "runs.parquet").exists()
    row["measures"] = {"wall_s": proc["wall_s"], "tasks_done": parts if not has_table else n_tasks,
                       "tasks": n_tasks, "runs": n_runs}
    if proc["timed_out"]:
        row["status"] = OVER_BUDGET
        frac = parts / n_tasks
        row["measures"]["projected_total_s"] = budget_s / frac if parts else None
        row["notes"].append(f"killed after {budget_s:g} s with {parts} of {n_tasks} tasks written "
                            f"({parts * n_runs // n_tasks} runs); projected total = budget / fraction done")
    elif proc["returncode"] != 0:
        row["status"] = ERROR
        row["notes"].append(" ".join(proc["stderr"].strip().splitlines()[-2:])[:600])
    return [row]


# -------------------------------------------------------------------- import time
IMPORT_SNIPPET = ("import json, sys, time; t = time.perf_counter(); import hai_analysis.simulate; "
                  "print(json.dumps({'import_s': time.perf_counter() - t, 'cvxpy': 'cvxpy' in sys.modules, "
                  "'casadi': 'casadi' in sys.modules, 'modules': len(sys.modules)}))")


def import_rows(repeats: int) -> list[dict]:
    """Import time of ``hai_analysis.simulate`` in fresh interpreters, and whether cvxpy came along."""
    row = _row("import", "import_simulate", "import hai_analysis.simulate (fresh process)",
               f"python -c \"{IMPORT_SNIPPET}\"  x {repeats} (time measured inside the child; process wall too)")
    imports, walls, cvxpy, modules = [], [], set(), []
    for _ in range(repeats):
        proc = run_process([sys.executable, "-c", IMPORT_SNIPPET], timeout=120)
        if proc["returncode"] != 0:
            row["status"] = ERROR
            row["notes"].append(proc["stderr"].strip()[-600:])
            return [row]
        rec = json.loads(proc["stdout"].strip().splitlines()[-1])
        imports.append(rec["import_s"])
        walls.append(proc["wall_s"])
        cvxpy.add(rec["cvxpy"])
        modules.append(rec["modules"])
    row["measures"] = {"import_s": stats(imports), "process_wall_s": stats(walls),
                       "cvxpy_imported": sorted(cvxpy) == [True] if len(cvxpy) == 1 else "varies",
                       "modules_loaded": int(np.median(modules))}
    return [row]


# ------------------------------------------------------------------------ profile
def profile_mission(horizon: float, mission: str = "A", tau: float = 0.1) -> dict:
    """cProfile of one warm mission, toolkit and scipy baseline: top functions by own and cumulative time."""
    simulate_pkg, search_and_rescue, mission_initial_state = _toolkit()
    loop = search_and_rescue()
    sim = simulate_pkg.Simulator(loop.hybrid)
    params = {"tau_p": tau, "tau_c": tau}
    z0 = mission_initial_state(loop, mission, params=params)
    model = BaselineModel.from_config(overrides=params)
    out = _profile(lambda: sim.run(z0, (0.0, horizon), params=params))
    out.update(mission=mission, tau=tau, horizon=horizon,
               command=f"cProfile of Simulator.run, M^{mission}, tau = {tau:g}, {horizon:g} s, after a warm-up run")
    out["baseline"] = _profile(lambda: simulate_mission(model, mission, horizon))
    out["baseline"]["command"] = (f"cProfile of scipy_baseline.simulate_mission, M^{mission}, tau = {tau:g}, "
                                  f"{horizon:g} s, after a warm-up run")
    return out


def _profile(fn: Callable[[], object]) -> dict:
    fn()                                                # warm
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt

    def top(sort_key: str) -> list[dict]:
        entries = []
        for (file, line, name), (cc, nc, tt, ct, _callers) in st.stats.items():
            entries.append({"function": f"{Path(file).name}:{line}({name})" if line else name, "calls": nc,
                            "own_s": tt, "cumulative_s": ct})
        entries.sort(key=lambda e: e[sort_key], reverse=True)
        return entries[:PROFILE_TOP]

    return {"total_s": total, "by_own_time": top("own_s"), "by_cumulative_time": top("cumulative_s")}


def skipped(group: str, rid: str, label: str, why: str) -> dict:
    """A row that was not run, with the reason."""
    row = _row(group, rid, label, "-", status=SKIPPED)
    row["notes"].append(why)
    return row
