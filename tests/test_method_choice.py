"""Issue 22: the best method by default, and an explicit method that does not apply refused (never replaced)."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis.cli import main

LOOP_FILE = Path(__file__).resolve().parent.parent / "certificates" / "linear" / "tabuada2007.loop.json"


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("model", [LOOP_FILE, "tabuada2007"])
def test_one_sampler_loops_take_the_lifted_method_by_default(model):
    res = _run("certify", model, "--json", "--quiet")
    assert res.exit_code == 0, res.output
    cert = json.loads(res.output)
    assert cert["method"] == "lifted" and cert["status"] == "certified"
    # 0.999 of the exact periodic limit 0.59490 s (the tight method's 0.3753 s was the old default)
    assert 0.99 * cert["tau_periodic_exact"] <= cert["tau_star"] <= cert["tau_periodic_exact"]


@pytest.mark.parametrize("model,method,allowed", [
    ("linear_hai", "lifted", "small-gain, two-timer"),
    ("linear_hai", "tight", "small-gain, two-timer"),
    (LOOP_FILE, "small-gain", "lifted, tight, closed-form"),
    (LOOP_FILE, "two-timer", "lifted, tight, closed-form"),
    ("tabuada2007", "small-gain", "lifted, tight, closed-form"),
])
def test_a_method_that_does_not_apply_is_refused(model, method, allowed, tmp_path):
    out = tmp_path / "c.json"
    res = _run("certify", model, "--method", method, "--no-front", "--out", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert f"--method {method} does not apply" in res.output and allowed in res.output
    assert not out.exists()


def test_tau_bounds_of_a_loop_file_reports_the_default_method():
    res = _run("tau-bounds", LOOP_FILE, "--json", "--quiet")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert {"closed-form", "tight", "lifted"} <= set(data)
    assert data["lifted"]["tau_star"] > data["tight"]["tau_star"] > data["closed-form"]["tau_star"]
