"""Issue 24: certificates and files as untrusted input (the cases landed so far; the rest stay listed in the issue).

* ``validate`` verifies the certificate first and refuses one that ``verify`` rejects (acceptance 3), with
  ``--skip-verify`` for experts, said in the report;
* an explicit MODEL that is not the certificate's model is refused by ``verify`` and ``validate`` (a model
  file given for a certificate of a built-in model was silently ignored);
* the tight method at a tiny requested tau (a false negative: 0.001 s was not certified while 0.01 s was);
* strings from files printed with terminal control characters escaped;
* ``--out`` onto a FIFO or a device (also with ``--force``), or an empty ``--out``, refused before work;
* SIGINT to ``certify`` and ``tau-bounds`` exits 130 (it was click's "Aborted!" with exit 1);
* numbers on the command line read strictly (``1_0``, ``nan``, ``inf`` refused);
* ``models check`` fails on a flow that is not finite at the certification guess (it printed OK).
(Sweep taus longer than the horizon: ``tests/test_sweep_limits.py``.)
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis.cli import _common as _cli_common
from hai_analysis.cli import main

ROOT = Path(__file__).resolve().parent.parent
CERTS = ROOT / "certificates"
TT_CERT = CERTS / "search_and_rescue" / "two_timer.json"
SG_CERT = CERTS / "linear_hai" / "design.json"
LOOP_CERT = CERTS / "linear" / "tabuada2007.closed-form.json"
LOOP_FILE = CERTS / "linear" / "tabuada2007.loop.json"
OTHER_MODEL_FILE = ROOT / "examples" / "models" / "hover_trust.toml"
EXIT_USAGE = 2


@pytest.fixture()
def runner():
    yield CliRunner()
    _cli_common.set_output_level(False, False)


def _edited(tmp_path: Path, source: Path, edit) -> Path:
    data = json.loads(source.read_text())
    edit(data)
    out = tmp_path / f"edited-{source.name}"
    out.write_text(json.dumps(data))
    return out


def _raise_taus(data):
    data["taus"] = {k: 1.5 * v for k, v in data["taus"].items()}


@pytest.mark.parametrize("source", [TT_CERT, SG_CERT], ids=["two-timer", "small-gain"])
def test_validate_refuses_a_certificate_that_verify_rejects(runner, tmp_path, source):
    """tau* raised by half: verify rejects it, so validate refuses before any arc, names the failing check,
    says how to see every check, and writes nothing into --out."""
    cert = _edited(tmp_path, source, _raise_taus)
    assert runner.invoke(main, ["verify", str(cert)]).exit_code == 1
    out = tmp_path / "out"
    res = runner.invoke(main, ["validate", str(cert), "--runs", "3", "--falsify", "0", "--quiet", "--out", str(out)])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "does not verify (check '" in res.output and f"hai-analysis verify {cert}" in res.output
    assert "--skip-verify" in res.output
    assert not out.exists()


def test_skip_verify_simulates_anyway_and_the_report_says_so(runner, tmp_path):
    cert = _edited(tmp_path, SG_CERT, _raise_taus)
    res = runner.invoke(main, ["validate", str(cert), "--runs", "2", "--falsify", "0", "--quiet", "--skip-verify",
                               "--json"])
    assert res.exit_code in (0, 1), res.output       # the arcs decide; the verification was not run
    assert json.loads(res.output)["verification"] == "skipped (--skip-verify)"


def test_validate_of_a_verified_certificate_reports_the_verification(runner):
    res = runner.invoke(main, ["validate", str(SG_CERT), "--runs", "2", "--falsify", "0", "--quiet", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["verification"].startswith("accepted (")


@pytest.mark.parametrize("cmd", [["verify"], ["validate", "--runs", "2", "--falsify", "0", "--quiet"]])
def test_a_model_file_given_for_a_certificate_of_a_built_in_model_is_refused(runner, cmd):
    res = runner.invoke(main, [cmd[0], str(SG_CERT), str(OTHER_MODEL_FILE), *cmd[1:]])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "built-in model 'linear_hai'" in res.output and OTHER_MODEL_FILE.name in res.output


@pytest.mark.parametrize("cmd", [["verify"], ["validate", "--runs", "2", "--quiet"]])
def test_a_loop_certificate_verifies_before_validation_with_its_loop_file(runner, cmd):
    res = runner.invoke(main, [cmd[0], str(LOOP_CERT), str(LOOP_FILE), *cmd[1:]])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("tau", ["0.001", "1e-12"])
def test_tight_at_a_tiny_tau_is_certified_through_a_larger_one(runner, tmp_path, tau):
    """Every tau from 0.01 to 0.375 s certifies Tabuada's loop; 0.001 s and 1e-12 s did not (the SDP's fixed
    relative jump margin is infeasible there). The claim for (0, tau'] contains the one for (0, tau]: the
    certificate holds at a larger tau', says so, and verifies."""
    out = tmp_path / "tiny.json"
    res = runner.invoke(main, ["certify", str(LOOP_FILE), "--method", "tight", "--tau", tau, "--out", str(out)])
    assert res.exit_code == 0, res.output
    cert = json.loads(out.read_text())
    assert cert["status"] == "certified" and cert["tau_star"] > float(tau)
    assert f"above the requested {float(tau):.6g} s" in cert["reason"]
    res = runner.invoke(main, ["verify", str(out), str(LOOP_FILE)])
    assert res.exit_code == 0 and res.output.startswith("accepted"), res.output


TERMINAL_CONTROL = "\u001b]0;owned\u0007\u001b[2J\u009b31m\r"


def test_strings_from_files_are_printed_with_control_characters_escaped(runner, tmp_path):
    """A loop file whose name holds an OSC title sequence, a screen clear, a C1 CSI and a carriage return: the
    name is printed (in the outcome and in usage errors) with each control character escaped, never raw."""
    from hai_analysis.cli._common import printable

    data = json.loads(LOOP_FILE.read_text())
    data["name"] = f"evil{TERMINAL_CONTROL}"
    path = tmp_path / "evil.loop.json"
    path.write_text(json.dumps(data))
    res = runner.invoke(main, ["certify", str(path), "--method", "closed-form"])
    assert res.exit_code == 0, res.output
    assert "evil\\x1b]0;owned\\x07\\x1b[2J\\x9b31m\\x0d" in res.output
    assert not any(c in res.output for c in "\x1b\x07\x9b\r")
    res = runner.invoke(main, ["verify", str(SG_CERT), f"linear_hai{TERMINAL_CONTROL}"])
    assert res.exit_code == EXIT_USAGE and "\x1b" not in res.output and "\\x1b" in res.output
    assert printable("a\tb\nc") == "a\tb\nc"        # layout characters are kept


def _special_outputs(tmp_path: Path) -> dict[str, Path]:
    """A FIFO, and a symlink to the null device (safe: were it replaced, only the link would be)."""
    import os

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    link = tmp_path / "null.json"
    link.symlink_to(os.devnull)
    return {"fifo": fifo, "device": link}


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_certify_out_onto_a_fifo_or_a_device_is_refused_even_with_force(runner, tmp_path, kind):
    import os
    import stat

    target = _special_outputs(tmp_path)[kind]
    res = runner.invoke(main, ["certify", str(LOOP_FILE), "--method", "closed-form", "--out", str(target), "--force"])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "is not a regular file" in res.output
    mode = os.stat(target).st_mode
    assert stat.S_ISFIFO(mode) if kind == "fifo" else stat.S_ISCHR(mode)


def test_a_fifo_where_simulate_writes_its_summary_is_refused(runner, tmp_path):
    import os

    out = tmp_path / "sim"
    out.mkdir()
    os.mkfifo(out / "summary.json")
    res = runner.invoke(main, ["simulate", "--model", "tabuada2007", "--horizon", "1", "--no-figures", "--out",
                               str(out), "--force"])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "summary.json is not a regular file" in res.output


@pytest.mark.parametrize("cmd", [["simulate", "--model", "tabuada2007", "--horizon", "1", "--no-figures"],
                                 ["certify", str(LOOP_FILE), "--method", "closed-form"],
                                 ["validate", str(SG_CERT), "--runs", "2", "--quiet"]])
def test_an_empty_out_is_refused_everywhere(runner, tmp_path, cmd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(main, [*cmd, "--out", ""])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "empty path names the working folder" in res.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cmd", [["certify", "linear_hai", "--method", "two-timer", "--tau-hi", "32", "--quiet"],
                                 ["tau-bounds", "linear_hai", "--method", "two-timer", "--tau-hi", "32", "--quiet"]],
                         ids=["certify", "tau-bounds"])
