"""Run every benchmark of issue 9 and write ``results.md`` and ``results.json``.

One command::

    .venv/bin/python benchmarks/run_all.py            # full mode, ~25 min, writes benchmarks/results.*
    .venv/bin/python benchmarks/run_all.py --quick    # tiny sizes, a few seconds (what the tests run)

Rows (see ``benchmarks/README.md`` for what each measures): one mission of
M^A, M^B, M^C at tau = 0.1 and 1 (toolkit vs the scipy baseline of
:mod:`scipy_baseline`, interleaved in one process); batches of 100 and 1,000
missions with seeded commanders; ``n_a`` = 10 ... 1,000 agents (build, compile,
run, peak memory, log-log exponents and ``scaling.png``); certify and
tau-bounds of the example; the full sweep of ``examples/sweep_example.toml``;
the import time of ``hai_analysis.simulate``; a cProfile of one mission.  Rows
that would take too long run under a per-row wall-time budget and are
recorded as "over budget" (with what they completed) instead of hanging.
Nothing here asserts a timing.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import _bench_rows as rows_mod
from _bench_common import OK, OVER_BUDGET, ROOT, dump_json, fmt_s, fmt_stats, machine

#: Format version of results.json.
RESULTS_VERSION = 1
#: Default output folder.
HERE = Path(__file__).resolve().parent

#: Targets of issue 9 (measured here, never asserted by tests).
TARGET_SPEEDUP = 20.0            # one mission at least 20x faster than the scipy baseline
TARGET_BATCH_1000_S = 10.0       # 1,000 missions under 10 s
TARGET_BUILD_1000_S = 10.0       # building the loop for 1,000 agents under 10 s
TARGET_RUN_1000_S = 5.0          # one 40 s mission at 1,000 agents under 5 s
TARGET_RUN_EXPONENT = 1.2        # growth exponent of the run time in n_a at most 1.2
TARGET_SWEEP_S = 60.0            # the full 3,000-run sweep under 1 minute
TARGET_IMPORT_S = 1.0            # import of hai_analysis.simulate under 1 s


#: The paper's swarm size.
PAPER_AGENTS = 10
#: Groups that ``--only`` can re-measure.
GROUPS = ("import", "one mission", "batch", "swarm size", "certify", "sweep", "profile")


@dataclass(frozen=True)
class Mode:
    """Sizes, repeats and budgets of one benchmark mode (all budgets are wall seconds)."""

    name: str
    horizon: float                       # s, missions of the one-mission, batch and profile rows
    mission_repeats: int                 # interleaved pairs per one-mission row
    batch_sizes: tuple[int, ...]
    batch_horizon: float
    batch_budget_s: dict = field(default_factory=dict)    # per batch size, per side
    baseline_batch_sizes: tuple[int, ...] = ()
    agents: tuple[int, ...] = ()
    agents_horizon: float = 40.0
    agents_budget_s: float = 0.0
    agents_baseline: bool = True
    certify_agents: tuple[int, ...] = ()
    certify_budget_s: dict = field(default_factory=dict)  # per n_a, per command
    sweep_budget_s: float | None = None
    import_repeats: int = 5


FULL = Mode("full", horizon=40.0, mission_repeats=7, batch_sizes=(100, 1000), batch_horizon=40.0,
            batch_budget_s={100: 150.0, 1000: 200.0}, baseline_batch_sizes=(100,),
            agents=(10, 30, 100, 300, 1000), agents_horizon=40.0, agents_budget_s=120.0,
            certify_agents=(10, 100, 1000), certify_budget_s={10: 180.0, 100: 120.0, 1000: 600.0},
            sweep_budget_s=240.0, import_repeats=5)
QUICK = Mode("quick", horizon=2.5, mission_repeats=2, batch_sizes=(3, 6), batch_horizon=1.0,
             batch_budget_s={3: 30.0, 6: 30.0}, baseline_batch_sizes=(3,), agents=(3, 6),
             agents_horizon=1.0, agents_budget_s=60.0, certify_agents=(), sweep_budget_s=None, import_repeats=1)


def run(mode: Mode, out_dir: Path, argv: list[str], only: tuple[str, ...] = ()) -> dict:
    """Run every row of ``mode`` (or the groups ``only``), write the results into ``out_dir``, return them.

    With ``only`` the other rows are kept from the ``results.json`` already in
    ``out_dir`` (which must be of the same mode); the re-measured groups, their
    date and command are listed under ``remeasured``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    now = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    command = "python " + " ".join(shlex.quote(a) for a in ["benchmarks/run_all.py", *argv])
    if only:
        result = json.loads((out_dir / "results.json").read_text())
        if result["mode"] != mode.name:
            raise SystemExit(f"--only: {out_dir / 'results.json'} is of {result['mode']} mode, not {mode.name}")
        result["rows"] = [r for r in result["rows"] if r["group"] not in only]
        result.setdefault("remeasured", []).append({"groups": list(only), "date": now, "command": command,
                                                    "loadavg_start": list(os.getloadavg())})
        result["remeasured"] = _in_effect(result["remeasured"])
    else:
        result = {"version": RESULTS_VERSION, "mode": mode.name, "date": now, "command": command,
                  "machine": machine(), "settings": _mode_dict(mode), "rows": [], "fits": {}, "profile": None}

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - started:7.1f} s] {msg}", flush=True)

    steps = [
        ("import", lambda: rows_mod.import_rows(mode.import_repeats)),
        ("one mission", lambda: rows_mod.one_mission_rows(mode.horizon, mode.mission_repeats)),
        ("batch", lambda: [r for n in mode.batch_sizes for r in rows_mod.batch_rows(
            (n,), mode.batch_horizon, mode.batch_budget_s[n], mode.baseline_batch_sizes)]),
        ("swarm size", lambda: rows_mod.scaling_rows(mode.agents, mode.agents_horizon, mode.agents_budget_s,
                                                    mode.agents_baseline)),
        ("certify", lambda: _certify_rows(mode)),
        ("sweep", lambda: rows_mod.sweep_row(mode.sweep_budget_s) if mode.sweep_budget_s else
         [rows_mod.skipped("sweep", "sweep_example", "full sweep of sweep_example.toml",
                           "run only in full mode (13 min today)")]),
    ]
    for name, step in steps:
        if only and name not in only:
            continue
        log(f"{name} ...")
        new = step()
        for r in new:
            log(f"  {r['label']}: {r['status']}")
        result["rows"].extend(new)
        _write(result, out_dir)        # partial results survive an interrupted run
    if not only or "swarm size" in only:
        scaling = [r for r in result["rows"] if r["group"] == "swarm size"]
        result["fits"] = {}
        for key in ("build_s", "compile_s", "run_s", "baseline_s", "rss_model_mb"):
            fit = rows_mod.loglog_fit(scaling, key)
            if fit:
                result["fits"][key] = fit
        rows_mod.plot_scaling(scaling, result["fits"], out_dir / "scaling.png")
    if not only or "profile" in only:
        log("profile ...")
        try:
            result["profile"] = rows_mod.profile_mission(mode.horizon)
        except Exception as exc:  # the profile is information; it must not lose the table
            result["profile"] = {"error": f"{type(exc).__name__}: {exc}"}
    result["targets"] = targets(result)
    if only:
        result["remeasured"][-1]["wall_s"] = time.perf_counter() - started
    else:
        result["machine"]["loadavg_end"] = list(os.getloadavg())
        result["total_wall_s"] = time.perf_counter() - started
    _write(result, out_dir)
    log(f"wrote {out_dir / 'results.md'} and results.json")
    return result


