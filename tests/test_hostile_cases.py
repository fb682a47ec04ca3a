"""Issue 10, acceptance 1: the cases of the issue's list that no earlier test held.

Each test asserts the exit code, that the message names the problem (and the limit or the fix), and that
nothing was written or replaced.  The cases already held elsewhere are listed in the table of the
session report; this file adds: one run per ``--out`` (lock files), read-only outputs, caps on the
requested tau and the validation horizon, a 3000 x 3000 loop file, certificates given with a model of
another kind, decode errors of loop files and sweep specs, size caps in every command that builds a
model, internal errors (exit 3, ``--debug``, ``--verbose``) and the README's quick start.

Everything here is refused before work starts or runs a tiny model (``tabuada2007``, a 2-state loop).
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hai_analysis import _atomic
from hai_analysis.cli import _common as _cli_common
from hai_analysis._input import MAX_HORIZON, MAX_TAU
from hai_analysis.certify.linear._loop import MAX_FILE_DIM
from hai_analysis.cli import main

ROOT = Path(__file__).resolve().parent.parent
CERTS = ROOT / "certificates"
LOOP_FILE = CERTS / "linear" / "tabuada2007.loop.json"
LINEAR_CERT = CERTS / "linear" / "tabuada2007.closed-form.json"
TWO_BLOCK_CERT = CERTS / "linear_hai" / "design.json"
SIM = ["simulate", "--model", "tabuada2007", "--horizon", "2", "--no-figures"]
CERTIFY_LOOP = ["certify", str(LOOP_FILE), "--method", "closed-form"]


@pytest.fixture()
def runner():
    yield CliRunner()
    _cli_common.set_output_level(False, False)      # --verbose / --debug of one test do not leak into the next


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` (files with their bytes, folders as None): nothing written or replaced."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def refused(res, *words, code: int = 2):
    assert res.exit_code == code, res.output
    for w in words:
        assert w in res.output, (w, res.output)
    assert "Traceback" not in res.output


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# ---------------------------------------------------------------- 1. one run per --out: a lock file
@pytest.mark.parametrize("cmd", [
    SIM,
    ["paper"],
    ["boundary", "--model", "tabuada2007"],
    ["validate", str(LINEAR_CERT), str(LOOP_FILE), "--runs", "2"],
], ids=["simulate", "paper", "boundary", "validate"])
def test_an_out_folder_locked_by_a_live_run_is_refused_before_work(runner, tmp_path, cmd):
    out = tmp_path / "run"
    lock = _atomic.lock_path(out)
    lock.write_text(f"{os.getpid()} {socket.gethostname()}\n")      # this test's process: alive
    before = snapshot(tmp_path)
    res = runner.invoke(main, [*cmd, "--out", str(out)])
    refused(res, f"{out} is being written by another run", f"lock file {lock} is held by process {os.getpid()}",
            "Fix: wait for that run to finish", f"delete {lock}")
    assert snapshot(tmp_path) == before                              # the other run's lock stays, nothing else


def test_a_certificate_file_locked_by_a_live_run_is_refused_before_work(runner, tmp_path):
    out = tmp_path / "cert.json"
    _atomic.lock_path(out).write_text(f"{os.getpid()} {socket.gethostname()}\n")
    before = snapshot(tmp_path)
    res = runner.invoke(main, [*CERTIFY_LOOP, "--out", str(out)])
    refused(res, "is being written by another run", ".cert.json.lock")
    assert snapshot(tmp_path) == before


def test_a_stale_lock_of_an_ended_run_is_taken_and_removed(runner, tmp_path):
    out = tmp_path / "cert.json"
    lock = _atomic.lock_path(out)
    lock.write_text(f"{_dead_pid()} {socket.gethostname()}\n")
    res = runner.invoke(main, [*CERTIFY_LOOP, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["method"] == "closed-form"
    assert not lock.exists()


def test_a_second_process_writing_to_the_same_out_is_refused_while_the_first_runs(runner, tmp_path, monkeypatch):
    """Two real processes: the second starts while the first (this one) holds the lock, mid-certification."""
    import hai_analysis.certify as certify_pkg

    out = tmp_path / "cert.json"
    real = certify_pkg.certify_linear
    seen = {}

    def certify_and_start_a_rival(*args, **kwargs):
        seen["lock"] = _atomic.lock_path(out).read_text()
        seen["before"] = snapshot(tmp_path)
        seen["rival"] = subprocess.run([sys.executable, "-m", "hai_analysis.cli", *CERTIFY_LOOP, "--out", str(out),
                                        "--force"], capture_output=True, text=True, timeout=120)
        seen["after"] = snapshot(tmp_path)
        return real(*args, **kwargs)

    monkeypatch.setattr(certify_pkg, "certify_linear", certify_and_start_a_rival)
    res = runner.invoke(main, [*CERTIFY_LOOP, "--out", str(out)])
    assert res.exit_code == 0, res.output
    rival = seen["rival"]
    assert rival.returncode == 2, rival.stderr
    assert "is being written by another run" in rival.stderr and f"process {os.getpid()}" in rival.stderr
    assert seen["lock"].split()[0] == str(os.getpid())
    assert seen["after"] == seen["before"]                           # the rival wrote nothing
    assert json.loads(out.read_text())["method"] == "closed-form"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cert.json"]   # lock removed at the end


def test_a_simulation_holds_the_lock_while_it_runs_and_removes_it(runner, tmp_path, monkeypatch):
    import importlib

    pkg = importlib.import_module("hai_analysis.simulate")          # the package, whose `simulate` the command calls
    real = pkg.simulate
    out = tmp_path / "a" / "run"
    held = []

    def spy(*args, **kwargs):
        held.append(_atomic.lock_path(out).read_text().split()[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(pkg, "simulate", spy)
    res = runner.invoke(main, [*SIM, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert held == [str(os.getpid())]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["run"]


def test_boundary_holds_the_lock_while_it_runs_and_removes_it(runner, tmp_path, monkeypatch):
    """Like every writing command, boundary holds the lock of --out for the whole run (issue 22)."""
    import importlib

    pkg = importlib.import_module("hai_analysis.validate")
    real = pkg.empirical_boundary
    out = tmp_path / "b"
    held = []

    def spy(*args, **kwargs):
        held.append(_atomic.lock_path(out).read_text().split()[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(pkg, "empirical_boundary", spy)
    res = runner.invoke(main, ["boundary", "--model", "tabuada2007", "--tau-hi", "1", "--tol", "0.25", "--quiet",
                               "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert held == [str(os.getpid())]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"] and (out / "boundary.csv").is_file()


def test_the_lock_is_exclusive_between_processes_and_released_on_failure(tmp_path):
    out = tmp_path / "o"
    child = subprocess.Popen([sys.executable, "-c", "import sys; from hai_analysis._atomic import out_lock\n"
                              f"with out_lock({str(out)!r}):\n    print('held', flush=True); sys.stdin.readline()"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "held"
        with pytest.raises(ValueError, match=f"held by process {child.pid}"):
            with _atomic.out_lock(out):
                pass
    finally:
        child.communicate("\n", timeout=60)
    with pytest.raises(RuntimeError):
        with _atomic.out_lock(out):
            raise RuntimeError("the run failed")
    assert list(tmp_path.iterdir()) == []                            # no lock left behind


def test_an_unreadable_lock_is_held_until_it_is_old(tmp_path):
    out = tmp_path / "o"
    lock = _atomic.lock_path(out)
    lock.write_text("")                                              # a writer killed between create and write
    with pytest.raises(ValueError, match="its owner is unknown"):
        with _atomic.out_lock(out):
            pass
    old = time.time() - 2 * _atomic.UNREADABLE_LOCK_AGE
    os.utime(lock, (old, old))
    with _atomic.out_lock(out):
        assert lock.read_text().split()[0] == str(os.getpid())
    assert not lock.exists()


# ---------------------------------------------------------------- 2. read-only outputs
@pytest.fixture()
def read_only(tmp_path, monkeypatch):
    """A folder without write permission; as root (who may write anyway) ``os.access`` answers as for a user."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    if os.geteuid() == 0:
        real = os.access

        def access(path, mode, **kwargs):
            return False if Path(path) == folder and mode & os.W_OK else real(path, mode, **kwargs)

        monkeypatch.setattr(_atomic.os, "access", access)
    yield folder
    folder.chmod(0o755)


