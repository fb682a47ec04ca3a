"""Model files (data, never executed) go wherever a built-in model goes on the command line."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis.cli import main

MODELS = Path(__file__).resolve().parent.parent / "examples" / "models"
LINEAR = MODELS / "linear_hai.toml"


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


def test_models_check_reports_a_model_file(runner):
    res = runner.invoke(main, ["models", "check", str(LINEAR)])
    assert res.exit_code == 0, res.output
    assert "model linear_hai" in res.output and "h_status" in res.output


def test_models_check_names_the_problem_in_a_bad_file(runner, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(LINEAR.read_text().replace("k_x * (", "k_x.real * (", 1))
    res = runner.invoke(main, ["models", "check", str(bad)])
    assert res.exit_code == 2 and "bad.toml" in res.output, res.output


def test_simulate_certify_verify_validate_a_model_file(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "--model", str(LINEAR), "--mission", "cold_start", "--horizon", "3",
                               "--no-figures", "--out", str(tmp_path / "s"), "--json"])
    assert res.exit_code == 0, res.output
    cert = tmp_path / "c.json"
    res = runner.invoke(main, ["certify", str(LINEAR), "--tau", "0.3", "--no-front", "--out", str(cert), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["model"]["source"] == "file" and data["taus"] == {"plant": 0.3, "commander": 0.3}
    res = runner.invoke(main, ["verify", str(cert), str(LINEAR)])
    assert res.exit_code == 0 and "accepted" in res.output, res.output
    res = runner.invoke(main, ["validate", str(cert), str(LINEAR), "--runs", "2", "--horizon", "2", "--falsify", "0"])
    assert res.exit_code == 0, res.output


def test_an_edited_model_file_does_not_verify_an_old_certificate(runner, tmp_path):
    cert = tmp_path / "c.json"
    assert runner.invoke(main, ["certify", str(LINEAR), "--tau", "0.3", "--no-front", "--out", str(cert)]).exit_code == 0
    edited = tmp_path / "edited.toml"
    edited.write_text(LINEAR.read_text() + "\n# a comment changes the file\n")
    res = runner.invoke(main, ["verify", str(cert), str(edited)])
    assert res.exit_code == 1 and "SHA-256" in res.output, res.output


def test_the_papers_example_as_a_file_is_the_built_in_model_with_its_hooks(runner):
    """Same fingerprint as the stored certificate; certification goes through the example's hooks."""
    stored = json.loads((MODELS.parent.parent / "certificates" / "search_and_rescue" / "forced.json").read_text())
    res = runner.invoke(main, ["certify", str(MODELS / "search_and_rescue.toml"), "--tau-p", "0.2", "--tau-c", "0.5",
                               "--no-front", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["fingerprint"] == stored["fingerprint"] and data["model"]["source"] == "builtin"
    assert data["reduction"].startswith("symmetry reduction")


def test_a_guess_that_is_not_near_an_equilibrium_is_named_with_its_residual(runner, tmp_path):
    """v' = 1 + v^2 has no equilibrium: exit 2, the file, the key, the residual and its component; no output."""
    bad = tmp_path / "noeq.toml"
    bad.write_text(LINEAR.read_text().replace('f_a = "[v, k_x * (R - x) - k_v * v]"',
                                              'f_a = "[v, 1.0 + v^2 + 0.0 * k_x * k_v * R]"'))
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(bad), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "noeq.toml: [certification] guess" in res.output and "residual at the guess is 1 (largest in v)" in res.output
    assert not out.exists()


def test_the_papers_example_as_a_file_gives_the_stored_tau_star():
    """Acceptance (issue 11): certifying examples/models/search_and_rescue.toml reproduces the stored 0.62 s."""
    from hai_analysis.certify import CertifySettings, certify, load_certificate
    from hai_analysis.library._certify_builtin import builtin_problem
    from hai_analysis.library._file_models import file_model

    spec = file_model(MODELS / "search_and_rescue.toml")
    loop, problem = builtin_problem(spec, spec.config_type())
    cert = certify(loop, problem, CertifySettings(front=False))
    stored = load_certificate(MODELS.parent.parent / "certificates" / "search_and_rescue" / "forced.json")
    assert cert.certified and stored.certified
    assert cert.fingerprint == stored.fingerprint
    for name in ("plant", "commander"):
        assert cert.taus[name] == pytest.approx(stored.taus[name], abs=1e-3)


def test_a_function_argument_that_hides_a_name_says_which_declaration():
    from hai_analysis.modelfile import ModelFileError, loads_model

    text = LINEAR.read_text() + '\n[functions.f]\nargs = ["x"]\nbody = "2.0 * x"\n'
    with pytest.raises(ModelFileError, match="'x' is the component name of a block signal"):
        loads_model(text)
    text = LINEAR.read_text() + '\n[functions.f]\nargs = ["k_x"]\nbody = "2.0 * k_x"\n'
    with pytest.raises(ModelFileError, match="'k_x' is the parameter"):
        loads_model(text)


def _cut_block(text, header, next_header):
    a, b = text.index(header), text.index(next_header)
    return text[:a] + text[b:]


BAD_FILES = {
    "unknown symbol": lambda t: t.replace('h_a = "x"', 'h_a = "xx"'),
    "dimension mismatch": lambda t: t.replace('f_a = "[v, k_x * (R - x) - k_v * v]"', 'f_a = "[v]"'),
    "unsupported function": lambda t: t.replace('h_a = "x"', 'h_a = "eval(x)"'),
    "missing block": lambda t: _cut_block(t, "[blocks.performance]", "[blocks.trust]"),
    "negative where positive": lambda t: t.replace("value = 4.0\nunit = \"1/s^2\"", "value = -4.0\nunit = \"1/s^2\""),
    "non-finite parameter": lambda t: t.replace("value = 4.0\nunit = \"1/s^2\"", "value = nan\nunit = \"1/s^2\""),
    "zero tau": lambda t: t.replace("value = 0.1\nunit = \"s\"", "value = 0.0\nunit = \"s\""),
    "empty region": lambda t: t.replace("region_radius = 0.1", "region_radius = 0.0"),
}


@pytest.mark.parametrize("kind", list(BAD_FILES))
def test_every_kind_of_bad_model_file_exits_2_naming_file_line_column_and_writes_nothing(runner, tmp_path, kind):
    """Issue 11, acceptance 3: the message names the file with line and column; no certificate is written."""
    import re

    bad = tmp_path / "bad.toml"
    text = BAD_FILES[kind](LINEAR.read_text())
    assert text != LINEAR.read_text()
    bad.write_text(text)
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(bad), "--out", str(out)])
    assert res.exit_code == 2, res.output
    if kind == "missing block":     # nothing to point at: the file and the table that is missing
        assert "bad.toml: blocks: missing block [blocks.performance]" in res.output, res.output
    else:
        assert re.search(r"bad\.toml:\d+:\d+", res.output), res.output
    assert not out.exists()


def test_a_sweep_spec_may_name_a_model_file(tmp_path):
    """issue 11: sweep takes a model file like every other command (its missions, its samplers)."""
    from hai_analysis.validate import SweepSpec, run_sweep

    spec = SweepSpec.from_dict({"model": {"name": str(LINEAR)},
                                "sweep": {"missions": ["cold_start"], "tau": [0.2, 0.6], "horizon": 20.0}})
    table = run_sweep(spec, tmp_path / "s", scheduler="synchronous").table
    assert list(table["tau_plant"]) == [0.2, 0.6] and table["converged"].all()
    with pytest.raises(Exception, match="unknown mission"):
        SweepSpec.from_dict({"model": {"name": str(LINEAR)},
                             "sweep": {"missions": ["A"], "tau": [0.2], "horizon": 20.0}})
