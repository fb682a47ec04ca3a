"""Every CLI command on a built-in model whose tau parameters are not called tau_p / tau_c.

``linear_hai`` names them ``h_status`` and ``h_intervention``; ``tabuada2007`` has one sampler with ``tau``.
Each command exits 0 on good input and writes what it says; the certificate it writes is verified and
validated by the other commands.
"""

import json

import pytest
from click.testing import CliRunner

from hai_analysis.cli import main


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


@pytest.fixture(scope="module")
def linear_cert(runner, tmp_path_factory):
    out = tmp_path_factory.mktemp("lin") / "c.json"
    res = runner.invoke(main, ["certify", "linear_hai", "--tau-p", "0.2", "--tau-c", "0.5", "--no-front", "--out",
                               str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output.split("\nwrote")[0]) if "\nwrote" in res.output else json.loads(res.output)
    assert data["taus"] == {"plant": 0.2, "commander": 0.5}
    return out


def test_models_json_lists_samplers_and_what_is_certifiable(runner):
    res = runner.invoke(main, ["models", "--json"])
    assert res.exit_code == 0, res.output
    models = {m["name"]: m for m in json.loads(res.output)["models"]}
    assert {"search_and_rescue", "tabuada2007", "linear_hai", "hover_trust"} <= set(models)
    assert models["linear_hai"]["samplers"]["plant"]["tau"] == "h_status"
    assert models["tabuada2007"]["samplers"] == {"plant": {"tau": "tau", "timer": "eta_p"}}
    assert all(m["certifiable"] for m in models.values())


def test_simulate_and_check_assumptions(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "--model", "linear_hai", "--tau-p", "0.2", "--tau-c", "0.4",
                               "--horizon", "5", "--out", str(tmp_path / "s"), "--no-figures", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["parameters"]["h_status"] == 0.2 and data["parameters"]["h_intervention"] == 0.4
    assert data["samplers"]["plant"]["tau"] == 0.2 and data["dwell_time"]["holds"]
    res = runner.invoke(main, ["check-assumptions", "--model", "linear_hai", "--samples", "4", "--json"])
    assert res.exit_code == 0, res.output


def test_verify_and_validate_the_written_certificate(runner, linear_cert, tmp_path):
    res = runner.invoke(main, ["verify", str(linear_cert), "--json"])
    assert res.exit_code == 0 and json.loads(res.output)["accepted"], res.output
    res = runner.invoke(main, ["validate", str(linear_cert), "linear_hai", "--runs", "3", "--horizon", "3",
                               "--falsify", "2", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["passed"]
    res = runner.invoke(main, ["verify", str(linear_cert), "tabuada2007"])
    assert res.exit_code == 2 and "not of 'tabuada2007'" in res.output


def test_tau_bounds_two_samplers_and_one(runner):
    res = runner.invoke(main, ["tau-bounds", "tabuada2007", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["tight"]["tau_star"] == pytest.approx(0.37530, abs=1e-4)
    assert data["closed-form"]["tau_star"] == pytest.approx(0.16186, abs=1e-4)
    assert data["exact_periodic_limit"] == pytest.approx(0.5949, abs=1e-3)


def test_requested_tau_above_the_exact_limit_is_not_certified(runner):
    res = runner.invoke(main, ["certify", "tabuada2007", "--tau", "0.6", "--json"])
    assert res.exit_code == 1 and json.loads(res.output)["status"] != "certified"
    res = runner.invoke(main, ["certify", "tabuada2007", "--tau", "0.37", "--json"])
    assert res.exit_code == 0 and json.loads(res.output)["tau_star"] == 0.37


def test_boundary_and_sweep(runner, tmp_path):
    res = runner.invoke(main, ["boundary", "--model", "linear_hai", "--mission", "cold_start", "--tau-lo", "0.2",
                               "--tau-hi", "1.0", "--tol", "0.5", "--horizon", "20", "--out", str(tmp_path / "b"),
                               "--json"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "b" / "boundary.csv").is_file()
    spec = tmp_path / "s.toml"
    spec.write_text('[model]\nname = "linear_hai"\n[sweep]\nmissions = ["cold_start"]\ntau = [0.2, 0.5]\n'
                    'horizon = 20.0\n')
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "sw"), "--no-progress", "--scheduler",
                               "synchronous", "--json"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "sw" / "runs.parquet").is_file()


@pytest.mark.parametrize("args, message", [
    (["certify", "linear_hai", "--tau-p", "0.2"], "give both --tau-p and --tau-c"),
    (["certify", "tabuada2007", "--tau-c", "0.2"], "give both"),
    (["certify", "linear_hai", "--option", "manifold=forced"], "no certify option"),
    (["certify", "linear_hai", "--region-radius", "-1"], "positive"),
    (["certify", "search_and_rescue", "--option", "radial=bogus", "--no-front"],
     "radial must be one of ('mean', 'unit'); got 'bogus'"),
    (["simulate", "--model", "tabuada2007", "--tau-c", "0.2", "--out", "never"], "no commander sampler"),
])
def test_bad_input_names_the_problem(runner, args, message):
    res = runner.invoke(main, args)
    assert res.exit_code == 2 and message in res.output, res.output


def test_tau_bounds_of_a_two_sampler_model_with_other_tau_names(runner):
    res = runner.invoke(main, ["tau-bounds", "linear_hai", "--front-grid", "1", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["status"] == "certified" and data["taus"]["plant"] == data["taus"]["commander"] > 1.0
    assert data["front"] and all(tc >= data["taus"]["commander"] for _tp, tc in data["front"])
