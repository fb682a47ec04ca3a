"""Killing a sweep and a validation mid-way (issue 10, acceptance 3).

Each test starts the command line as a process of its own (in a new session, so the signal reaches
the whole process group, as Ctrl-C in a terminal does, Dask's worker processes included), waits
until the first part file exists, sends SIGINT or SIGKILL, checks what the interrupted run left,
runs the same command again (in this process, to save a second start-up of a few seconds) and
checks that it resumed (its cost estimate counts the work kept) and that its
outputs equal an uninterrupted run with the same seed, exactly, with nothing else left in the
output folder: no temporary file, no lock, no part files of the validation.

Sizes are small (a reduced paper model over 20 s, 80 arcs of ``linear_hai``) so that the whole
file runs in well under a minute; the SIGINT case of the sweep uses the default scheduler
(a local cluster of worker processes), the others the synchronous one.
"""

from __future__ import annotations

import inspect
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from hai_analysis._progress import ENV_VAR
from hai_analysis.cli import main
from hai_analysis.validate import SweepSpec, run_sweep
from hai_analysis.validate._outdir import EXIT_INTERRUPTED, LOCK_NAME
from hai_analysis.validate._sweep import parts_dir_of
from hai_analysis.validate._sweep_runs import chunk_plan

pytestmark = pytest.mark.skipif(not hasattr(os, "killpg"), reason="needs POSIX process groups")

ROOT = Path(__file__).resolve().parents[1]
CERT = ROOT / "certificates" / "linear_hai" / "design.json"
#: Longest wait for the first part file or for a process to end (s); far above the expected few seconds.
TIMEOUT = 120.0
#: 2 missions x 3 taus x 12 commanders, 4 commanders per task: 6 tasks of 12 runs, each long enough (20 s
#: simulated) that the tasks still running cannot all finish between the first part file and the signal.
SPEC = """\
[model]
name = "search_and_rescue"
[model.settings]
n_agents = 3
n_survivors = 2
[sweep]
missions = ["A", "C"]
tau = [0.5, 1.0, 2.0]
horizon = 20.0
chunk_size = 4
[commanders]
n = 12
seed = 7
[commanders.kappa.trust_rate]
dist = "uniform"
lo = 0.25
hi = 1.0
[simulation]
rtol = 1e-6
atol = 1e-8
max_step = 0.05
event_tol = 1e-6
"""
#: 80 arcs are 8 parts of 10: after the first part there are seven left to interrupt.
VALIDATE_ARGS = [str(CERT), "--runs", "80", "--seed", "5", "--falsify", "2"]


def _validate_cli() -> list[str]:
    """The ``validate`` command line: the registered one once it is ``cli._validate.validate_command``.

    Until ``cli._certify`` registers that command (see ``hai_analysis/cli/_validate.py``), the
    test runs it directly, so that it tests the resumable command either way.
    """
    if main.commands["validate"].callback.__module__ == "hai_analysis.cli._validate":
        return [sys.executable, "-m", "hai_analysis.cli", "validate"]
    return [sys.executable, "-c", "from hai_analysis.cli._validate import validate_command; validate_command()()"]


def _env(progress: str) -> dict:
    return {**os.environ, ENV_VAR: progress}


def _default_sigint() -> None:
    # a pytest-xdist worker may run with SIGINT ignored; an ignored signal stays ignored across exec, and
    # Python then installs no KeyboardInterrupt handler: the child would never see the Ctrl-C under test
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(cmd: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=cwd, env=_env("0"), start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)


def _interrupt_after_first_part(proc: subprocess.Popen, pattern: str, folder: Path, sig: int):
    """Wait for a file matching ``pattern`` under ``folder``, then send ``sig`` to the process group."""
    deadline = time.monotonic() + TIMEOUT
    while not list(folder.glob(pattern)):
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the command ended (exit {proc.returncode}) before writing a part file:\n{out}\n{err}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"no part file after {TIMEOUT} s")
        time.sleep(0.02)
    os.killpg(proc.pid, sig)
    out, err = proc.communicate(timeout=TIMEOUT)
    return proc.returncode, out, err


