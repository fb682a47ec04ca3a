"""Model files (issue 11): the shipped example files build the same closed loops as the Python models.

For `examples/models/linear_hai.toml` (vs `linear_hai_loop()`) and `examples/models/search_and_rescue.toml`
(vs `search_and_rescue()` with its default configuration): the same state, parameter and output
ordering; every compiled function of ``loop.functions`` equal to 1e-12 at 50 seeded random points
``(t, z, p)``; the same fingerprint (the very same CasADi graphs); the same initial state of every
mission; and the same simulated arcs.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from hai_analysis.library import (SearchRescueConfig, linear_hai_initial_state, linear_hai_loop,
                                  mission_initial_state, search_and_rescue)
from hai_analysis.loop import ClosedLoop
from hai_analysis.modelfile import ModelFile, check_model, load_model, loads_model
from hai_analysis.simulate import simulate

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"
FUNCTIONS = ("flow", "G1", "G2", "V_p", "W_p", "V_c", "W_u", "Ya", "Ys", "Yc", "e_m", "e_u", "E_a", "E_c",
             "outputs")
CASES = {
    "linear_hai": (linear_hai_loop, linear_hai_initial_state, "cold_start"),
    "search_and_rescue": (search_and_rescue, mission_initial_state, "A"),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def pair(request):
    build, initial, mission = CASES[request.param]
    return request.param, load_model(MODELS / f"{request.param}.toml"), build(), initial, mission


def test_loads_as_a_model_file(pair):
    name, mf, _py, _initial, _mission = pair
    assert isinstance(mf, ModelFile) and isinstance(mf.loop, ClosedLoop)
    assert mf.loop.name == name and mf.path.endswith(f"{name}.toml")
    assert mf.source == (MODELS / f"{name}.toml").read_text()
    with pytest.raises(dataclasses.FrozenInstanceError):
        mf.loop = None


def test_same_orderings(pair):
    _name, mf, py, _initial, _mission = pair
    a = mf.loop
    assert a.state_names == py.state_names
    assert a.params.names == py.params.names
    assert np.array_equal(a.params.defaults, py.params.defaults)
    assert a.hybrid.output_names == py.hybrid.output_names
    assert dict(a.slices) == dict(py.slices)
    assert [(s.name, s.tau, s.timer) for s in a.samplers] == [(s.name, s.tau, s.timer) for s in py.samplers]
    assert a.trust.kappa_names == py.trust.kappa_names
    assert a.status.protocol.error == py.status.protocol.error
    assert a.status.protocol.memory_names == py.status.protocol.memory_names


def test_every_compiled_function_agrees_at_random_points(pair):
    _name, mf, py, _initial, _mission = pair
    a = mf.loop
    assert set(a.functions) == set(py.functions)
    rng = np.random.default_rng(20240611)
    defaults = py.params.defaults
    for _ in range(50):
        t = rng.uniform(0.0, 40.0)
        z = rng.normal(0.0, 3.0, py.n_z)
        p = defaults * rng.uniform(0.5, 1.5, defaults.size)
        for k in FUNCTIONS:
            got = np.asarray(a.functions[k](t, z, p)).ravel()
            want = np.asarray(py.functions[k](t, z, p)).ravel()
            assert got.shape == want.shape, k
            assert np.all(np.abs(got - want) <= 1e-12 * np.maximum(1.0, np.abs(want))), k


def _folding_matches_numpy() -> bool:
    """The Python example computes its formation directions with numpy; the file with CasADi's constant folding.

    Their graphs (and so fingerprints) are bitwise the same exactly when the two cos/sin agree in the last
    bit on these angles, which they do on every platform tried (glibc); this guards the assertion below.
    """
    n = SearchRescueConfig().n_agents
    theta = 2.0 * np.pi * np.arange(n) / n
    folded = [ca.SX(2.0) * ca.SX(math.pi) * ca.SX(float(i)) / ca.SX(float(n)) for i in range(n)]
    return all(float(ca.cos(f)) == c and float(ca.sin(f)) == s
               for f, c, s in zip(folded, np.cos(theta), np.sin(theta)))


def test_same_fingerprint(pair):
    name, mf, py, _initial, _mission = pair
    if name == "search_and_rescue" and not _folding_matches_numpy():
        pytest.skip("numpy's and the C library's cos/sin differ in the last bit here; the functions still agree")
    assert mf.loop.fingerprint() == py.fingerprint()
    assert mf.loop.fingerprint({"tau_p": 0.1} if name == "search_and_rescue" else {"h_status": 0.2}) == \
        py.fingerprint({"tau_p": 0.1} if name == "search_and_rescue" else {"h_status": 0.2})
    for k in py.functions:
        assert mf.loop.functions[k].serialize() == py.functions[k].serialize(), k


def test_missions_give_the_python_initial_states(pair):
    _name, mf, py, initial, _mission = pair
    assert list(mf.missions)
    for m in mf.missions:
        assert np.array_equal(mf.initial_state(m), initial(py, m)), m
        overrides = {py.params.names[0]: 2.0 * py.params.defaults[0]}
        assert np.allclose(mf.initial_state(m, overrides), initial(py, m, overrides), rtol=0, atol=1e-15)


def test_simulated_mission_agrees(pair):
    name, mf, py, initial, mission = pair
    params = {"tau_p": 0.1, "tau_c": 0.1} if name == "search_and_rescue" else None
    a = simulate(mf.loop.hybrid, mf.initial_state(mission), (0.0, 3.0), params=params)
    b = simulate(py.hybrid, initial(py, mission), (0.0, 3.0), params=params)
    assert a.termination == b.termination
    assert a.x.shape == b.x.shape and np.allclose(a.t, b.t, rtol=0, atol=1e-9)
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-9) and np.allclose(a.y, b.y, rtol=0, atol=1e-9)
    for s in ("plant", "commander"):
        assert a.sample_count(s) == b.sample_count(s)
    assert a.sample_count("plant") > 0


def test_check_model_reports(pair):
    name, mf, py, _initial, _mission = pair
    report = check_model(MODELS / f"{name}.toml")
    assert f"model {name}:" in report and f"fingerprint: {mf.loop.fingerprint()}" in report
    for s in py.samplers:
        assert f"tau parameter {s.tau}" in report
    assert "warning" not in report and report.endswith("the loop assembles.")


def test_linear_hints_are_the_equilibrium():
    mf = load_model(MODELS / "linear_hai.toml")
    assert mf.hints["region_radius"] == 0.1
    z = mf.guess()
    rows = [i for i, n in enumerate(mf.loop.state_names) if not n.startswith("eta")]
    assert np.linalg.norm(mf.loop.evaluate("flow", 0.0, z)[rows]) < 1e-12
    assert "flow residual at the certification guess (t = 0): 0" in check_model(MODELS / "linear_hai.toml")


def test_model_name_checked_at_load_and_at_assembly():
    text = (MODELS / "linear_hai.toml").read_text()
    for bad in ("my-model", "class", "3d", "naïve"):
        with pytest.raises(Exception, match="Python identifier"):
            loads_model(text.replace('name = "linear_hai"', f'name = "{bad}"', 1))
    renamed = loads_model(text.replace('name = "linear_hai"', 'name = "my_model"', 1))
    assert renamed.loop.name == "my_model" and renamed.loop.hybrid.name == "my_model"


def test_a_small_one_sampler_file_with_every_protocol_kind():
    """A direct commander interface, a FOH status interface, vector parameters and a matrix product."""
    text = """
