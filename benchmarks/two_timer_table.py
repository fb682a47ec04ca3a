"""Small gain against two timers on every two-sampler model, through the command line.

    python benchmarks/two_timer_table.py [--runs 100] [--tau-hi 32] [--out benchmarks/two_timer_table.md]

For each built-in two-sampler model and each example model file (``examples/models/*.toml`` except the
twins of built-ins), one at a time:

    hai-analysis certify MODEL --no-front --out WORK/sg.json --json                          (small gain)
    hai-analysis certify MODEL --method two-timer --no-front --tau-hi T --out WORK/tt.json --json
    hai-analysis verify WORK/tt.json [MODEL] --json                                          (if certified)
    hai-analysis validate WORK/tt.json [MODEL] --runs RUNS --json                            (if certified)

and prints a Markdown table of the common tau*, the decay rates, the exit codes and the wall times.
The small gain searches up to ``tau_hi = 8 s`` (its default); the two-timer search up to ``--tau-hi``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILTINS = ("search_and_rescue", "linear_hai", "hover_trust")
#: Example files that are twins of built-in models (symbolic links), or have no equilibrium (FOH).
SKIP_FILES = ("linear_hai.toml", "search_and_rescue.toml", "hover_trust.toml", "tabuada2007.toml")


def _run(argv: list[str]) -> tuple[int, float, dict | None, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    try:
        data = json.loads(proc.stdout)
    except json.JSONDecodeError:
        data = None
    return proc.returncode, wall, data, (proc.stderr.strip().splitlines() or [""])[-1]


def _tau(data) -> str:
    if not data or data.get("status") != "certified":
        return "not certified" if data else "error"
    t = data["taus"]
    return f"{t['plant']:.4g} / {t['commander']:.4g}"


def main(argv=None) -> int:
    """Run every model, print (and with --out write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--tau-hi", type=float, default=32.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    exe = str(Path(sys.executable).with_name("hai-analysis"))
    models = list(BUILTINS) + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "examples" / "models").glob("*.toml")
                                     if p.name not in SKIP_FILES)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for k, model in enumerate(models):
            w = Path(work) / str(k)
            extra = [] if model in BUILTINS else [model]
            sg = _run([exe, "certify", model, "--no-front", "--out", str(w / "sg.json"), "--json", "--quiet"])
            tt = _run([exe, "certify", model, "--method", "two-timer", "--no-front", "--tau-hi", str(args.tau_hi),
                       "--out", str(w / "tt.json"), "--json", "--quiet"])
            ver = val = (None, 0.0, None, "")
            if tt[2] and tt[2].get("status") == "certified":
                ver = _run([exe, "verify", str(w / "tt.json"), *extra, "--json"])
                val = _run([exe, "validate", str(w / "tt.json"), *extra, "--runs", str(args.runs), "--json",
                            "--quiet"])
            rows.append({"model": model, "sg": sg, "tt": tt, "verify": ver, "validate": val})
            print(f"{model}: small gain {_tau(sg[2])} ({sg[1]:.0f} s), two timers {_tau(tt[2])} ({tt[1]:.0f} s)",
                  file=sys.stderr, flush=True)
    lines = [f"Produced by `python benchmarks/two_timer_table.py --runs {args.runs} --tau-hi {args.tau_hi:g}` "
             f"on {time.strftime('%Y-%m-%d')} (wall-clock seconds on a shared two-core machine).", "",
             "| model | small gain tau_p* / tau_c* [s] | two timers tau_p* / tau_c* [s] | two-timer decay rate [1/s] "
             "| verify | validate | exit codes sg / tt / verify / validate | times [s] sg / tt / verify / validate |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tt = r["tt"][2] or {}
        ver = r["verify"][2]
        val = r["validate"][2]
        why = "" if tt.get("status") == "certified" else f" ({(tt.get('reason') or r['tt'][3])[:120]})"
        lines.append(
            f"| `{r['model']}` | {_tau(r['sg'][2])} | {_tau(tt or None)}{why} | "
            f"{format(tt['decay_rate'], '.3g') if tt.get('status') == 'certified' else '-'} | "
            f"{'accepted' if ver and ver.get('accepted') else '-' if ver is None else 'rejected'} | "
            f"{(str(val['arcs']) + ' arcs ' + ('passed' if val['passed'] else 'FAILED')) if val else '-'} | "
            f"{r['sg'][0]} / {r['tt'][0]} / {r['verify'][0] if r['verify'][0] is not None else '-'} / "
            f"{r['validate'][0] if r['validate'][0] is not None else '-'} | "
            f"{r['sg'][1]:.0f} / {r['tt'][1]:.0f} / {r['verify'][1]:.0f} / {r['validate'][1]:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