def _in_effect(entries: list[dict]) -> list[dict]:
    """Re-measure records with the groups a later re-measure replaced removed (empty records dropped)."""
    seen: set[str] = set()
    kept = []
    for e in reversed(entries):
        groups = [g for g in e["groups"] if g not in seen]
        seen.update(e["groups"])
        if groups:
            kept.append({**e, "groups": groups})
    return kept[::-1]


def _certify_rows(mode: Mode) -> list[dict]:
    if not mode.certify_agents:
        return [rows_mod.skipped("certify", "certify", "certify and tau-bounds", "run only in full mode")]
    jobs = []
    for n in mode.certify_agents:
        # the region radius is the default, by size (0.1 km at 10 agents, 0.031 at 100, 0.0031 at 1,000)
        sets = [] if n == PAPER_AGENTS else ["--set", f"n_agents={n}"]
        budget = mode.certify_budget_s[n]
        jobs.append((f"certify_{n}", f"certify search_and_rescue, n_a = {n}",
                     ["certify", "search_and_rescue", "--no-front", "--quiet", *sets], budget))
        jobs.append((f"tau_bounds_{n}", f"tau-bounds search_and_rescue, n_a = {n}",
                     ["tau-bounds", "search_and_rescue", "--quiet", *sets], budget))
    return rows_mod.cli_rows("certify", jobs)


