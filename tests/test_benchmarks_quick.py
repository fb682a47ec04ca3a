"""The benchmark command in --quick mode: it runs and writes well-formed results.

Runs ``benchmarks/run_all.py --quick --out <tmp>`` as a user would, so the
benchmarks cannot rot unnoticed.  Checks only the form of the output (every
group present, known outcomes, no row that failed with an error, the Markdown
tables and the plot written); it never asserts a timing.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

RUN_ALL = Path(__file__).resolve().parents[1] / "benchmarks" / "run_all.py"
#: The quick mode takes a few seconds; this bounds a hang, it is not a timing assertion.
QUICK_TIMEOUT_S = 300
#: Row groups every run writes (rows that are not run in quick mode are written as "skipped").
GROUPS = {"import", "one mission", "batch", "swarm size", "certify", "sweep"}
#: Outcomes a row may have.
STATUSES = {"ok", "over budget", "skipped", "error", "refused"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    proc = subprocess.run([sys.executable, str(RUN_ALL), "--quick", "--out", str(out)], capture_output=True,
                          text=True, timeout=QUICK_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_results_json_is_well_formed(quick_run):
    data = json.loads((quick_run / "results.json").read_text())
    assert data["mode"] == "quick"
    assert data["machine"]["cpu_model"] and data["machine"]["python"]
    assert data["machine"]["packages"]["numpy"]
    assert {r["group"] for r in data["rows"]} == GROUPS
    for row in data["rows"]:
        assert row["status"] in STATUSES, row
        assert row["status"] != "error", (row["label"], row["notes"], row.get("traceback"))
        assert row["command"]
    missions = [r for r in data["rows"] if r["group"] == "one mission"]
    assert len(missions) == 6
    for row in missions:
        m = row["measures"]
        assert m["toolkit_s"]["n"] == m["baseline_s"]["n"] == m["speedup_vs_scipy"]["n"] >= 1
        assert m["toolkit_s"]["min"] <= m["toolkit_s"]["median"] <= m["toolkit_s"]["max"]
        assert m["max_sample_dt_s"] is not None, row["notes"]
    assert "run_s" in data["fits"]
    assert {t["target"] for t in data["targets"]} >= {"one mission vs scipy", "1,000 missions",
                                                      "import hai_analysis.simulate"}
    assert data["profile"]["by_own_time"]


def test_markdown_and_plot_are_written(quick_run):
    md = (quick_run / "results.md").read_text()
    for heading in ("# Benchmark results (quick mode)", "## Targets of issue 9", "## One mission", "## Batch",
                    "## Swarm size", "## Import", "## Profile of one mission"):
        assert heading in md
    assert "date:" in md and "machine:" in md
    assert (quick_run / "scaling.png").read_bytes()[:8] == PNG_MAGIC