VALIDATE_LOOP = ["validate", str(LINEAR_CERT), str(LOOP_FILE), "--runs", "2"]


@pytest.mark.parametrize("cmd,name", [(SIM, "run"), (SIM, None), (CERTIFY_LOOP, "cert.json"),
                                      (VALIDATE_LOOP, "val"), (VALIDATE_LOOP, None)],
                         ids=["simulate-inside", "simulate-itself", "certify", "validate-inside", "validate-itself"])
def test_an_out_in_a_read_only_folder_is_refused_before_work(runner, tmp_path, read_only, cmd, name):
    out = read_only / name if name else read_only
    before = snapshot(tmp_path)
    res = runner.invoke(main, [*cmd, "--out", str(out)])
    refused(res, "not writable", str(read_only), "nothing was written", "Fix:")
    assert snapshot(tmp_path) == before


def test_validate_outputs_are_written_together_or_not_at_all(runner, tmp_path, monkeypatch):
    out = tmp_path / "val"
    out.mkdir()
    (out / "arcs.csv").write_text("an old table")

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_atomic.tempfile, "mkdtemp", no_space)      # the staging folder cannot be made
    res = runner.invoke(main, ["validate", str(LINEAR_CERT), str(LOOP_FILE), "--runs", "2", "--out", str(out)])
    refused(res, "cannot write the outputs into", "No space left on device", "nothing was written")
    after = snapshot(tmp_path)
    # the finished arcs stay as resume state (parts-*/), so that the same command run again resumes;
    # no output file is written or replaced
    resume_state = {k for k in after if k.startswith("val/parts-")}
    assert {k: v for k, v in after.items() if k not in resume_state} == {"val": None, "val/arcs.csv": b"an old table"}