def _mode_dict(mode: Mode) -> dict:
    d = {k: getattr(mode, k) for k in mode.__dataclass_fields__}
    for k in ("batch_budget_s", "certify_budget_s"):
        d[k] = {str(a): b for a, b in d[k].items()}
    return d


# ------------------------------------------------------------------------ targets
def _find(result: dict, rid: str) -> dict | None:
    return next((r for r in result["rows"] if r["id"] == rid), None)


def _target(name: str, goal: str, measured: float | None, limit: float, lower_is_better: bool = True,
            text: str | None = None, how: str = "") -> dict:
    if measured is None or not math.isfinite(measured):
        return {"target": name, "goal": goal, "measured": text or "not measured", "met": None, "factor": None,
                "how": how}
    met = measured <= limit if lower_is_better else measured >= limit
    factor = measured / limit if lower_is_better else limit / measured
    return {"target": name, "goal": goal, "measured": text or f"{measured:.3g}", "value": measured, "met": met,
            "factor": factor, "how": how}


def a_budget(row: dict) -> float:
    """The wall-time budget a subprocess row was killed at (from its command text)."""
    return float(row["command"].rsplit("budget ", 1)[1].split(" ")[0].rstrip(")"))


def targets(result: dict) -> list[dict]:
    """The issue's targets against this run's numbers; ``factor`` > 1 is how many times it is missed."""
    out = []
    speedups = [(r["label"], r["measures"]["speedup_vs_scipy"]["median"]) for r in result["rows"]
                if r["group"] == "one mission" and r["status"] == OK and r["measures"].get("speedup_vs_scipy", {}).get("n")]
    if speedups:
        worst = min(speedups, key=lambda s: s[1])
        out.append(_target("one mission vs scipy", f">= {TARGET_SPEEDUP:g}x faster", worst[1], TARGET_SPEEDUP,
                           lower_is_better=False, text=f"{worst[1]:.2f}x (worst: {worst[0]}); best "
                           f"{max(s[1] for s in speedups):.2f}x", how="median of interleaved pairs"))
    else:
        out.append(_target("one mission vs scipy", f">= {TARGET_SPEEDUP:g}x faster", None, TARGET_SPEEDUP))
    b = _find(result, "batch_1000")
    if b and "toolkit_total_s" in b["measures"]:
        m = b["measures"]
        value = m["toolkit_total_s"] if m.get("completed") == 1000 else m.get("projected_total_s")
        label = fmt_s(value) + ("" if m.get("completed") == 1000 else f" projected ({m.get('completed')} done in budget)")
        out.append(_target("1,000 missions", f"< {TARGET_BATCH_1000_S:g} s", value, TARGET_BATCH_1000_S, text=label,
                           how=b.get("api", "")))
    else:
        out.append(_target("1,000 missions", f"< {TARGET_BATCH_1000_S:g} s", None, TARGET_BATCH_1000_S))
    a = _find(result, "agents_1000")
    fits = result.get("fits", {})
    for key, name, limit in (("build_s", "1,000 agents: build", TARGET_BUILD_1000_S),
                             ("run_s", "1,000 agents: one 40 s mission", TARGET_RUN_1000_S)):
        value = a["measures"].get(key) if a else None
        if value is not None:
            out.append(_target(name, f"< {limit:g} s", value, limit))
            continue
        over = bool(a and a["status"] == OVER_BUDGET)
        t = _target(name, f"< {limit:g} s", None, limit)
        if fits.get(key):
            guess = fits[key]["prefactor"] * 1000 ** fits[key]["exponent"]
            t["measured"] = (f"not measured ({'over budget at 1,000' if over else '1,000 not run'}); "
                             f"{fmt_s(guess)} extrapolated from n_a = {fits[key]['sizes']}")
            t["extrapolated"] = guess
        if over and key == "build_s":       # the build alone used the whole budget: missed, by at least this much
            t.update(met=False, factor=a_budget(a) / limit,
                     measured=t["measured"] + f"; > {a_budget(a):g} s (budget) measured")
        out.append(t)
    fit = fits.get("run_s")
    out.append(_target("run-time exponent in n_a", f"<= {TARGET_RUN_EXPONENT}", fit["exponent"] if fit else None,
                       TARGET_RUN_EXPONENT, text=f"{fit['exponent']:.2f} (sizes {fit['sizes']})" if fit else None))
    s = _find(result, "sweep_example")
    if s and s["status"] in (OK, OVER_BUDGET) and "wall_s" in s["measures"]:
        value = s["measures"]["wall_s"] if s["status"] == OK else s["measures"].get("projected_total_s")
        text = fmt_s(value) + ("" if s["status"] == OK else " projected from the tasks done in the budget")
        out.append(_target("full sweep (3,000 runs)", f"< {TARGET_SWEEP_S:g} s", value, TARGET_SWEEP_S, text=text))
    else:
        out.append(_target("full sweep (3,000 runs)", f"< {TARGET_SWEEP_S:g} s", None, TARGET_SWEEP_S))
    i = _find(result, "import_simulate")
    value = i["measures"]["import_s"]["median"] if i and i["measures"].get("import_s", {}).get("n") else None
    cv = i["measures"].get("cvxpy_imported") if i else None
    out.append(_target("import hai_analysis.simulate", f"< {TARGET_IMPORT_S:g} s, no cvxpy", value, TARGET_IMPORT_S,
                       text=f"{fmt_s(value)}, cvxpy imported: {cv}" if value is not None else None))
    return out


