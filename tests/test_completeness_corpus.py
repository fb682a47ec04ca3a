"""The completeness benchmark (issue 8) in --quick mode: it runs and writes a well-formed CSV and summary.

Runs ``benchmarks/completeness_corpus.py --quick --out <tmp>`` as a user would (6 small loops, closed form
and tight).  Checks the form of the output, that every certified row was accepted by ``verify`` and that no
certificate is above the exact periodic limit.  No timing assertions.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "completeness_corpus.py"
#: Bounds a hang (the quick mode takes about half a minute); not a timing assertion.
QUICK_TIMEOUT_S = 600
KNOWN = {"certified", "not_certified", "solver_inaccurate", "solver_error", "numerical_error", "timeout", "crash",
         "refused", "skipped (cost)", "skipped (budget)", "skipped (size)"}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("completeness")
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)], capture_output=True, text=True,
                          timeout=QUICK_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with (out / "completeness_corpus.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return out, rows


def test_csv_has_every_loop_and_method(quick_run):
    _, rows = quick_run
    assert {r["method"] for r in rows} == {"closed-form", "tight"}
    loops = {r["loop"] for r in rows}
    assert len(loops) == 6
    assert len(rows) == 12
    assert {r["kind"] for r in rows} >= {"classic", "base", "time", "coord-1e6"}
    assert all(r["status"] in KNOWN for r in rows)
    assert not [r for r in rows if r["status"] == "crash"]


def test_certified_rows_verified_and_never_above_exact(quick_run):
    _, rows = quick_run
    cert = [r for r in rows if r["status"] == "certified"]
    assert cert
    for r in cert:
        assert r["verified"] == "True", r
        assert r["above_exact"] == "False" and r["above_exact_ref"] == "False", r
        tau, exact = float(r["tau_star"]), float(r["exact"])
        assert tau > 0 and (math.isinf(exact) or tau <= exact), r


def test_markdown_summary(quick_run):
    out, _ = quick_run
    md = (out / "completeness_corpus.md").read_text()
    assert "status: **complete**" in md
    for needle in ("## Per method", "by size band", "by scaling kind", "above exact", "command:", "machine:"):
        assert needle in md
    assert not list(out.glob("*.tmp"))