def test_a_read_only_summary_is_replaced_together_with_its_arc(runner, tmp_path):
    """The issue's case: a new arc.npz beside an old summary.json.  Both are replaced, or neither."""
    out = tmp_path / "run"
    assert runner.invoke(main, [*SIM, "--out", str(out)]).exit_code == 0, "first run"
    (out / "summary.json").chmod(0o444)
    res = runner.invoke(main, [*SIM, "--horizon", "3", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(res.stdout)
    with np.load(out / "arc.npz") as arc:
        assert float(arc["t"][-1]) == pytest.approx(3.0)             # the arc of the run that wrote the summary
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# ---------------------------------------------------------------- 3. caps before work
@pytest.mark.parametrize("value", ["1e300", "inf", "nan", "0", "-1", f"{2 * MAX_TAU:g}"])
@pytest.mark.parametrize("model", [str(LOOP_FILE), "tabuada2007"], ids=["loop-file", "built-in"])
def test_certify_tau_must_be_finite_positive_and_below_the_cap(runner, tmp_path, model, value):
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", model, "--tau", value, "--out", str(out)])
    refused(res, f"--tau must be a positive, finite minimum inter-sample time in (0, {MAX_TAU:g}] s", "Fix:")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,option", [(["--tau-p", "inf", "--tau-c", "0.5"], "--tau-p"),
                                         (["--tau-p", "0.2", "--tau-c", "1e300"], "--tau-c")])
def test_certify_tau_p_and_tau_c_are_capped(runner, tmp_path, args, option):
    res = runner.invoke(main, ["certify", "linear_hai", *args, "--out", str(tmp_path / "c.json")])
    refused(res, f"{option} must be a positive, finite minimum inter-sample time in (0, {MAX_TAU:g}]")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["1e12", "nan", "0"])
def test_validate_horizon_is_capped(runner, tmp_path, value):
    out = tmp_path / "val"
    res = runner.invoke(main, ["validate", str(TWO_BLOCK_CERT), "--horizon", value, "--out", str(out)])
    refused(res, f"--horizon must be in (0, {MAX_HORIZON:g}] s", "Fix:")
    assert list(tmp_path.iterdir()) == []


