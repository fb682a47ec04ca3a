"""Bounded sweeps and validations (issue 10): sizes refused before any work with the limit named,
a cost estimate before the work starts, one run per output folder, and no leftovers: no empty
part folder, no stale temporary file, no unreadable part file used, no half-written outputs.

Sweeps here use Tabuada's one-sampler loop (fast) with the synchronous scheduler.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from hai_analysis import _errors
from hai_analysis._progress import ENV_VAR
from hai_analysis.cli import main
from hai_analysis.validate import SweepResult, SweepSpec, run_sweep
from hai_analysis.validate._outdir import LOCK_NAME, PartFileWarning, folder_lock
from hai_analysis.validate._sweep import parts_dir_of
from hai_analysis.validate._sweep_spec import MAX_RUNS

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ROOT / "certificates" / "linear"
TABUADA = ('[model]\nname = "tabuada2007"\n[sweep]\nmissions = ["unit_x1", "unit_x2"]\ntau = {tau}\n'
           "horizon = {horizon}\n{extra}")


@pytest.fixture()
def runner():
    # click < 8.2 mixes stderr into output unless told not to; 8.2 removed the argument and keeps both apart
    if "mix_stderr" in inspect.signature(CliRunner.__init__).parameters:
        return CliRunner(mix_stderr=False)
    return CliRunner()


def _spec(tmp_path: Path, tau="[0.3, 0.8]", horizon=5.0, extra="") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(TABUADA.format(tau=tau, horizon=horizon, extra=extra))
    return path


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# ---------------------------------------------------------------- sizes a sweep cannot do
@pytest.mark.parametrize("tau, extra, words", [
    ("{ start = 0.1, stop = 1.0, num = 1e9 }", "", ["sweep.tau.num", f"must be an integer in [1, {MAX_RUNS}]"]),
    ("{ start = 0.1, stop = 1.0, num = 1000000000 }", "", ["sweep.tau.num", f"[1, {MAX_RUNS}]"]),
    ("[0.3]", "[commanders]\nn = 1000000000\nseed = 0\n", ["1000000000 commanders = 2000000000 runs",
                                                          f"above the limit of {MAX_RUNS}"]),
    ("[0.3]", "[commanders]\nn = 1e9\nseed = 0\n", ["commanders.n", f"must be an integer in [1, {MAX_RUNS}]"]),
    ("[0.3, 50.0]", "", ["sweep.tau", "tau 50 s is longer than the horizon (5 s)"]),        # issue 24
], ids=["num-1e9-float", "num-1e9", "n-1e9", "n-1e9-float", "tau-above-horizon"])
def test_sizes_a_sweep_cannot_do_are_refused_before_work(runner, tmp_path, monkeypatch, tau, extra, words):
    from hai_analysis import validate

    def never(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(validate, "run_sweep", never)
    spec = _spec(tmp_path, tau=tau, extra=extra)
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "synchronous"])
    assert res.exit_code == 2, res.output
    for w in [str(spec), *words, "Fix:"]:
        assert w in res.stderr, (w, res.stderr)
    assert "Traceback" not in res.output
    assert _files(tmp_path) == ["s.toml"]
    # the 1e5 x 1e5 tau_plant x tau_commander grid: tests/test_cli_input.py


# ---------------------------------------------------------------- the cost estimate
def test_the_estimate_comes_before_the_work_on_stderr(runner, tmp_path):
    spec = _spec(tmp_path)
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "synchronous"],
                        env={ENV_VAR: "1"})
    assert res.exit_code == 0, res.output
    first = res.stderr.splitlines()[0]
    assert first.startswith("sweep: 4 runs to do (2 missions x 2 tau x 1 commander, 2 tasks to do); expected about")
    assert "s per run" in first and "of compute" in first
    assert "sweep:" not in res.stdout
    recorded = json.loads((tmp_path / "out" / "spec.json").read_text())["estimate"]
    assert recorded["runs"] == 4 and recorded["resumed"] == 0 and recorded["cpu_seconds"] > 0


def test_no_estimate_in_json_mode(runner, tmp_path):
    res = runner.invoke(main, ["sweep", str(_spec(tmp_path)), "--out", str(tmp_path / "out"), "--scheduler",
                               "synchronous", "--json"], env={ENV_VAR: "1"})
    assert res.exit_code == 0, res.output
    assert res.stderr == "" and len(json.loads(res.stdout)) == 4


def test_the_estimate_grows_with_the_work_and_counts_only_what_is_left(tmp_path):
    from hai_analysis.validate._cost import sweep_cost

    def estimate(**kw):
        return sweep_cost(SweepSpec.from_toml(_spec(tmp_path, **kw)), tasks=2, runs=4, resumed=0, workers=1)

    base = estimate()
    assert estimate(horizon=50.0).seconds_per_run > base.seconds_per_run
    assert estimate(tau="[0.03, 0.08]").seconds_per_run > base.seconds_per_run      # more samples per run
    half = dataclasses.replace(base, runs=2, resumed=2)
    assert half.cpu_seconds < base.cpu_seconds and "2 done before (resumed)" in half.message()
    assert dataclasses.replace(base, workers=2).wall_seconds == pytest.approx(base.cpu_seconds / 2)


def test_a_validation_announces_its_cost_before_the_first_arc():
    from hai_analysis.certify import LinearLoop, load_certificate
    from hai_analysis.validate import validate_linear_certificate

    events = []
    validate_linear_certificate(load_certificate(LINEAR / "tabuada2007.closed-form.json"),
                                LinearLoop.from_file(LINEAR / "tabuada2007.loop.json"), runs=3,
                                announce=lambda est: events.append(("estimate", est.runs)),
                                progress=lambda n=1, expect=0: events.append(("progress", n, expect)))
    assert events[0] == ("estimate", 3) and events[1] == ("progress", 0, 3) and len(events) == 5


# ---------------------------------------------------------------- one run per folder, no leftovers
def test_a_second_run_into_a_busy_folder_is_refused(runner, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with folder_lock(out, "sweep"):
        res = runner.invoke(main, ["sweep", str(_spec(tmp_path)), "--out", str(out), "--scheduler", "synchronous"])
        assert res.exit_code == 2, res.output
        assert "another sweep is writing into" in res.stderr and "Fix:" in res.stderr
        assert _files(out) == [LOCK_NAME]
    assert _files(out) == []                             # the holder removes its lock


def test_a_refused_scheduler_creates_nothing(tmp_path):
    spec = SweepSpec.from_toml(_spec(tmp_path))
    with pytest.raises(_errors.ParameterError, match="scheduler must be"):
        run_sweep(spec, tmp_path / "new" / "out", scheduler="gpu")
    assert _files(tmp_path) == ["s.toml"]


def test_stale_temporaries_of_a_killed_run_are_removed_and_nothing_is_left(tmp_path):
    spec = SweepSpec.from_toml(_spec(tmp_path))
    out = tmp_path / "out"
    parts = parts_dir_of(spec, out)
    parts.mkdir(parents=True)
    (parts / ".unit_x1-0000.parquet.abc123.tmp").write_bytes(b"PAR1 half")     # what SIGKILL leaves
    (out / ".runs.parquet.def456.tmp").write_bytes(b"PAR1 half")
    (out / "notes.txt").write_text("not ours: kept")
    run_sweep(spec, out, scheduler="synchronous")
    assert _files(out) == sorted([parts.name, f"{parts.name}/unit_x1-0000.parquet",
                                  f"{parts.name}/unit_x2-0000.parquet", "notes.txt", "runs.parquet", "spec.json"])


def test_a_part_with_the_wrong_rows_is_discarded_and_reported(tmp_path):
    spec = SweepSpec.from_toml(_spec(tmp_path))
    first = run_sweep(spec, tmp_path / "a", scheduler="synchronous").table
    part = parts_dir_of(spec, tmp_path / "a") / "unit_x2-0000.parquet"
    pd.read_parquet(part).iloc[:1].to_parquet(part, index=False)            # readable, but not the task's runs
    with pytest.warns(PartFileWarning, match="unit_x2-0000.parquet"):
        again = run_sweep(spec, tmp_path / "a", scheduler="synchronous")
    pd.testing.assert_frame_equal(again.table, first)
    assert json.loads((tmp_path / "a" / "spec.json").read_text())["parts_discarded"] == [part.name]


def test_a_folder_without_its_manifest_is_not_a_finished_sweep(tmp_path):
    spec = SweepSpec.from_toml(_spec(tmp_path))
    out = tmp_path / "out"
    run_sweep(spec, out, scheduler="synchronous")
    assert len(SweepResult.load(out).table) == 4
    table = pd.read_parquet(out / "runs.parquet")
    table.iloc[:2].to_parquet(out / "runs.parquet", index=False)               # a table spec.json does not record
    with pytest.raises(_errors.ParameterError, match="is not the table .*spec.json records.*Fix: run the sweep"):
        SweepResult.load(out)
    (out / "spec.json").unlink()
    with pytest.raises(_errors.ParameterError, match="holds no finished sweep"):
        SweepResult.load(out)
    run_sweep(spec, out, scheduler="synchronous")                              # the rerun repairs it from its parts
    pd.testing.assert_frame_equal(SweepResult.load(out).table, table)


def test_validate_out_writes_its_outputs_together_or_not_at_all(runner, tmp_path, monkeypatch):
    import matplotlib.figure

    from hai_analysis.cli._validate import VALIDATE_FILES, validate_command

    out = tmp_path / "out"
    args = [str(LINEAR / "tabuada2007.closed-form.json"), str(LINEAR / "tabuada2007.loop.json"), "--runs", "3",
            "--out", str(out)]
    assert runner.invoke(validate_command(), args).exit_code == 0
    old = {name: (out / name).read_bytes() for name in VALIDATE_FILES}
    assert sorted(p.name for p in out.iterdir()) == sorted(VALIDATE_FILES)

    def read_only(self, *a, **kw):
        raise PermissionError(13, "Permission denied", "U.png")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", read_only)      # the last of the three fails
    res = runner.invoke(validate_command(), [*args[:2], "--runs", "4", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "cannot write the outputs" in res.stderr and "nothing was written" in res.stderr
    assert {name: (out / name).read_bytes() for name in VALIDATE_FILES} == old    # the old run's files, untouched
    [parts] = out.glob("parts-*")                                                  # the new arcs are kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]                   # no temporary folder beside