def test_sigint_exits_130_and_publishes_nothing(tmp_path, cmd):
    """A real process, interrupted in the middle of its SDP solves (the two-timer search of linear_hai up to
    32 s takes about 90 s; with the default ceiling of 8 s it can end within the wait): exit 130 with one line saying so, not click's 'Aborted!' with exit 1, and no output file."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out.json"
    args = [*cmd, "--out", str(out)] if cmd[0] == "certify" else cmd
    # a pytest-xdist worker may ignore SIGINT, and an ignored signal stays ignored across exec: restore it
    proc = subprocess.Popen([sys.executable, "-m", "hai_analysis.cli", *args], cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(SIGINT_AFTER_S)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "Aborted" not in err and "Traceback" not in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == []


#: Time before the SIGINT: past the imports and the model's blocks, inside the two-timer solves.
SIGINT_AFTER_S = 10.0


@pytest.mark.parametrize("value", ["1_0", "nan", "inf", "0x10", "1e400"])
def test_numbers_on_the_command_line_are_read_strictly(runner, value):
    """``--set k_p=1_0`` was read as 10 (Python's float accepts underscores), ``nan`` and ``inf`` as numbers."""
    res = runner.invoke(main, ["certify", "search_and_rescue", "--set", f"k_p={value}", "--tau", "0.5", "--no-front"])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "parameter 'k_p' needs a number (finite, in decimal notation" in res.output and repr(value) in res.output


def test_strict_numbers_accept_plain_decimal_notation():
    from hai_analysis._input import strict_number

    assert [strict_number(t) for t in ("4", "-0.5", ".5", "2e-3", "1E3", "+7.")] == [4.0, -0.5, 0.5, 2e-3, 1e3, 7.0]
    assert strict_number("20", integer=True) == 20 and strict_number("2.0", integer=True) is None


@pytest.mark.parametrize("bad", ["sqrt(-1.0)", "log(0.0)", "exp(1000.0)"], ids=["sqrt", "log", "overflow"])
def test_models_check_fails_on_a_flow_that_is_not_finite(runner, tmp_path, bad):
    """``models check`` printed OK beside a nan flow residual; now exit 2, naming the state and the cause."""
    src = (ROOT / "examples" / "models" / "linear_hai.toml").read_text()
    good = 'f_a = "[v, k_x * (R - x) - k_v * v]"'
    assert good in src
    path = tmp_path / "bad.toml"
    path.write_text(src.replace(good, f'f_a = "[v + {bad}, k_x * (R - x) - k_v * v]"'))
    res = runner.invoke(main, ["models", "check", str(path)])
    assert res.exit_code == EXIT_USAGE, res.output
    assert "is not finite in x" in res.output and "OK" not in res.output


def _edit_margin(data):
    data["margins"][0]["value"] *= 1.01


def _edit_periodic(data):
    data["tau_periodic_exact"] *= 1.01


def _edit_t_bound(data):
    data["constants"]["T_bound"] *= 1.01


@pytest.mark.parametrize("name, edit, check", [
    ("tabuada2007.closed-form.json", _edit_margin, "stated margins are the recomputed ones"),
    ("tabuada2007.tight.json", _edit_margin, "stated margins are the recomputed ones"),
    ("zhang2001.lifted.json", _edit_margin, "stated margins are the recomputed ones"),
    ("tabuada2007.tight.json", _edit_periodic, "stated periodic limit is the recomputed one"),
    ("zhang2001.closed-form.json", _edit_periodic, "stated periodic limit is the recomputed one"),
    ("tabuada2007.closed-form.json", _edit_t_bound, "stated T(gamma, L) is the phi-ODE bound"),
])
def test_an_edited_stated_number_of_a_linear_certificate_is_rejected_by_name(runner, tmp_path, name, edit, check):
    """Numbers a linear certificate states were accepted when edited by 1 % (a margin, the exact periodic limit,
    the closed-form bound): each is now recomputed and an edit is rejected with the check named."""
    source = CERTS / "linear" / name
    loop = CERTS / "linear" / f"{name.split('.')[0]}.loop.json"
    assert runner.invoke(main, ["verify", str(source), str(loop)]).exit_code == 0
    res = runner.invoke(main, ["verify", str(_edited(tmp_path, source, edit)), str(loop)])
    assert res.exit_code == 1, res.output
    assert res.output.startswith("rejected") and check in res.output


SG_FORCED = CERTS / "search_and_rescue" / "forced.json"


def _scale(path):
    def edit(data):
        d = data
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] *= 1.01
    return edit