def test_simulate_horizon_refusal_names_the_cost(runner, tmp_path):
    res = runner.invoke(main, [*SIM, "--horizon", "1e12", "--out", str(tmp_path / "o")])
    refused(res, f"(0, {MAX_HORIZON:g}] s", "1e+14 grid points")
    assert list(tmp_path.iterdir()) == []


def test_a_3000_state_loop_file_is_refused_quickly_with_the_limit(runner, tmp_path):
    n = 3000
    row = "[" + ",".join(["0"] * n) + "]"
    path = tmp_path / "big.json"
    path.write_text('{"A": [' + ",".join([row] * n) + '], "B": [' + ",".join(["[1]"] * n) + '], "K": [' + row + "]}")
    out = tmp_path / "cert.json"
    start = time.perf_counter()
    res = runner.invoke(main, ["certify", str(path), "--out", str(out)])
    elapsed = time.perf_counter() - start
    refused(res, "big.json", f"'A' has {n} rows, above the limit of {MAX_FILE_DIM}", "MAX_FILE_DIM", "Fix:")
    assert not out.exists()
    assert elapsed < 20, elapsed            # was 2 minutes of work before "not certified"


@pytest.mark.parametrize("cmd", [["check-assumptions"], ["certify", "search_and_rescue"],
                                 ["tau-bounds", "search_and_rescue"]])
def test_model_size_caps_hold_in_every_command_that_builds_a_model(runner, cmd):
    res = runner.invoke(main, [*cmd, "--set", "n_agents=1000000000"])
    refused(res, "n_agents must be an integer in [2, 1000]", "Fix:")


# ---------------------------------------------------------------- 4. a certificate and a model of another kind
@pytest.mark.parametrize("cmd", ["verify", "validate"])
def test_a_loop_file_given_for_a_certificate_of_a_model_is_refused(runner, tmp_path, cmd):
    out = ["--out", str(tmp_path / "val"), "--runs", "2"] if cmd == "validate" else []
    res = runner.invoke(main, [cmd, str(TWO_BLOCK_CERT), str(LOOP_FILE), *out])
    refused(res, "design.json is a certificate of the model 'linear_hai'", "not of a linear loop file",
            "Fix: give 'linear_hai'")
    assert "lacks required key" not in res.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cmd", ["verify", "validate"])
@pytest.mark.parametrize("model,message", [
    (None, "is a certificate of a loop file: give the loop file as MODEL"),
    ("tabuada2007", "is a certificate of a loop file: give the loop file as MODEL"),
    ("missing.json", "model file 'missing.json' does not exist"),
])
def test_a_loop_certificate_without_its_loop_file_names_what_is_missing(runner, tmp_path, cmd, model, message):
    out = ["--out", str(tmp_path / "val")] if cmd == "validate" else []
    res = runner.invoke(main, [cmd, str(LINEAR_CERT), *([model] if model else []), *out])
    refused(res, message)
    assert "lacks required key" not in res.output
    assert list(tmp_path.iterdir()) == []


def test_a_certificate_of_another_model_names_both(runner):
    res = runner.invoke(main, ["verify", str(TWO_BLOCK_CERT), "tabuada2007"])
    refused(res, "is a certificate of 'linear_hai', not of 'tabuada2007'")


# ---------------------------------------------------------------- 5. decode errors name the file
@pytest.mark.parametrize("name,content,problem", [
    ("loop.json", '{"A": [[0, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]]', "not valid JSON"),
    ("loop.toml", "A = [[0, 1], [-2, 3]\nB = [[0], [1]]\n", "not valid TOML"),
    ("loop.json", b"\xff\xfe{}", "is not UTF-8 text"),
])
def test_decode_errors_of_loop_files_name_the_file(runner, tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(path), "--out", str(out)])
    refused(res, f"{path}: {problem}", "expected a", "Fix:")
    assert not out.exists()


