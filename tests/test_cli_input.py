"""Every bad input is a clear error (exit 2, a message naming the problem and the fix, nothing written),
and outputs are written all or nothing (issue 10).

The readers of loop files, certificates and sweep specs share one input layer (hai_analysis._input):
size and nesting limits before any work, duplicate keys and non-numbers refused, the file named.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pandas as pd

import pytest
from click.testing import CliRunner

from hai_analysis import _atomic
from hai_analysis._input import MAX_DEPTH, MAX_FILE_BYTES, MAX_TOML_BYTES
from hai_analysis.certify.linear._loop import MAX_FILE_DIM
from hai_analysis.cli import main
from hai_analysis.validate import SweepSpec, run_sweep
from hai_analysis.validate import _sweep
from hai_analysis.validate._sweep_spec import MAX_RUNS

CERTS = Path(__file__).resolve().parent.parent / "certificates"
LOOP = {"name": "tabuada", "A": [[0, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]]}
TABUADA_SPEC = ('[model]\nname = "tabuada2007"\n[sweep]\nmissions = {missions}\ntau = {tau}\nhorizon = {horizon}\n'
                "{extra}")


@pytest.fixture()
def runner():
    return CliRunner()


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes (to check that nothing was written or replaced)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(res, *words):
    assert res.exit_code == 2, res.output
    for w in words:
        assert w in res.output, (w, res.output)
    assert "Traceback" not in res.output


def spec_text(missions='["unit_x1"]', tau="[0.3]", horizon=5.0, extra=""):
    return TABUADA_SPEC.format(missions=missions, tau=tau, horizon=horizon, extra=extra)


# ---------------------------------------------------------------- 1. one input layer
@pytest.mark.parametrize("kind", ["loop.json", "loop.toml", "cert.json", "spec.toml", "dotted.toml"])
def test_deeply_nested_files_are_refused_before_parsing_fails(runner, tmp_path, kind):
    path = tmp_path / kind
    if kind.endswith(".json"):
        path.write_text('{"A": ' + "[" * 10_000_000)                 # 10 MB of nesting
    elif kind == "dotted.toml":
        path.write_text("a" + ".a" * 100_000 + " = 1\n")             # quadratic in tomllib without the scan
    else:
        path.write_text("A = " + "[" * (MAX_TOML_BYTES - 10))
    args = {"loop": ["certify", str(path)], "cert": ["verify", str(path)],
            "spec": ["sweep", str(path), "--out", str(tmp_path / "o")],
            "dotted": ["sweep", str(path), "--out", str(tmp_path / "o")]}[kind.split(".")[0]]
    before = snapshot(tmp_path)
    res = runner.invoke(main, args)
    refused(res, str(path), f"deeper than {MAX_DEPTH}" if kind != "dotted.toml" else f"more than {MAX_DEPTH} parts",
            "Fix:")
    assert snapshot(tmp_path) == before


def test_moderate_nesting_is_refused_with_the_key_path(runner, tmp_path):
    path = tmp_path / "loop.json"
    deep = 1.0
    for _ in range(MAX_DEPTH + 3):
        deep = [deep]
    path.write_text(json.dumps({**LOOP, "A": [[0, 1], deep]}))
    refused(runner.invoke(main, ["certify", str(path)]), "loop.json", "nesting is deeper", "(at A[1]")


@pytest.mark.parametrize("cmd,name,limit", [("certify", "big.json", MAX_FILE_BYTES),
                                            ("verify", "big.json", MAX_FILE_BYTES),
                                            ("sweep", "big.toml", MAX_TOML_BYTES)])
def test_oversized_files_are_refused_before_reading(runner, tmp_path, cmd, name, limit):
    path = tmp_path / name
    with open(path, "wb") as fh:
        fh.truncate(limit + 1)                       # sparse: no disk used, nothing read
    res = runner.invoke(main, [cmd, str(path)] + (["--out", str(tmp_path / "o")] if cmd == "sweep" else []))
    refused(res, name, f"above the limit of {limit / 1024 ** 2:g} MB", "Fix:")


def test_duplicate_json_keys_are_refused_with_the_key_path(runner, tmp_path):
    loop = tmp_path / "dup.json"
    loop.write_text('{"A": [[0, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]], "K": [[1, -5]]}')
    refused(runner.invoke(main, ["certify", str(loop)]), "dup.json", "key 'K' is given twice", "Fix: keep only one")
    good = (CERTS / "linear" / "tabuada2007.closed-form.json").read_text()
    cert = tmp_path / "cert.json"
    cert.write_text(good.replace('"tau_star":', '"tau_star": 1.0, "tau_star":', 1))
    res = runner.invoke(main, ["verify", str(cert), str(CERTS / "linear" / "tabuada2007.loop.json")])
    refused(res, "cert.json", "key 'tau_star' is given twice")


@pytest.mark.parametrize("cmd", ["verify", "validate"])
@pytest.mark.parametrize("content,problem", [
    ("A = [[0, 1]]\n", "not valid JSON"),
    ("[1, 2]", "the top level is an array, not an object"),
    (json.dumps(LOOP), "this is a loop file (keys A, B, K), not a certificate"),
    ('{"format_version": "2.0", "witness": null}', "not a certificate"),
    (b"\x89PNG\r\n\x1a\n\xff\xfe", "is not UTF-8 text"),
    ('{"x": NaN}', "NaN is not a JSON number"),
])
def test_verify_and_validate_name_the_file_and_what_was_expected(runner, tmp_path, cmd, content, problem):
    path = tmp_path / "given.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    res = runner.invoke(main, [cmd, str(path), "search_and_rescue"])
    refused(res, "given.json", problem)
    if problem != "not a certificate":          # that message comes from load_certificate, with the kinds
        assert "expected a certificate" in res.output and "Fix:" in res.output


def test_sweep_messages_have_no_double_period(runner, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text(extra="[simulation]\nmax_step = -1.0\n"))
    res = runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o")])
    refused(res, "s.toml", "max_step", "interval. Fix:")
    assert ".. Fix" not in res.output and not (tmp_path / "o").exists()


# ---------------------------------------------------------------- 2. strict types in loop files
@pytest.mark.parametrize("entry,shown", [('"0"', "the str '0'"), ("true", "the bool True"),
                                         ("false", "the bool False")])
def test_loop_file_entries_must_be_numbers(runner, tmp_path, entry, shown):
    path = tmp_path / "loop.json"
    path.write_text('{"A": [[%s, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]]}' % entry)
    refused(runner.invoke(main, ["certify", str(path)]), "loop.json", f"'A[0][0]' is {shown}, not a number",
            "Fix: write numbers without quotes")
    toml = tmp_path / "loop.toml"
    toml.write_text('A = [[0, 1], [-2, 3]]\nB = [[0], [1]]\nK = [["1", -4]]\n')
    refused(runner.invoke(main, ["tau-bounds", str(toml)]), "loop.toml", "'K[0][0]' is the str '1'")


def test_loop_file_above_the_state_limit_is_refused_before_any_work(runner, tmp_path):
    n = MAX_FILE_DIM + 1
    path = tmp_path / "big.json"
    path.write_text(json.dumps({"A": [[0.0] * n] * n, "B": [[1.0]] * n, "K": [[0.0] * n]}))
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(path), "--out", str(out)])
    refused(res, "big.json", f"'A' has {n} rows, above the limit of {MAX_FILE_DIM}", "Fix:")
    assert not out.exists()


# ---------------------------------------------------------------- 3. seeds
@pytest.mark.parametrize("args", [["check-assumptions", "--seed", "-1"],
                                  ["verify", str(CERTS / "search_and_rescue" / "forced.json"), "--seed", "-1"],
                                  ["validate", str(CERTS / "search_and_rescue" / "forced.json"), "--seed", "-1"]])
def test_seeds_must_be_non_negative(runner, args):
    refused(runner.invoke(main, args), "--seed", "x>=0")


# ---------------------------------------------------------------- 4. physical sanity of simulate
@pytest.mark.parametrize("args,message", [
    (["--k-p", "-4"], "--k-p must be a positive finite gain"),
    (["--k-p", "0"], "--k-p must be a positive finite gain"),
    (["--set", "k_p=-4"], "k_p must be a positive finite gain"),
    (["--tau", "50"], "must be positive and at most the horizon (40 s)"),
    (["--tau-p", "inf", "--tau-c", "1"], "must be positive and at most the horizon"),
    (["--set", "tau_p=1e300"], "is out of range: a minimum inter-sample time must be in (0, 10000] s"),
    (["--set", "tau_c=0"], "is out of range"),
    (["--horizon", "1e12"], "--horizon must be in (0, 10000] s"),
    (["--horizon", "nan"], "--horizon must be in (0, 10000] s"),
    (["--set", "n_agents=1000000000"], "n_agents must be an integer in [2, 1000]"),
    (["--set", "n_survivors=100000"], "n_survivors must be an integer in [1, 1000]"),
    (["--set", "survivor_seed=-1"], "survivor_seed must be a non-negative integer"),
    (["--mission", "a"], "unknown mission 'a'"),
])
def test_simulate_refuses_unphysical_options(runner, tmp_path, args, message):
    out = tmp_path / "never"
    res = runner.invoke(main, ["simulate", *args, "--out", str(out), "--no-figures"])
    refused(res, message)
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,message", [
    (["--tol", "0"], "--tol must be in [1e-06"),
    (["--horizon", "1e12"], "--horizon must be in (0, 10000] s"),
    (["--tau-hi", "100"], "need 0 < --tau-lo < --tau-hi <= --horizon"),
    (["--mission", "unit_x1", "--mission", "unit_x1"], "given twice"),
    (["--mission", "UNIT_X1"], "unknown mission"),
])
def test_boundary_refuses_unbounded_or_unphysical_searches(runner, tmp_path, args, message):
    res = runner.invoke(main, ["boundary", "--model", "tabuada2007", *args, "--out", str(tmp_path / "o")])
    refused(res, message)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- 5. sweep specs
@pytest.mark.parametrize("kwargs,message", [
    ({"tau": "{ start = 0.1, stop = 1.0, num = 1000000000 }"}, f"must be an integer in [1, {MAX_RUNS}]"),
    ({"tau": "[0.3]", "extra": "[commanders]\nn = 1000000000\nseed = 0\n"}, f"above the limit of {MAX_RUNS}"),
    ({"missions": '["unit_x1", "unit_x1"]'}, "distinct names"),
    ({"missions": '["UNIT_X1"]'}, "unknown mission 'UNIT_X1'"),
    ({"horizon": 1e12}, "must be in (0, 10000] s"),
])
def test_sweep_specs_are_capped_before_work(runner, tmp_path, kwargs, message):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text(**kwargs))
    out = tmp_path / "o"
    refused(runner.invoke(main, ["sweep", str(spec), "--out", str(out), "--scheduler", "synchronous"]), "s.toml",
            message, "Fix:")
    assert not out.exists()


def test_huge_two_sampler_grid_is_refused_before_it_is_built(runner, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[model]\nname = "search_and_rescue"\n[sweep]\nmissions = ["A"]\nhorizon = 5.0\n'
                    "tau_plant = { start = 0.1, stop = 1.0, num = 100000 }\n"
                    "tau_commander = { start = 0.1, stop = 1.0, num = 100000 }\n")
    refused(runner.invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o")]),
            "1 missions x 100000 x 100000 tau values", f"above the limit of {MAX_RUNS}")
    assert not (tmp_path / "o").exists()


def test_failed_sweep_leaves_no_empty_part_folder(tmp_path, monkeypatch):
    spec = SweepSpec.from_toml(_write(tmp_path / "s.toml", spec_text()))

    def boom(*args):
        raise RuntimeError("a task failed")

    monkeypatch.setattr(_sweep, "simulate_chunk", boom)
    out = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError):
        run_sweep(spec, out, scheduler="synchronous")
    assert not (tmp_path / "new").exists()
    out.mkdir(parents=True)
    with pytest.raises(ValueError, match="scheduler must be"):
        run_sweep(spec, out, scheduler="gpu")           # refused after the part folder was made
    assert list(out.iterdir()) == []


def test_truncated_part_file_is_discarded_and_reported_on_resume(runner, tmp_path):
    spec = _write(tmp_path / "s.toml", spec_text(missions='["unit_x1", "unit_x2"]', tau="[0.3, 0.8]"))
    out = tmp_path / "o"
    args = ["sweep", str(spec), "--out", str(out), "--scheduler", "synchronous", "--no-progress", "--json"]
    first = runner.invoke(main, args)
    assert first.exit_code == 0, first.output
    table = (out / "runs.parquet").read_bytes()
    part = sorted(out.glob("parts-*/*.parquet"))[1]
    part.write_bytes(part.read_bytes()[:40])                  # a killed writer's leftover
    again = runner.invoke(main, args)
    assert again.exit_code == 0, again.output
    assert "discarded 1 unreadable part file(s)" in again.stderr and part.name in again.stderr
    assert json.loads((out / "spec.json").read_text())["parts_discarded"] == [part.name]
    assert json.loads(again.stdout) == json.loads(first.stdout)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), pd.read_parquet(io.BytesIO(table)))


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ---------------------------------------------------------------- 6. outputs all or nothing
SIM = ["simulate", "--horizon", "2", "--tau", "1", "--no-figures"]


@pytest.mark.parametrize("cmd", [SIM, ["paper"], ["boundary", "--model", "tabuada2007"]])
def test_out_under_a_file_is_refused_before_work(runner, tmp_path, cmd):
    blocker = _write(tmp_path / "some_file", "keep me")
    res = runner.invoke(main, [*cmd, "--out", str(blocker / "sub")])
    refused(res, "some_file is a file, not a folder", "Fix:")
    assert snapshot(tmp_path) == {"some_file": b"keep me"}


def test_simulate_failure_leaves_the_old_outputs_intact(runner, tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert runner.invoke(main, [*SIM, "--out", str(out)]).exit_code == 0
    old = snapshot(out)
    assert set(old) == {"arc.npz", "summary.json"}
    import hai_analysis.reporting as reporting
    from hai_analysis.reporting import _run_summary

    def read_only(path, text):
        raise PermissionError(13, "Permission denied", str(path))

    for mod in (reporting, _run_summary):                                   # summary.json cannot be written
        monkeypatch.setattr(mod, "atomic_write_text", read_only)
    res = runner.invoke(main, [*SIM, "--horizon", "3", "--out", str(out)])
    refused(res, "cannot write the outputs", "Permission denied", "nothing was written")
    assert snapshot(out) == old                                           # no new arc beside the old summary
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]          # no temporary folder left
    monkeypatch.undo()
    (out / "summary.json").unlink()
    (out / "summary.json").mkdir()                                        # a target that cannot be replaced
    res = runner.invoke(main, [*SIM, "--out", str(out)])
    refused(res, "summary.json is a folder", "Fix:")
    assert (out / "arc.npz").read_bytes() == old["arc.npz"]


def test_simulate_replaces_its_outputs_together_and_keeps_other_files(runner, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    _write(out / "notes.txt", "mine")
    assert runner.invoke(main, [*SIM, "--out", str(out)]).exit_code == 0
    first = snapshot(out)
    res = runner.invoke(main, [*SIM, "--horizon", "3", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    now = snapshot(out)
    assert set(now) == {"notes.txt", "arc.npz", "summary.json"} and now["notes.txt"] == b"mine"
    assert now["arc.npz"] != first["arc.npz"] and json.loads(now["summary.json"]) == json.loads(res.stdout)
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_staged_folder_publishes_a_new_folder_whole(tmp_path):
    out = tmp_path / "a" / "b"
    with _atomic.staged_folder(out) as stage:
        _write(stage / "x.txt", "1")
        assert not out.exists()
    assert snapshot(out) == {"x.txt": b"1"} and out.stat().st_mode & 0o777 == _atomic.FOLDER_MODE
    with pytest.raises(RuntimeError), _atomic.staged_folder(tmp_path / "c" / "d") as stage:
        _write(stage / "x.txt", "1")
        raise RuntimeError("failed half-way")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


# ---------------------------------------------------------------- 7. certify --out and --force
def test_certify_does_not_overwrite_a_certificate_without_force(runner, tmp_path):
    loop = _write(tmp_path / "loop.json", json.dumps(LOOP))
    out = _write(tmp_path / "cert.json", "an old certificate")
    res = runner.invoke(main, ["certify", str(loop), "--method", "closed-form", "--out", str(out)])
    refused(res, "cert.json exists", "pass --force")
    assert out.read_text() == "an old certificate"
    res = runner.invoke(main, ["certify", str(loop), "--method", "closed-form", "--out", str(out), "--force"])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["method"] == "closed-form"
