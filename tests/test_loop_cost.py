"""Limits from resources, not a size cap (issue 22): a loop file of any size up to the reading limit is
read, its certification's cost is estimated from its size before any solve, and the CLI refuses it (exit 2,
the estimate named, nothing written) only when the estimated peak memory exceeds ``--max-memory``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from hai_analysis import certify as certify_pkg
from hai_analysis.certify import available_memory, estimate_linear_cost, parse_memory, random_loop
from hai_analysis.certify.linear._loop import MAX_FILE_DIM
from hai_analysis.certify.linear._resources import MEASURED, BASE_MB
from hai_analysis.cli import main


def loop_file(tmp_path, n: int):
    loop = random_loop(np.random.default_rng(0), n, max(1, n // 4), name=f"lqr-{n}")
    path = tmp_path / f"lqr-{n}.loop.json"
    path.write_text(json.dumps(loop.to_dict()))
    return path


@pytest.mark.parametrize("text, expected", [("8G", 8 * 2 ** 30), ("512mb", 512 * 2 ** 20), ("1000", 1000),
                                            ("1e9", 10 ** 9), ("1.5 GB", int(1.5 * 2 ** 30)), ("2T", 2 * 2 ** 40)])
def test_memory_sizes_are_parsed_in_binary_units(text, expected):
    assert parse_memory(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "-1G", "0", "8Q", "nan", "inf"])
def test_a_memory_size_that_is_not_one_is_refused_by_name(text):
    with pytest.raises(ValueError, match="not understood.*e.g. 8G"):
        parse_memory(text)


@pytest.mark.parametrize("method", sorted(MEASURED))
def test_the_estimate_grows_with_the_loop_and_reproduces_its_measurements(method):
    sizes = [5, 10, 20, 40, 80, 160]
    mem = [estimate_linear_cost(n, method).memory_bytes for n in sizes]
    cpu = [estimate_linear_cost(n, method).cpu_seconds for n in sizes]
    assert all(np.diff(mem) > 0) and all(np.diff(cpu) > 0)
    for n, mb, cpu_s in MEASURED[method]:          # a fit, not an interpolation: within a factor 2
        est = estimate_linear_cost(n, method)
        assert 0.5 <= est.memory_bytes / 2 ** 20 / mb <= 2.0, (n, est.memory_bytes / 2 ** 20, mb)
        assert 0.5 <= est.cpu_seconds / cpu_s <= 2.0, (n, est.cpu_seconds, cpu_s)
    assert estimate_linear_cost(1, method).memory_bytes >= BASE_MB * 2 ** 20


def test_the_estimate_refuses_what_it_has_no_model_for():
    with pytest.raises(ValueError, match="no cost model for method 'tight'"):
        estimate_linear_cost(10, "tight")
    with pytest.raises(ValueError, match="at least 1"):
        estimate_linear_cost(0, "lifted")


def test_available_memory_is_a_positive_size():
    assert available_memory() > 2 ** 20


def test_a_loop_file_above_the_old_cap_of_15_states_is_certified_from_the_cli(tmp_path):
    path = loop_file(tmp_path, 16)
    out = tmp_path / "cert.json"
    res = CliRunner().invoke(main, ["certify", str(path), "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["method"] == "lifted" and data["status"] == "certified"
    assert 0.99 <= data["tau_star"] / data["tau_periodic_exact"] <= 1.0
    res = CliRunner().invoke(main, ["verify", str(out), str(path)])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("command", ["certify", "tau-bounds"])
def test_a_loop_whose_estimate_exceeds_max_memory_is_refused_before_any_solve(tmp_path, monkeypatch, command):
    def no_solve(*args, **kwargs):
        raise AssertionError("a solve started although the estimate exceeds --max-memory")

    monkeypatch.setattr(certify_pkg, "certify_linear", no_solve)
    path = loop_file(tmp_path, 100)
    out = tmp_path / "cert.json"
    args = [command, str(path), "--max-memory", "1G"] + (["--out", str(out)] if command == "certify" else [])
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    est = estimate_linear_cost(100, "lifted")
    for words in ("lqr-100", "lifted method", "--max-memory 1 GB", "estimate for the lifted method at 100 states",
                  "Fix:"):
        assert words in res.output, (words, res.output)
    assert est.memory_bytes > 2 ** 30
    assert "Traceback" not in res.output and not out.exists()


def test_a_bad_max_memory_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(main, ["certify", str(loop_file(tmp_path, 3)), "--max-memory", "lots"])
    assert res.exit_code == 2 and "--max-memory" in res.output and "e.g. 8G" in res.output, res.output


def test_the_reading_limit_is_far_above_what_the_estimate_decides():
    assert MAX_FILE_DIM >= 100
    assert estimate_linear_cost(MAX_FILE_DIM, "lifted").memory_bytes > estimate_linear_cost(60, "lifted").memory_bytes