def _rerun(command, args: list[str], cwd: Path, monkeypatch):
    """The same command again, in this process (no second start-up), with the estimate and the bar shown."""
    monkeypatch.chdir(cwd)
    return _runner().invoke(command, args, env={ENV_VAR: "1"})


def _runner() -> CliRunner:
    # click < 8.2 mixes stderr into output unless told not to; 8.2 removed the argument and keeps both apart
    if "mix_stderr" in inspect.signature(CliRunner.__init__).parameters:
        return CliRunner(mix_stderr=False)
    return CliRunner()


def _temporaries(folder: Path) -> list[str]:
    return [str(p) for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name == LOCK_NAME]


def _check_interrupted(rc: int, err: str, sig: int) -> None:
    if sig == signal.SIGINT:
        assert rc == EXIT_INTERRUPTED, err
        assert "interrupted:" in err and "run the same command again to resume" in err
        assert "Traceback" not in err, err             # nor from Dask's worker processes
    else:
        assert rc == -signal.SIGKILL


# ---------------------------------------------------------------- the sweep
@pytest.fixture(scope="module")
def sweep_reference(tmp_path_factory):
    """The uninterrupted table (synchronous; the table is the same under every scheduler)."""
    folder = tmp_path_factory.mktemp("sweep_ref")
    (folder / "s.toml").write_text(SPEC)
    spec = SweepSpec.from_toml(folder / "s.toml")
    return spec, run_sweep(spec, folder / "out", scheduler="synchronous").table


@pytest.mark.parametrize("sig, scheduler", [(signal.SIGINT, []), (signal.SIGKILL, ["--scheduler", "synchronous"])],
                         ids=["SIGINT-processes", "SIGKILL-synchronous"])
def test_an_interrupted_sweep_resumes_to_the_uninterrupted_table(tmp_path, sweep_reference, sig, scheduler,
                                                                  monkeypatch):
    spec, reference = sweep_reference
    (tmp_path / "s.toml").write_text(SPEC)
    out = tmp_path / "out"
    args = ["sweep", "s.toml", "--out", "out"]
    cmd = [sys.executable, "-m", "hai_analysis.cli", *args, "--json", *scheduler]
    rc, _, err = _interrupt_after_first_part(_start(cmd, tmp_path), "parts-*/*.parquet", out, sig)
    _check_interrupted(rc, err, sig)
    parts = parts_dir_of(spec, out)
    kept = sorted(p.name for p in parts.glob("*.parquet"))
    n_tasks = len(chunk_plan(spec))
    assert 1 <= len(kept) < n_tasks                                  # killed mid-way
    assert not (out / "runs.parquet").exists() and not (out / "spec.json").exists()
    if sig == signal.SIGINT:                                         # a clean stop leaves only the parts
        assert sorted(p.name for p in out.iterdir()) == [parts.name] and _temporaries(out) == []

    again = _rerun(main, [*args, "--scheduler", "synchronous"], tmp_path, monkeypatch)
    assert again.exit_code == 0, again.output
    assert f"{len(kept) * 12} done before (resumed)" in again.stderr     # the estimate counts the kept runs
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), reference)
    meta = json.loads((out / "spec.json").read_text())
    assert meta["tasks_resumed"] >= len(kept) and meta["tasks_run"] == n_tasks - meta["tasks_resumed"]
    assert sorted(p.name for p in out.iterdir()) == [parts.name, "runs.parquet", "spec.json"]
    assert len(list(parts.iterdir())) == n_tasks and _temporaries(out) == []
    assert f"{spec.n_runs} runs in" in again.stdout


