"""Command line: outputs, JSON summaries, clear errors and exit codes, nothing half-written."""

import json

import pytest
from click.testing import CliRunner

from hai_analysis.cli import main


@pytest.fixture()
def runner():
    return CliRunner()


@pytest.mark.parametrize("cmd", [[], ["simulate"], ["check-assumptions"], ["paper"], ["models"]])
def test_help_on_every_command(runner, cmd):
    res = runner.invoke(main, [*cmd, "--help"])
    assert res.exit_code == 0 and "Usage:" in res.output


def test_simulate_writes_arc_summary_and_figures(runner, tmp_path):
    out = tmp_path / "run"
    res = runner.invoke(main, ["simulate", "--mission", "A", "--tau", "1", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert set(data["samplers"]) == {"plant", "commander"}
    assert data["samplers"]["commander"]["count"] == len(data["samplers"]["commander"]["instants"])
    assert data["samplers"]["commander"]["count"] < data["periodic_samples_at_min_tau"]
    assert data["termination"] == "END_OF_HORIZON" and data["dwell_time"]["holds"]
    assert data["flow_solver"] == "integrated"     # the example qualifies (52 rows) but "auto" stops at 48
    lo, hi = data["model_facts"]["residual_band_after_0.4s"]
    assert 1.40 <= hi <= 1.50 and lo < 0.1        # the paper's band 0 .. 1.47 for k_p = 4
    assert data["model_facts"]["q_c_converged"]
    for name in ("arc.npz", "summary.json", "states.png", "samples.png", "residual.png", "path.png"):
        assert (out / name).is_file()
    assert json.loads((out / "summary.json").read_text())["final_state"]["P"] == pytest.approx(data["final_state"]["P"])


def test_simulate_overrides_change_the_run(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "--tau", "1", "--set", "k_p=40", "--out", str(tmp_path), "--no-figures",
                               "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["parameters"]["k_p"] == 40.0
    assert data["model_facts"]["residual_band_after_0.4s"][1] < 0.2   # factor ~10 smaller


def test_tau_20_does_not_converge(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "--tau", "20", "--out", str(tmp_path), "--no-figures", "--json"])
    assert res.exit_code == 0
    assert not json.loads(res.output)["model_facts"]["q_c_converged"]


@pytest.mark.parametrize("args, message", [
    (["--set", "kp=3"], "'kp' is neither a parameter nor a setting"),
    (["--set", "k_p"], "NAME=VALUE"),
    (["--set", "k_p=fast"], "needs a number"),
    (["--set", "reference_reading=sideways"], "reference_reading must be one of"),
    (["--tau", "1", "--tau-p", "2"], "either --tau or --tau-p"),
    (["--tau", "-1"], "tau_p must be positive"),
    (["--mission", "Z"], "unknown mission"),
    (["--model", "nope"], "unknown model 'nope'"),
])
def test_bad_input_exits_2_and_writes_nothing(runner, tmp_path, args, message):
    out = tmp_path / "never"
    res = runner.invoke(main, ["simulate", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert not out.exists()


def test_check_assumptions_json(runner):
    res = runner.invoke(main, ["check-assumptions", "--samples", "8", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert {r["assumption"] for r in data["results"]} == {0, 1, 2, 3, 4, 5, 6, 7}
    failing = [r for r in data["results"] if r["status"] == "fails" and r["reading"] == "basic conditions"]
    assert [r["condition"] for r in failing] == ["h_a continuously differentiable"]
    assert failing[0]["witness"] is not None


def test_models_lists_parameters(runner):
    res = runner.invoke(main, ["models"])
    assert res.exit_code == 0 and "k_p = 4" in res.output and "reference_reading" in res.output


CERTS = __import__("pathlib").Path(__file__).resolve().parent.parent / "certificates"


def test_verify_stored_certificate_and_reject_edited(runner, tmp_path):
    good = CERTS / "search_and_rescue" / "forced.json"
    res = runner.invoke(main, ["verify", str(good), "search_and_rescue", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["accepted"]
    data = json.loads(good.read_text())
    data["blocks"]["plant"]["beta"] *= 0.5
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = runner.invoke(main, ["verify", str(bad), "search_and_rescue"])
    assert res.exit_code == 1 and "rejected" in res.output and "matrix inequalities" in res.output


def test_certify_requested_tau_and_refusal(runner, tmp_path):
    out = tmp_path / "c.json"
    res = runner.invoke(main, ["certify", "search_and_rescue", "--tau-p", "0.2", "--tau-c", "0.5", "--no-front",
                               "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.is_file() and "tau_p* = 0.2" in res.output
    res = runner.invoke(main, ["certify", "search_and_rescue", "--manifold", "reference", "--json"])
    assert res.exit_code == 1
    assert json.loads(res.output)["status"] == "not_certified"


def test_certify_linear_loop_file(runner, tmp_path):
    f = tmp_path / "loop.toml"
    f.write_text('name = "tabuada"\nA = [[0, 1], [-2, 3]]\nB = [[0], [1]]\nK = [[1, -4]]\n')
    res = runner.invoke(main, ["certify", str(f), "--method", "closed-form", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["tau_star"] == pytest.approx(0.16186, abs=1e-4)
    res = runner.invoke(main, ["tau-bounds", str(f), "--method", "closed-form", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["exact_periodic_limit"] == pytest.approx(0.5949, abs=1e-3)


@pytest.mark.parametrize("args, message", [
    (["certify", "nope"], "unknown model 'nope'"),
    (["certify", "missing.toml"], "does not exist"),
    (["certify", "search_and_rescue", "--tau", "1", "--tau-p", "1"], "either --tau"),
    (["certify", "search_and_rescue", "--tau-p", "1"], "give both"),
    (["certify", "search_and_rescue", "--tau", "-1"], "positive"),
])
def test_certify_bad_input(runner, args, message):
    res = runner.invoke(main, args)
    assert res.exit_code == 2 and message in res.output


def test_bad_sweep_spec_exits_2(runner, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[model]\nname = "search_and_rescue"\n[sweep]\nmissions = ["Z"]\n')
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "error:" in res.output


def test_validate_command(runner, tmp_path):
    cert = CERTS / "search_and_rescue" / "forced.json"
    res = runner.invoke(main, ["validate", str(cert), "search_and_rescue", "--runs", "3", "--falsify", "2",
                               "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["passed"] and data["arcs"] == 3 and not data["falsification"]["broken"]
    assert (tmp_path / "arcs.csv").is_file() and (tmp_path / "U.png").is_file()
    res = runner.invoke(main, ["validate", str(CERTS / "search_and_rescue" / "reference.json"), "search_and_rescue"])
    assert res.exit_code == 2 and "only a certified certificate" in res.output