[model]
name = "tiny"
[parameters]
A = [[-1.0, 0.5], [0.0, -2.0]]
b = [0.0, 1.0]
k = 0.5
h = 0.05
[blocks.dynamics]
X = { dim = 2, components = ["p", "q"] }
f_a = "A @ X + b * R[0]"
h_a = "[p, q]"
E_a = "[sin(t)]"
[blocks.status]
protocol = "foh"
h_s = "S"
[blocks.performance]
P = { dim = 1 }
f_p = "Ys[0] - P"
[blocks.trust]
T = { dim = 1 }
f_c = "k * (P - T)"
h_c = "T"
kappa = ["k"]
[blocks.commander]
protocol = "direct"
[triggers.plant]
tau = "h"
V = "sumsqr(X)"
W = "10 * sumsqr(e_m)"
[missions.start]
X0 = [1.0, -1.0]
P0 = 0
T0 = 0.5
"""
    mf = loads_model(text, "tiny.toml")
    loop = mf.loop
    assert loop.params.names == ("A_0_0", "A_0_1", "A_1_0", "A_1_1", "b_0", "b_1", "k", "h")
    assert len(loop.samplers) == 1 and loop.commander.protocol.is_direct
    assert loop.status.protocol.name == "FOH" and loop.trust.kappa_names == ("k",)
    z0 = mf.initial_state("start")
    dz = loop.evaluate("flow", 0.0, z0)
    assert np.allclose(dz[:2], [-1.0 - 0.5, 2.0 + 0.5])      # A X + b T, R = Yc = T = 0.5
    arc = simulate(loop.hybrid, z0, (0.0, 1.0))
    assert arc.termination.name == "END_OF_HORIZON" and arc.sample_count("plant") > 0