# ----------------------------------------------------------------------- writing
def _write(result: dict, out_dir: Path) -> None:
    dump_json(out_dir / "results.json", result)
    (out_dir / "results.md").write_text(markdown(result))


def _notes(r: dict) -> str:
    return "; ".join(r["notes"]).replace("|", "/").replace("\n", " ")


def markdown(result: dict) -> str:
    """The results as Markdown tables (the same numbers as results.json)."""
    mc = result["machine"]
    pk = ", ".join(f"{k} {v}" for k, v in mc["packages"].items() if v)
    lines = [
        f"# Benchmark results ({result['mode']} mode)", "",
        f"- date: {result['date']}",
        f"- command: `{result['command']}`" + (f" (total {fmt_s(result.get('total_wall_s'))})"
                                               if result.get("total_wall_s") else ""),
        f"- machine: {mc['cpu_model']}, {mc['logical_cpus']} logical CPUs ({mc['usable_cpus']} usable), "
        f"{mc['platform']}; load average at start {_load(mc.get('loadavg_start'))}, end {_load(mc.get('loadavg_end'))}",
        f"- Python {mc['python']}; {pk}",
        *[f"- re-measured {', '.join(x['groups'])}: {x['date']}, `{x['command']}`, load average at start "
          f"{_load(x.get('loadavg_start'))}" for x in result.get("remeasured", [])],
        "- times are wall seconds, median [min–max] (n repeats); speed-up = scipy baseline time / toolkit time "
        "(> 1: the toolkit is faster), per interleaved pair, same process. The machine is shared: compare "
        "ratios, not absolute times.", "",
    ]
    if result.get("targets"):
        lines += ["## Targets of issue 9", "", "| target | goal | measured | met | missed by |", "|---|---|---|---|---|"]
        for t in result["targets"]:
            met = "–" if t["met"] is None else ("yes" if t["met"] else "no")
            miss = "–" if t["met"] in (None, True) else (f"> {t['factor']:.3g}x" if "(budget)" in str(t["measured"])
                                                          else f"{t['factor']:.3g}x")
            lines.append(f"| {t['target']} | {t['goal']} | {t['measured']} | {met} | {miss} |")
        lines.append("")
    groups = {g: [] for g in GROUPS}
    for r in result["rows"]:
        groups.setdefault(r["group"], []).append(r)
    groups = {g: rs for g, rs in groups.items() if rs}
    for g, rs in groups.items():
        lines += _group_md(g, rs, result)
    prof = result.get("profile")
    if prof and "by_own_time" in prof:
        lines += ["## Profile of one mission", ""]
        for p in (prof, prof.get("baseline")):
            if not p:
                continue
            lines += [f"{p['command']}: {fmt_s(p['total_s'])} under the profiler.", "",
                      "| function (by own time) | calls | own | cumulative |", "|---|---|---|---|"]
            for e in p["by_own_time"]:
                lines.append(f"| `{e['function']}` | {e['calls']} | {fmt_s(e['own_s'])} | {fmt_s(e['cumulative_s'])} |")
            lines += ["", "| function (by cumulative time) | calls | own | cumulative |", "|---|---|---|---|"]
            for e in p["by_cumulative_time"]:
                lines.append(f"| `{e['function']}` | {e['calls']} | {fmt_s(e['own_s'])} | {fmt_s(e['cumulative_s'])} |")
            lines.append("")
    elif prof:
        lines += ["## Profile of one mission", "", f"failed: {prof.get('error')}", ""]
    return "\n".join(lines) + "\n"


