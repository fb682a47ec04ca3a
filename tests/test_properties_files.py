"""Property-based tests (hypothesis) of the one input layer on random malformed files (issue 10).

Every reader -- loop files (JSON and TOML, :meth:`LinearLoop.from_file`), sweep specs
(:meth:`SweepSpec.from_toml`) and model files (:func:`load_model`) -- given random bytes, a truncated valid
file, a valid file with random text spliced in, or a valid file whose data was edited (a key deleted, a value
replaced by a string, a boolean, a nested structure, a deep nesting, a huge number, or a key added): either
succeeds or raises a :class:`~hai_analysis._errors.HaiError` whose message names the file, never another
exception.  A few go through the CLI (click's CliRunner on ``hai_analysis.cli.main``): the exit code is 0, 1
or 2, never 3 (an internal error) or an unhandled exception.
"""

from __future__ import annotations

import copy
import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from hai_analysis._errors import HaiError
from hai_analysis.certify import LinearLoop
from hai_analysis.cli import main
from hai_analysis.modelfile import load_model
from hai_analysis.validate import SweepSpec

ROOT = Path(__file__).resolve().parent.parent
LOOP = {"name": "tabuada", "A": [[0.0, 1.0], [-2.0, 3.0]], "B": [[0.0], [1.0]], "K": [[1.0, -4.0]],
        "C": [[1.0, 0.0], [0.0, 1.0]]}
SPEC = {"model": {"name": "tabuada2007", "settings": {"sigma": 0.0}},
        "sweep": {"missions": ["unit_x1"], "tau": {"start": 0.1, "stop": 0.3, "num": 2}, "horizon": 2.0,
                  "chunk_size": 2},
        "commanders": {"n": 1, "seed": 0}, "simulation": {"max_step": 0.01}}
MODEL_FILE = ROOT / "examples" / "models" / "tabuada2007.toml"
MODEL = tomllib.loads(MODEL_FILE.read_text())
CLOSED_FORM_CERT = ROOT / "certificates" / "linear" / "tabuada2007.closed-form.json"
LOOP_FILE = ROOT / "certificates" / "linear" / "tabuada2007.loop.json"

#: ``HAI_PROP_EXAMPLES=2000`` runs a long random search instead of the quick derandomised one.
_HUNT = int(os.environ.get("HAI_PROP_EXAMPLES", 0))
_FILES = settings(max_examples=_HUNT or 150, deadline=None, derandomize=not _HUNT,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
_CLI = settings(max_examples=_HUNT // 10 or 15, deadline=None, derandomize=not _HUNT,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------ writing data as JSON or TOML
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(data: dict) -> str:
    """TOML text of ``data``: scalars and arrays as ``key = value``, sub-tables as ``[table]`` sections."""
    lines = [(k, v) for k, v in data.items() if not isinstance(v, dict)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, dict)]
    out = [f"{json.dumps(k, ensure_ascii=False)} = {_toml_value(v)}" for k, v in lines]
    for k, v in tables:
        out.append(f"[{json.dumps(k, ensure_ascii=False)}]")
        out += [f"{json.dumps(kk, ensure_ascii=False)} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(out) + "\n"


def _drop_none(v):
    """TOML has no null: a None becomes an empty string."""
    if v is None:
        return ""
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_drop_none(x) for x in v]
    return v


# ------------------------------------------------------------------ random malformed data
leaf = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=False, allow_infinity=False),
                 st.text(max_size=6))
nested = st.recursive(leaf, lambda inner: st.one_of(st.lists(inner, max_size=3),
                      st.dictionaries(st.text(max_size=4), inner, max_size=3)), max_leaves=6)
deep = st.integers(1, 80).map(lambda d: json.loads("[" * d + "1" + "]" * d))
replacements = st.one_of(st.text(max_size=10), st.booleans(), nested, deep,
                         st.sampled_from([1e308, -1e308, 2 ** 63 - 1, 10 ** 30, 0, -1, 1e-320, "0", "1.5", [], {},
                                          [[]], [["1", "2"]], [[True, False]]]))


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _edit(data, path, op, new):
    data = copy.deepcopy(data)
    *head, last = path
    node = data
    for k in head:
        node = node[k]
    if op == "delete":
        del node[last]
    elif op == "insert" and isinstance(node, dict):
        node[f"{last}x"] = new
    else:
        node[last] = new
    return data


