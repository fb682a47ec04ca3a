"""Progress bars of long commands: on standard error where a person watches, never with --json or --quiet."""

import inspect
import io
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis._progress import ENV_VAR, Progress, progress_shown
from hai_analysis.cli import main

ROOT = Path(__file__).resolve().parent.parent
LINEAR = ROOT / "certificates" / "linear"
VALIDATE = ["validate", str(LINEAR / "tabuada2007.closed-form.json"), str(LINEAR / "tabuada2007.loop.json"),
            "--runs", "3"]
CERTIFY = ["certify", "linear_hai", "--tau", "0.3", "--tau-hi", "0.5", "--front-grid", "0.1"]
FORCED, UNSET = {ENV_VAR: "1"}, {ENV_VAR: None}


@pytest.fixture(scope="module")
def runner():
    # click < 8.2 mixes stderr into output unless told not to; 8.2 removed the argument and keeps both apart
    if "mix_stderr" in inspect.signature(CliRunner.__init__).parameters:
        return CliRunner(mix_stderr=False)
    return CliRunner()


class _Terminal(io.StringIO):
    def isatty(self):
        return True


# ---- the reporter itself


def test_a_bar_is_drawn_only_where_it_is_seen(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert progress_shown(_Terminal()) and not progress_shown(io.StringIO())
    assert not progress_shown(_Terminal(), disable=True)
    monkeypatch.setenv(ENV_VAR, "1")
    assert progress_shown(io.StringIO()) and not progress_shown(io.StringIO(), disable=True)
    monkeypatch.setenv(ENV_VAR, "0")
    assert not progress_shown(_Terminal())


def test_the_reporter_counts_steps_and_draws_elapsed_and_estimate(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    out = _Terminal()
    with Progress("demo", unit="arc", file=out) as bar:
        bar(0, expect=2)
        bar()
        bar(0, expect=1)                  # a second library call announces its own steps
        bar(2)
    assert (bar.n, bar.total, bar.shown) == (3, 3, True)
    last = out.getvalue().split("\r")[-1]
    assert last.startswith("demo: 100%") and "3/3" in last and "arc/s" in last
    assert "[00:00<00:00" in last         # elapsed < estimated remaining


def test_a_hidden_reporter_writes_nothing_and_still_counts(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "1")
    out = io.StringIO()
    with Progress("demo", file=out, disable=True) as bar:
        bar(0, expect=4)
        bar(4)
    assert out.getvalue() == "" and (bar.n, bar.total, bar.shown) == (4, 4, False)


def test_no_bar_until_the_first_report(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "1")
    out = io.StringIO()
    with Progress("demo", file=out):
        pass                              # a command that fails on its input draws nothing
    assert out.getvalue() == ""


def test_library_calls_are_silent_without_a_reporter_and_report_one_step_per_arc(capsys, monkeypatch):
    from hai_analysis.certify import LinearLoop, load_certificate
    from hai_analysis.validate import validate_linear_certificate

    monkeypatch.setenv(ENV_VAR, "1")
    cert = load_certificate(LINEAR / "tabuada2007.closed-form.json")
    loop = LinearLoop.from_file(LINEAR / "tabuada2007.loop.json")
    plain = validate_linear_certificate(cert, loop, runs=2)
    assert capsys.readouterr() == ("", "")
    calls = []
    reported = validate_linear_certificate(cert, loop, runs=2, progress=lambda n=1, expect=0: calls.append((n, expect)))
    assert calls == [(0, 2), (1, 0), (1, 0)]
    assert reported.to_dict() == plain.to_dict()                  # same numbers with a reporter
    assert capsys.readouterr() == ("", "")


# ---- the commands


def _has_bar(stderr: str, name: str, unit: str) -> bool:
    return f"{name}: 100%" in stderr and unit in stderr


def test_validate_shows_a_bar_when_forced(runner):
    res = runner.invoke(main, VALIDATE, env=FORCED)
    assert res.exit_code == 0, res.output
    assert _has_bar(res.stderr, "validate", "3/3") and "arc/s" in res.stderr
    assert "PASSED" in res.stdout and "validate:" not in res.stdout


@pytest.mark.parametrize("extra, env", [(["--json"], FORCED), (["--quiet"], FORCED), ([], UNSET)],
                         ids=["json", "quiet", "not-a-terminal"])
def test_validate_shows_no_bar(runner, extra, env):
    res = runner.invoke(main, VALIDATE + extra, env=env)
    assert res.exit_code == 0, res.output
    assert res.stderr == ""
    if "--json" in extra:
        assert json.loads(res.stdout)["passed"]


def test_certify_shows_a_bar_over_its_solves_when_forced(runner):
    res = runner.invoke(main, CERTIFY, env=FORCED)
    assert res.exit_code == 0, res.output
    assert _has_bar(res.stderr, "certify", "2/2")      # the requested taus, then the one point of the front
    assert "certified" in res.stdout and "certify:" not in res.stdout


def test_certify_json_keeps_stderr_quiet(runner):
    res = runner.invoke(main, CERTIFY + ["--json"], env=FORCED)
    assert res.exit_code == 0, res.output
    assert res.stderr == ""
    assert json.loads(res.stdout)["taus"] == {"plant": 0.3, "commander": 0.3}


@pytest.mark.parametrize("cmd", ["certify", "tau-bounds", "validate", "boundary", "sweep", "paper"])
def test_long_commands_take_quiet(runner, cmd):
    res = runner.invoke(main, [cmd, "--help"])
    assert res.exit_code == 0 and "--quiet" in res.output and "No progress bar." in res.output