@pytest.mark.parametrize("source, path, check", [
    (SG_FORCED, ("region", "hessian_bound"), "stated region is the recomputed one"),
    (SG_FORCED, ("region", "min_distance"), "stated region is the recomputed one"),
    (TT_CERT, ("region", "coordinate_scale"), "stated region is the recomputed one"),
    (SG_FORCED, ("blocks", "plant", "mu"), "plant: stated sandwich constants"),
    (SG_CERT, ("blocks", "commander", "nu"), "commander: stated sandwich constants"),
], ids=["sg-hessian", "sg-distance", "tt-scale", "sg-mu", "sg-nu"])
def test_an_edited_stated_number_of_a_two_sampler_certificate_is_rejected_by_name(runner, tmp_path, source, path,
                                                                               check):
    """Region entries verify recomputes from the model, and the blocks' sandwich constants, were accepted when
    edited by 1 % (verify used its own values): a stated value that differs is now rejected, named."""
    res = runner.invoke(main, ["verify", str(_edited(tmp_path, source, _scale(path)))])
    assert res.exit_code == 1, res.output
    assert res.output.startswith("rejected") and check in res.output


def _segments_float(data):
    data["constants"]["segments"] = data["constants"]["segments"] + 0.12


def _cells_count(data):
    data["constants"]["cells"] += 1


@pytest.mark.parametrize("name, edit, check", [
    ("tabuada2007.tight.json", _segments_float, "grid shape"),
    ("zhang2001.lifted.json", _cells_count, "stated cell count"),
], ids=["tight-segments", "lifted-cells"])
def test_edited_grid_counts_of_a_linear_certificate_are_rejected(runner, tmp_path, name, edit, check):
    """``segments = 12.12`` passed as 12 (``int()``), a wrong cell count was not compared with the edges."""
    loop = CERTS / "linear" / f"{name.split('.')[0]}.loop.json"
    res = runner.invoke(main, ["verify", str(_edited(tmp_path, CERTS / "linear" / name, edit)), str(loop)])
    assert res.exit_code == 1 and check in res.output, res.output