@st.composite
def edited(draw, base: dict):
    data = base
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(list(_paths(data))[1:] or [()]))
        if path == ():
            break
        data = _edit(data, path, draw(st.sampled_from(["delete", "replace", "replace", "insert"])),
                     draw(replacements))
    return data


@st.composite
def malformed(draw, base: dict, fmt: str):
    """Bytes of a malformed (or still valid) file derived from ``base``, written as ``fmt`` (json or toml)."""
    def dump(d):
        return (json.dumps(d) if fmt == "json" else to_toml(_drop_none(d))).encode()

    how = draw(st.sampled_from(["bytes", "truncated", "spliced", "edited", "edited", "edited"]))
    event(how)
    if how == "bytes":
        return draw(st.binary(max_size=200))
    valid = dump(base)
    if how == "truncated":
        return valid[:draw(st.integers(0, len(valid) - 1))]
    if how == "spliced":
        at = draw(st.integers(0, len(valid)))
        return valid[:at] + draw(st.one_of(st.binary(max_size=12), st.text(max_size=12).map(str.encode))) + valid[at:]
    return dump(draw(edited(base)))


def _event(text: str) -> None:
    try:
        event(text)
    except InvalidArgument:          # outside a hypothesis test
        pass


def _clean_or_ok(read, path: Path):
    """``read(path)`` succeeds or raises a HaiError naming the file; anything else fails the test."""
    try:
        out = read(path)
    except HaiError as exc:
        _event(f"refused: {type(exc).__name__}")
        assert str(path) in str(exc), str(exc)
        return None
    _event("read")
    return out


# ------------------------------------------------------------------ loop files
def test_the_bases_are_valid(tmp_path):
    for fmt in ("json", "toml"):
        p = tmp_path / f"loop.{fmt}"
        p.write_text(json.dumps(LOOP) if fmt == "json" else to_toml(LOOP))
        assert LinearLoop.from_file(p).to_dict() == LinearLoop.from_dict(LOOP).to_dict()
    p = tmp_path / "spec.toml"
    p.write_text(to_toml(SPEC))
    assert SweepSpec.from_toml(p).n_runs == 2
    p = tmp_path / "model.toml"
    p.write_text(to_toml(MODEL))
    assert load_model(p).loop.fingerprint() == load_model(MODEL_FILE).loop.fingerprint()


@pytest.mark.parametrize("key", ["A", "B", "K"])
def test_loop_file_null_matrix(tmp_path, key):
    path = tmp_path / "loop.json"
    path.write_text(json.dumps({**LOOP, key: None}))
    with pytest.raises(HaiError):
        LinearLoop.from_file(path)


def test_cli_certify_loop_file_null_matrix(tmp_path):
    path = tmp_path / "loop.json"
    path.write_text(json.dumps({**LOOP, "A": None}))
    res = CliRunner().invoke(main, ["certify", str(path), "--method", "closed-form"])
    _exit_ok(res)


@_FILES
@given(fmt=st.sampled_from(["json", "toml"]), data=st.data())
def test_loop_file(tmp_path_factory, fmt, data):
    raw = data.draw(malformed(LOOP, fmt))
    path = tmp_path_factory.mktemp("loop") / f"loop.{fmt}"
    path.write_bytes(raw)
    loop = _clean_or_ok(LinearLoop.from_file, path)
    if loop is not None:
        assert loop.A.shape[0] == loop.B.shape[0]
        assert all(np.all(np.isfinite(m)) for m in (loop.A, loop.B, loop.K, loop.C))


# ------------------------------------------------------------------ sweep specs
@_FILES
@given(data=st.data())
def test_sweep_spec(tmp_path_factory, data):
    raw = data.draw(malformed(SPEC, "toml"))
    path = tmp_path_factory.mktemp("spec") / "spec.toml"
    path.write_bytes(raw)
    spec = _clean_or_ok(SweepSpec.from_toml, path)
    if spec is not None:
        assert 1 <= spec.n_runs <= 10 ** 6 and 0 < spec.horizon <= 1e4


@pytest.mark.parametrize("edit", [("model", "settings", False), ("simulation", None, 1)])
def test_sweep_spec_settings_not_a_table(tmp_path, edit):
    top, key, value = edit
    data = copy.deepcopy(SPEC)
    if key is None:
        data[top] = value
    else:
        data[top][key] = value
    path = tmp_path / "spec.toml"
    path.write_text(to_toml(data))
    with pytest.raises(HaiError):
        SweepSpec.from_toml(path)