def test_decode_errors_of_sweep_specs_name_the_file(runner, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[model]\nname = "tabuada2007"\n[sweep\n')
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o")])
    refused(res, f"{spec}: not valid TOML", "Fix:")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


# ---------------------------------------------------------------- 6. internal errors, --debug and --verbose
@pytest.fixture()
def bug(monkeypatch):
    """Make the model lookup fail as a bug would (an exception no command expects)."""
    import hai_analysis.library as library

    def broken(*args, **kwargs):
        raise KeyError("an internal table entry")

    monkeypatch.setattr(library, "resolve_model", broken)


def test_an_internal_error_exits_3_and_asks_for_a_report(runner, tmp_path, bug):
    out = tmp_path / "run"
    res = runner.invoke(main, [*SIM, "--out", str(out)])
    refused(res, "internal error: KeyError", "an internal table entry", "This is a bug in hai-analysis",
            "please report it", "hai-analysis --debug", code=_cli_common.EXIT_INTERNAL)
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback_of_an_internal_error(runner, tmp_path, bug):
    res = runner.invoke(main, ["--debug", *SIM, "--out", str(tmp_path / "run")])
    assert res.exit_code == _cli_common.EXIT_INTERNAL, res.output
    assert "Traceback (most recent call last)" in res.stderr and "in broken" in res.stderr
    assert "internal error: KeyError" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback_of_a_user_error_too(runner, tmp_path):
    loop = tmp_path / "dup.json"
    loop.write_text('{"A": [[0, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]], "K": [[1, -5]]}')
    plain = runner.invoke(main, ["certify", str(loop)])
    refused(plain, "key 'K' is given twice")
    res = runner.invoke(main, ["--debug", "certify", str(loop)])
    assert res.exit_code == 2 and "Traceback (most recent call last)" in res.stderr, res.output
    assert "error: " in res.stderr and "key 'K' is given twice" in res.stderr


def test_out_of_memory_is_an_internal_error_naming_a_missing_limit(runner, monkeypatch):
    import hai_analysis.library as library

    def huge(*args, **kwargs):
        raise MemoryError()

    monkeypatch.setattr(library, "resolve_model", huge)
    res = runner.invoke(main, ["check-assumptions"])
    refused(res, "internal error: MemoryError", "ran out of memory", "size limit is missing",
            code=_cli_common.EXIT_INTERNAL)


def test_verbose_logs_the_run_time_on_stderr_only(runner):
    quiet = runner.invoke(main, ["models", "--json"])
    assert quiet.exit_code == 0 and quiet.stderr == ""
    res = runner.invoke(main, ["--verbose", "models", "--json"])
    assert res.exit_code == 0, res.output
    assert re.search(r"INFO hai_analysis: models done in \d+\.\d s", res.stderr), res.stderr
    assert json.loads(res.stdout) == json.loads(quiet.stdout)


def test_main_help_lists_the_exit_codes_and_the_options(runner):
    res = runner.invoke(main, ["--help"])
    assert res.exit_code == 0
    assert "--verbose" in res.output and "--debug" in res.output and "3 an internal error" in res.output


# ---------------------------------------------------------------- 7. README
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    return [line.split("#")[0].strip() for b in blocks for line in b.splitlines() if line.startswith("hai-analysis")]


def test_readme_says_to_activate_the_environment_before_calling_hai_analysis():
    first_bare = README.index("\nhai-analysis ")
    assert "source .venv/bin/activate" in README[:first_bare]


def test_readme_names_only_input_files_that_are_shipped_or_written_before():
    written = set()
    for cmd in _commands():
        words = cmd.split()
        for i, word in enumerate(words):
            if not re.search(r"\.(toml|json)$", word):
                continue
            if words[i - 1] == "--out":
                written.add(word)
            elif word not in written:
                assert (ROOT / word).is_file(), f"README: {cmd!r} names {word}, which is not shipped"


def test_readme_command_line_block_states_each_run_time():
    section = README[README.index("## Command line"):]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    for line in block.splitlines():
        assert re.search(r"#.*\b\d+(\.\d+)? s\b", line), f"README: no run time for {line!r}"
