"""Cost of certifying a linear loop file from the CLI, by number of states: wall, CPU, peak memory.

Each row writes a random LQR loop (:func:`hai_analysis.certify.random_loop`, ``m = max(1, n // 4)`` inputs,
seed 0) to a loop file and runs, in a fresh process under ``/usr/bin/time``::

    hai-analysis certify LOOP --method METHOD --max-memory 1T --json --out CERT
    hai-analysis verify CERT LOOP --json

``--max-memory 1T`` so that the resource estimate does not refuse the row being measured.  The measurements
feed the cost model of :mod:`hai_analysis.certify.linear._resources` (its ``MEASURED`` table: copy the rows printed
here).  Not a test: nothing asserts a time.

Usage::

    .venv/bin/python benchmarks/loop_size.py --method lifted --states 20,30,40,60
    .venv/bin/python benchmarks/loop_size.py --method closed-form --states 20,40,60 --out benchmarks/loop_size.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "hai_analysis.cli"]


def timed_run(cmd: list[str]) -> dict:
    """``/usr/bin/time`` of one command: wall and CPU seconds, peak resident MB, exit code, stdout."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        proc = subprocess.run(["/usr/bin/time", "-o", tf.name, "-f", "%e %U %S %M", *cmd], capture_output=True,
                              text=True, cwd=ROOT)
        wall, user, sys_s, rss_kb = tf.read().split()[-4:]
    return {"wall_s": float(wall), "cpu_s": float(user) + float(sys_s), "peak_mb": float(rss_kb) / 1024,
            "rc": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr[-2000:]}


def row(n: int, method: str, work: Path) -> dict:
    """Certify and verify one ``n``-state loop file."""
    from hai_analysis.certify import random_loop

    loop = random_loop(np.random.default_rng(0), n, max(1, n // 4), name=f"lqr-{n}")
    path = work / f"lqr-{n}.loop.json"
    path.write_text(json.dumps(loop.to_dict()))
    cert = work / f"lqr-{n}.{method}.json"
    run = timed_run([*CLI, "certify", str(path), "--method", method, "--max-memory", "1T", "--json", "--out",
                     str(cert), "--force"])
    out = {"n_states": n, "method": method, "certify": {k: run[k] for k in ("wall_s", "cpu_s", "peak_mb", "rc")}}
    if run["rc"] == 0:
        data = json.loads(run["stdout"])
        out["status"], out["tau_star"] = data.get("status"), data.get("tau_star")
        out["tau_periodic_exact"] = data.get("tau_periodic_exact")
        ver = timed_run([*CLI, "verify", str(cert), str(path), "--json"])
        out["verify"] = {k: ver[k] for k in ("wall_s", "cpu_s", "peak_mb", "rc")}
    else:
        out["status"], out["stderr"] = "failed", run["stderr"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="lifted", choices=["lifted", "closed-form", "tight"])
    ap.add_argument("--states", default="20,30,40,60", help="comma-separated state counts")
    ap.add_argument("--out", type=Path, default=None, help="append the rows to this JSON file")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.states.split(",")):
            r = row(n, args.method, Path(tmp))
            rows.append(r)
            c, v = r["certify"], r.get("verify", {})
            print(f"{args.method:12s} n={n:3d} status={r['status']} tau*={r.get('tau_star')} "
                  f"(exact {r.get('tau_periodic_exact')}) certify: {c['wall_s']:.0f} s wall, {c['cpu_s']:.0f} s CPU, "
                  f"{c['peak_mb']:.0f} MB; verify: {v.get('wall_s', float('nan')):.0f} s wall, "
                  f"{v.get('cpu_s', float('nan')):.0f} s CPU, {v.get('peak_mb', float('nan')):.0f} MB, "
                  f"rc={v.get('rc')}", flush=True)
    if args.out is not None:                  # the file is {date, machine, command, rows: [...]}
        old = json.loads(args.out.read_text()) if args.out.exists() else {"rows": []}
        old["rows"] = list(old.get("rows", [])) + rows
        args.out.write_text(json.dumps(old, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
