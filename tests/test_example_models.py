"""The example loops assembled from published blocks (examples/models/*.toml) go through the command line.

Each file parses (`models check`), simulates one of its missions, and is certified or gets a negative outcome
with its reason printed; a positive certificate is accepted by `verify`.  The full `hai-analysis certify` of a
certifiable file takes about a minute (a tau bisection and the (tau_p, tau_c) front), too long for the suite:
`benchmarks/example_models_table.py` runs it (docs/example_models.md has the outcomes).  Here the certifiable
files are certified through the same pipeline from Python with the front and all but one bisection step left
out (a certificate for a smaller tau* is a certificate still), and the certificate file goes through the
`verify` command.  Whether a loop is certifiable is stated in each file's header comment and in
docs/example_models.md; the tests check those statements, never a number.
"""

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis.cli import main

MODELS = Path(__file__).resolve().parent.parent / "examples" / "models"

#: The files certified by the general pipeline (the design-mode small-gain certificate).
CERTIFIABLE = ("boundary_tracking_advice", "cluster_spacing_feedforward", "search_advice_switched_trust")
#: Negative examples: each header states why the general pipeline does not certify the loop.
NEGATIVE = ("goal_search_manual_mode", "boundary_tracking_ramped_standoff")
ALL = CERTIFIABLE + NEGATIVE

def path(name: str) -> Path:
    return MODELS / f"{name}.toml"


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


def test_the_example_files_are_there():
    for name in ALL:
        assert path(name).is_file(), name


@pytest.mark.parametrize("name", ALL)
def test_models_check_parses_the_file(runner, name):
    res = runner.invoke(main, ["models", "check", str(path(name))])
    assert res.exit_code == 0, res.output
    assert f"model {name}" in res.output and "OK: the file parses" in res.output


@pytest.mark.parametrize("name", ALL)
def test_the_header_names_each_block_and_its_source(name):
    """Every block line of the header comment cites the seed paper's key of its form (or is a plain controller)."""
    head = path(name).read_text().split("\n[model]\n")[0]
    assert "form as stated in the seed paper" in head
    for block in ("dynamics", "status", "performance", "trust", "commander", "intervention"):
        assert f"#   {block} " in head, (name, block)
    chunks = re.split(r"\n#   (?=(?:dynamics|status|performance|trust|commander|intervention) )", head)
    cited = {c.split()[0]: c.split("\n#\n")[0] for c in chunks[1:]}
    for block in ("status", "performance", "trust", "commander", "intervention"):
        assert re.search(r"\[[a-z0-9_, -]+_\d{4}", cited[block]), (name, block)


@pytest.mark.parametrize("name", ALL)
def test_simulate_one_mission_on_a_short_horizon(runner, name, tmp_path):
    from hai_analysis.modelfile import load_model

    mission = next(iter(load_model(path(name)).missions))
    res = runner.invoke(main, ["simulate", "--model", str(path(name)), "--mission", mission, "--horizon", "3",
                               "--no-figures", "--out", str(tmp_path / "sim"), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output)
    assert summary["termination"] == "END_OF_HORIZON" and summary["settings"]["mission"] == mission
    assert summary["dwell_time"]["holds"]
    assert all(v == v and abs(v) < 1e6 for v in summary["final_state"].values())      # finite, bounded


def test_an_foh_interface_is_refused_with_the_reason_and_nothing_written(runner, tmp_path):
    """The FOH keeps the time of its last sample: no equilibrium in these coordinates (not supported yet)."""
    cert = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(path("boundary_tracking_ramped_standoff")), "--out", str(cert)])
    assert res.exit_code == 2, res.output
    assert "keeps the time of its last sample" in res.output and "not supported yet" in res.output
    assert not cert.exists()


@pytest.mark.parametrize("name", ["goal_search_manual_mode"])
def test_certify_gives_a_negative_outcome_with_its_reason(runner, name, tmp_path):
    cert = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(path(name)), "--out", str(cert)])
    assert res.exit_code == 1, res.output           # the CLI's exit code for a negative outcome
    assert "not_certified" in res.output and "reason:" in res.output
    reason = res.output.split("reason:", 1)[1].strip()
    assert reason, res.output
    res = runner.invoke(main, ["verify", str(cert)])
    assert res.exit_code == 0 and "accepted" in res.output and "negative outcome" in res.output, res.output


def test_the_manual_mode_loop_is_refused_for_the_reason_its_header_states(runner):
    """psi(Ys, T) reads the status, so a status sample moves e_u; without that, Nam's P' = Ys / N does not decay."""
    f = str(path("goal_search_manual_mode"))
    res = runner.invoke(main, ["certify", f])
    assert res.exit_code == 1 and "plant sampler's jump" in res.output and "e_u" in res.output, res.output
    res = runner.invoke(main, ["certify", f, "--method", "small-gain", "--set", "schedule_weight=0"])
    assert res.exit_code == 1 and "block commander" in res.output and "infeasible" in res.output, res.output
    # (with no --method the two-timer method then certifies it, tau* = 0.417 s: docs/example_models.md; 3 min)


@pytest.mark.parametrize("name", CERTIFIABLE)
def test_certifiable_files_are_certified_verified_and_validated_from_the_cli(runner, name, tmp_path):
    """certify at a requested tau (one solve per block, no front), verify, validate 4 arcs: all from the CLI."""
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(path(name)), "--tau", "0.3", "--no-front", "--out", str(out),
                               "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["status"] == "certified" and set(data["taus"]) == {"plant", "commander"}
    res = runner.invoke(main, ["verify", str(out)])
    assert res.exit_code == 0 and "accepted" in res.output and "negative" not in res.output, res.output
    res = runner.invoke(main, ["validate", str(out), "--runs", "4", "--falsify", "0", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["passed"] is True