def _outcome(r: dict) -> str:
    """What a CLI row concluded, read from its output: certified / not certified / completed / –."""
    text = " ".join(r["notes"])
    if "not_certified" in text or "not certified" in text:
        return "not certified"
    if "certified" in text:
        return "certified"
    return "completed" if r["status"] == OK else "–"


def _load(v) -> str:
    return "–" if not v else "/".join(f"{x:.2f}" for x in v)


def _group_md(group: str, rs: list[dict], result: dict) -> list[str]:
    out = [f"## {group[0].upper() + group[1:]}", ""]
    if group == "one mission":
        out += ["| row | toolkit | scipy baseline | speed-up | samples | max sample dt | status | notes |",
                "|---|---|---|---|---|---|---|---|"]
        for r in rs:
            m = r["measures"]
            dtv = m.get("max_sample_dt_s")
            out.append(f"| {r['label']} | {fmt_stats(m.get('toolkit_s'))} | {fmt_stats(m.get('baseline_s'))} | "
                       f"{fmt_stats(m.get('speedup_vs_scipy'), unit='x')} | {m.get('samples', '–')} | "
                       f"{'–' if dtv is None else f'{dtv:.1e} s'} | {r['status']} | {_notes(r)} |")
    elif group == "batch":
        out += ["| row | API | toolkit total (wall) | toolkit CPU | per mission | scipy total | speed-up | status | notes |",
                "|---|---|---|---|---|---|---|---|---|"]
        for r in rs:
            m = r["measures"]
            sp = m.get("speedup_vs_scipy")
            done = m.get("completed")
            total = fmt_s(m.get("toolkit_total_s")) + (f" ({done} done)" if done is not None and r["status"] != OK else "")
            if "loop_total_s" in m:
                r = {**r, "notes": r["notes"] + [f"same missions through a Python loop over Simulator.run: "
                                                 f"{fmt_s(m['loop_total_s'])} ({m['loop_completed']} done)"]}
            out.append(f"| {r['label']} | {r.get('api', '–')} | {total} | {fmt_s(m.get('toolkit_cpu_s'))} | "
                       f"{fmt_stats(m.get('toolkit_per_mission_s'))} | "
                       f"{fmt_s(m.get('baseline_total_s'))} | {'–' if sp is None else f'{sp:.2f}x'} | {r['status']} | "
                       f"{_notes(r)} |")
    elif group == "swarm size":
        out += ["| n_a | states | build | compile | run (40 s mission) | scipy run | peak RSS above import | status | notes |",
                "|---|---|---|---|---|---|---|---|---|"]
        for r in rs:
            m = r["measures"]
            mem = f"{m['rss_model_mb']:.0f} MB" if "rss_model_mb" in m and "build" in r.get("stages_done", []) else "–"
            run = fmt_stats(m["run_walls_s"]) if "run_walls_s" in m else fmt_s(m.get("run_s"))
            out.append(f"| {r['label']} | {m.get('n_z', '–')} | {fmt_s(m.get('build_s'))} | {fmt_s(m.get('compile_s'))} | "
                       f"{run} | {fmt_s(m.get('baseline_s'))} | {mem} | {r['status']} | {_notes(r)} |")
        fits = result.get("fits", {})
        if fits:
            out += ["", "Log–log least-squares exponents (time or memory ∝ n_a^k): " + "; ".join(
                f"{k} k = {v['exponent']:.2f} (sizes {v['sizes']})" for k, v in fits.items()) + ". Plot: `scaling.png`."]
    elif group in ("certify", "sweep"):
        out += ["| row | wall | exit code | outcome | status | notes |", "|---|---|---|---|---|---|"]
        for r in rs:
            m = r["measures"]
            out.append(f"| {r['label']} | {fmt_s(m.get('wall_s'))} | {m.get('exit_code', '–')} | {_outcome(r)} | "
                       f"{r['status']} | {_notes(r)} |")
    elif group == "import":
        out += ["| row | import (in child) | process wall | cvxpy imported | modules | status |",
                "|---|---|---|---|---|---|"]
        for r in rs:
            m = r["measures"]
            out.append(f"| {r['label']} | {fmt_stats(m.get('import_s'))} | {fmt_stats(m.get('process_wall_s'))} | "
                       f"{m.get('cvxpy_imported', '–')} | {m.get('modules_loaded', '–')} | {r['status']} |")
    out += ["", "Commands:", ""] + [f"- {r['label']}: `{r['command']}`" for r in rs] + [""]
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--quick`` for tiny sizes, ``--out`` for the output folder."""
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes, a few seconds (what the tests run)")
    parser.add_argument("--out", type=Path, default=HERE, help="folder for results.md, results.json, scaling.png")
    parser.add_argument("--only", action="append", choices=GROUPS, default=[],
                        help="re-measure only this group (repeatable) and merge it into the results in --out")
    parser.add_argument("--markdown-only", action="store_true",
                        help="re-derive the targets and rewrite results.md from the results.json in --out, "
                             "measuring nothing")
    args = parser.parse_args(argv)
    os.chdir(ROOT)
    out = args.out.resolve()
    if args.markdown_only:
        result = json.loads((out / "results.json").read_text())
        result["targets"] = targets(result)
        _write(result, out)
        return
    run(QUICK if args.quick else FULL, out, argv, tuple(args.only))


if __name__ == "__main__":
    main()