# ---------------------------------------------------------------- the validation
@pytest.fixture(scope="module")
def validation_reference(tmp_path_factory):
    """The uninterrupted outputs of the same command, run in this process."""
    from hai_analysis.cli._validate import validate_command

    out = tmp_path_factory.mktemp("validate_ref") / "out"
    res = _runner().invoke(validate_command(), [*VALIDATE_ARGS, "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return {name: (out / name).read_bytes() for name in ("arcs.csv", "validation.json")}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_an_interrupted_validation_resumes_to_the_uninterrupted_report(tmp_path, validation_reference, sig,
                                                                      monkeypatch):
    from hai_analysis.cli._validate import validate_command

    out = tmp_path / "out"
    cmd = _validate_cli() + VALIDATE_ARGS + ["--out", "out", "--json"]
    rc, _, err = _interrupt_after_first_part(_start(cmd, tmp_path), "parts-*/arcs-*.json", out, sig)
    _check_interrupted(rc, err, sig)
    assert not any((out / name).exists() for name in ("arcs.csv", "validation.json", "U.png"))
    [parts] = out.glob("parts-*")
    kept = len(list(parts.glob("arcs-*.json")))
    assert 1 <= kept < 8                                             # 80 arcs are 8 parts of 10
    if sig == signal.SIGINT:
        assert sorted(p.name for p in out.iterdir()) == [parts.name] and _temporaries(out) == []

    again = _rerun(validate_command(), [*VALIDATE_ARGS, "--out", "out"], tmp_path, monkeypatch)
    assert again.exit_code == 0, again.output
    assert f"{kept * 10} done before (resumed)" in again.stderr
    assert (out / "arcs.csv").read_bytes() == validation_reference["arcs.csv"]
    assert json.loads((out / "validation.json").read_bytes()) == json.loads(validation_reference["validation.json"])
    assert "PASSED" in again.stdout
    assert (out / "U.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in out.iterdir()) == ["U.png", "arcs.csv", "validation.json"]   # parts removed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]        # no temporary folder beside --out


# ---------------------------------------------------------------- in this process: interrupted before any part
def test_a_sweep_interrupted_before_its_first_part_leaves_nothing(tmp_path, monkeypatch):
    from hai_analysis.validate import _sweep

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(_sweep, "simulate_chunk", interrupted)
    (tmp_path / "s.toml").write_text(SPEC)
    res = CliRunner().invoke(main, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "new" / "out"),
                                    "--scheduler", "synchronous", "--json"])
    assert res.exit_code == EXIT_INTERRUPTED
    assert "interrupted: no task had finished; nothing was written" in res.output and "Traceback" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_validation_interrupted_before_its_first_part_leaves_nothing(tmp_path, monkeypatch):
    from hai_analysis.cli._validate import validate_command
    from hai_analysis.validate import _cert_validation

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(_cert_validation, "_check_arc", interrupted)
    res = CliRunner().invoke(validate_command(), [*VALIDATE_ARGS, "--out", str(tmp_path / "new" / "out")])
    assert res.exit_code == EXIT_INTERRUPTED
    assert "interrupted: nothing was written" in res.output and "Traceback" not in res.output
    assert list(tmp_path.iterdir()) == []


def test_unreadable_validation_parts_are_discarded_reported_and_simulated_again(tmp_path):
    from hai_analysis.certify import LinearLoop, load_certificate
    from hai_analysis.validate import PartFileWarning, validate_linear_certificate, validation_parts

    linear = ROOT / "certificates" / "linear"
    cert = load_certificate(linear / "tabuada2007.closed-form.json")
    loop = LinearLoop.from_file(linear / "tabuada2007.loop.json")
    plain = validate_linear_certificate(cert, loop, runs=21, seed=2)

    def parts():
        return validation_parts(cert, tmp_path, runs=21, seed=2, linear_loop=loop)

    first = validate_linear_certificate(cert, loop, runs=21, seed=2, parts=parts())
    files = sorted(parts().folder.glob("arcs-*.json"))
    assert [p.name for p in files] == ["arcs-0000000.json", "arcs-0000010.json", "arcs-0000020.json"]
    files[1].write_bytes(files[1].read_bytes()[:100])                            # truncated by a killed writer
    files[2].write_text(files[2].read_text().replace(parts().digest, "0" * 16))  # another validation's part
    with pytest.warns(PartFileWarning) as caught:
        again = validate_linear_certificate(cert, loop, runs=21, seed=2, parts=parts())
    assert [any(f.name in str(w.message) for w in caught) for f in files] == [False, True, True]
    assert plain.to_dict() == first.to_dict() == again.to_dict()
    pd.testing.assert_frame_equal(again.to_pandas(), plain.to_pandas())
    assert validation_parts(cert, tmp_path, runs=22, seed=2, linear_loop=loop).folder != parts().folder