def test_cli_sweep_settings_not_a_table(tmp_path):
    data = copy.deepcopy(SPEC)
    data["model"]["settings"] = False
    path = tmp_path / "spec.toml"
    path.write_text(to_toml(data))
    res = CliRunner().invoke(main, ["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    _exit_ok(res)


# ------------------------------------------------------------------ model files
@settings(max_examples=_HUNT or 100, deadline=None, derandomize=not _HUNT,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_model_file(tmp_path_factory, data):
    raw = data.draw(malformed(MODEL, "toml"))
    path = tmp_path_factory.mktemp("model") / "model.toml"
    path.write_bytes(raw)
    _clean_or_ok(load_model, path)


def _deep_model_text(depth: int) -> str:
    text = MODEL_FILE.read_text()
    assert "\n[constants]\n" in text
    return text.replace("\n[constants]\n", "\n[constants]\nZ = " + "[" * depth + "1" + "]" * depth + "\n", 1)



@pytest.mark.parametrize("depth", [
    40,
    1000,
    100_000,
])
def test_deeply_nested_model_file(tmp_path, depth):
    """A model file nested deeper than the input layer's limit (the loop-file case is in test_cli_input)."""
    path = tmp_path / "model.toml"
    path.write_text(_deep_model_text(depth))
    with pytest.raises(HaiError) as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_cli_models_check_with_a_deeply_nested_model_file(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(_deep_model_text(100_000))
    res = CliRunner().invoke(main, ["models", "check", str(path)])
    _exit_ok(res)


# ------------------------------------------------------------------ the CLI
def _exit_ok(res):
    assert res.exit_code in (0, 1, 2), (res.exit_code, res.output)
    assert "Traceback" not in res.output and "internal error" not in res.output, res.output


@_CLI
@given(fmt=st.sampled_from(["json", "toml"]), data=st.data())
def test_cli_verify_with_a_malformed_loop_file(tmp_path_factory, fmt, data):
    path = tmp_path_factory.mktemp("cli") / f"loop.{fmt}"
    path.write_bytes(data.draw(malformed(LOOP, fmt)))
    res = CliRunner().invoke(main, ["verify", str(CLOSED_FORM_CERT), str(path)])
    event(f"exit {res.exit_code}")
    _exit_ok(res)


@_CLI
@given(data=st.data())
def test_cli_verify_with_a_malformed_certificate(tmp_path_factory, data):
    base = json.loads(CLOSED_FORM_CERT.read_text())
    path = tmp_path_factory.mktemp("cli") / "cert.json"
    path.write_bytes(data.draw(malformed(base, "json")))
    res = CliRunner().invoke(main, ["verify", str(path), str(LOOP_FILE)])
    event(f"exit {res.exit_code}")
    if res.exit_code == 3 and _OVERFLOW in res.output:      # pinned by test_cli_verify_huge_lyapunov_entry
        event("known bug: overflow in the exact pivot message")
        return
    _exit_ok(res)


_OVERFLOW = "integer division result too large for a float"

def test_cli_verify_huge_lyapunov_entry(tmp_path):
    data = json.loads(CLOSED_FORM_CERT.read_text())
    data["lyapunov"]["P"][1][1] = 1e308
    path = tmp_path / "cert.json"
    path.write_text(json.dumps(data))
    res = CliRunner().invoke(main, ["verify", str(path), str(LOOP_FILE)])
    _exit_ok(res)


@_CLI
@given(data=st.data())
def test_cli_models_check_with_a_malformed_model_file(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("cli") / "model.toml"
    path.write_bytes(data.draw(malformed(MODEL, "toml")))
    res = CliRunner().invoke(main, ["models", "check", str(path)])
    event(f"exit {res.exit_code}")
    _exit_ok(res)


@_CLI
@given(raw=st.one_of(st.binary(max_size=200), st.integers(1, 120).map(lambda d: ("x = " + "[" * d + "]" * d)
                                                                        .encode())))
def test_cli_sweep_with_a_malformed_spec(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("cli")
    path = folder / "spec.toml"
    path.write_bytes(raw)
    res = CliRunner().invoke(main, ["sweep", str(path), "--out", str(folder / "out"), "--quiet"])
    assert res.exit_code == 2, res.output
    _exit_ok(res)
    assert not (folder / "out").exists() or not any((folder / "out").iterdir())
