"""The two constructions of the swarm's detection and cohesion outputs agree (issue 9, "Models scale").

``SearchRescueConfig.assembly`` selects how :func:`search_and_rescue` builds ``Ya``: ``"pairwise"`` (the
original graph, Python loops over agent pairs), ``"vectorised"`` (matrix form, :mod:`._swarm_terms`) or
``"auto"`` (pairwise up to ``PAIRWISE_MAX_AGENTS`` agents).  Checked here:

* at n_a = 2, 3, 7, 20 both loops give the same flow, outputs and their Jacobians in ``z`` at seeded
  random states, to ``rtol = 1e-12`` (elementwise, with an absolute floor of 1e-12 times the largest
  entry of the array, for entries that cancel to rounding level);
* no NaN in those Jacobians at generic states (no two agents, or an agent and a survivor, coincide): the
  vectorised cohesion never takes the norm of the exact-zero diagonal ``X_i - X_i``.  Where two agents
  do coincide -- every mission's initial state puts all agents at one point -- the cohesion is not
  differentiable (``σ'(0) != 0``, docs/model.md); both builds then give NaN in exactly the same entries
  (the cohesion rows), and none in the flow's Jacobian;
* ``"auto"`` gives the default (paper-sized) model the fingerprint of ``"pairwise"``; above
  ``PAIRWISE_MAX_AGENTS`` that of ``"vectorised"``;
* an unknown ``assembly`` is a :class:`ParameterError` naming the valid values;
* a short mission of the vectorised loop samples at the same instants as the pairwise loop (1e-9 s).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hai_analysis import ParameterError
from hai_analysis.library import SearchRescueConfig, mission_initial_state, resolve_model, search_and_rescue
from hai_analysis.library._search_rescue_problem import _record, config_from_record
from hai_analysis.library._swarm_terms import (ASSEMBLIES, PAIRWISE_MAX_AGENTS, pairwise_terms, resolve_assembly,
                                               swarm_outputs, vectorised_terms)
from hai_analysis.simulate import Simulator

RTOL = 1e-12
SIZES = (2, 3, 7, 20)
N_STATES = 5


def _loops(n_agents: int, n_survivors: int = 3):
    return tuple(search_and_rescue(SearchRescueConfig(n_agents=n_agents, n_survivors=n_survivors, assembly=a))
                 for a in ("pairwise", "vectorised"))


def _jacobians(loop, names=("flow", "outputs")):
    """``{name: Function (t, z, p) -> [value, d value / d z]}``."""
    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", loop.n_z), ca.SX.sym("p", len(loop.params))
    out = {}
    for name in names:
        e = loop.functions[name](t, z, p)
        out[name] = ca.Function(f"j_{name}", [t, z, p], [e, ca.jacobian(e, z)])
    return out


def _random_states(loop, rng, n: int) -> list[np.ndarray]:
    """Generic states: agents spread over the search area, every other component a plausible value."""
    states = []
    for _ in range(n):
        z = rng.uniform(0.0, 1.0, loop.n_z)
        sx = loop.slices["X"]
        z[sx] = rng.uniform(-7.0, 7.0, sx.stop - sx.start)
        z[loop.slices["R"]] = rng.uniform(0.5, 2.0)
        states.append(z)
    return states


def _close(a, b) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale)


@pytest.mark.parametrize("n_agents", SIZES)
def test_both_constructions_agree_on_flow_outputs_and_jacobians(n_agents):
    pairwise, vectorised = _loops(n_agents)
    assert pairwise.state_names == vectorised.state_names and pairwise.params.names == vectorised.params.names
    jp, jv = _jacobians(pairwise), _jacobians(vectorised)
    p = pairwise.params.values({})
    rng = np.random.default_rng(100 + n_agents)
    for z in _random_states(pairwise, rng, N_STATES):
        t = float(rng.uniform(0.0, 40.0))
        for name in jp:
            (vp, Jp), (vv, Jv) = jp[name](t, z, p), jv[name](t, z, p)
            Jp, Jv = np.asarray(Jp), np.asarray(Jv)
            assert not np.isnan(Jp).any() and not np.isnan(Jv).any(), (name, "NaN at a generic state")
            _close(vv, vp)
            _close(Jv, Jp)


@pytest.mark.parametrize("n_agents", SIZES)
@pytest.mark.parametrize("n_survivors", (1, 4))
def test_terms_agree_directly(n_agents, n_survivors):
    """The terms themselves (value and gradient in the positions), without the loop around them."""
    X, k, r = ca.SX.sym("X", 2 * n_agents), ca.SX.sym("k"), ca.SX.sym("r")
    pos = ca.reshape(X, 2, n_agents).T

    def sigma(d):
        return 0.5 * (1.0 - ca.tanh(k * (d - r)))

    rng = np.random.default_rng(n_agents * 10 + n_survivors)
    survivors = rng.uniform(-5.0, 5.0, (n_survivors, 2))
    d_p, c_p = pairwise_terms(pos, survivors, sigma)
    d_v, c_v = vectorised_terms(pos, survivors, sigma)
    assert d_v.shape == (n_survivors, 1) and c_v.shape == (1, 1)
    funs = [ca.Function("f", [X, k, r], [e, ca.jacobian(e, X)])
            for e in (ca.vertcat(*d_p, c_p), ca.vertcat(d_v, c_v))]
    for _ in range(N_STATES):
        x = rng.uniform(-6.0, 6.0, 2 * n_agents)
        (vp, Jp), (vv, Jv) = (f(x, 3.0, 1.0) for f in funs)
        assert np.isfinite(np.asarray(Jv)).all()
        _close(vv, vp)
        _close(Jv, Jp)


def test_cohesion_formula_value():
    """``cohesion = Σ_j (-1 + σ(0) + Σ_{i≠j} σ(|X_i - X_j|)) / (n_a (n_a - 1))`` evaluated by numpy."""
    def sigma(d):
        return 0.5 * (1.0 - np.tanh(3.0 * (d - 1.0)))

    rng = np.random.default_rng(7)
    pts = rng.uniform(-2.0, 2.0, (6, 2))
    dist = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    off = ~np.eye(6, dtype=bool)
    expected = sum(-1.0 + sigma(0.0) + sigma(dist[:, j][off[:, j]]).sum() for j in range(6)) / 30.0
    X = ca.SX.sym("X", 12)
    for assembly in ("pairwise", "vectorised"):
        f = ca.Function("Ya", [X], [swarm_outputs(ca.reshape(X, 2, 6).T, [[0.0, 0.0]], lambda d: 0.5 * (
            1.0 - ca.tanh(3.0 * (d - 1.0))), assembly)])
        assert float(f(pts.ravel())[-1]) == pytest.approx(expected, rel=RTOL)


@pytest.mark.parametrize("mission", ("A", "C"))
def test_coinciding_agents_give_the_same_nan_pattern_and_a_finite_flow_jacobian(mission):
    pairwise, vectorised = _loops(7)
    p = pairwise.params.values({})
    z0 = mission_initial_state(pairwise, mission)
    assert np.array_equal(z0, mission_initial_state(vectorised, mission))
    jp, jv = _jacobians(pairwise), _jacobians(vectorised)
    for name in jp:
        (vp, Jp), (vv, Jv) = jp[name](0.0, z0, p), jv[name](0.0, z0, p)
        Jp, Jv = np.asarray(Jp), np.asarray(Jv)
        _close(vv, vp)
        nan = np.isnan(Jp)
        assert np.array_equal(nan, np.isnan(Jv)), name
        if name == "flow":
            assert not nan.any()
        else:   # only the cohesion rows (Ya2 and its error e_m), only in the agents' columns
            names = pairwise.hybrid.output_names
            cohesion_rows = {names.index("Ya2"), names.index("e_m_3")}   # n_s = 3: e_m_3 is cohesion
            assert set(np.flatnonzero(nan.any(axis=1))) == cohesion_rows
            assert set(np.flatnonzero(nan.any(axis=0))) <= set(range(pairwise.slices["X"].stop))
        _close(np.where(nan, 0.0, Jv), np.where(nan, 0.0, Jp))
    # the agents moved apart: nothing is NaN in either build; then only agents 1 and 2 coincide
    z1 = z0.copy()
    z1[pairwise.slices["X"]] += np.random.default_rng(3).uniform(-1.0, 1.0, 14)
    for j in (jp, jv):
        for name in j:
            assert not np.isnan(np.asarray(j[name](0.0, z1, p)[1])).any()
    z1[2:4] = z1[0:2]
    for name in jp:
        Jp, Jv = np.asarray(jp[name](0.0, z1, p)[1]), np.asarray(jv[name](0.0, z1, p)[1])
        assert np.array_equal(np.isnan(Jp), np.isnan(Jv)) and (name != "flow" or not np.isnan(Jp).any())


def test_auto_keeps_the_pairwise_fingerprint_of_the_default_model():
    default = search_and_rescue()
    assert SearchRescueConfig().assembly == "auto"
    assert default.fingerprint() == search_and_rescue(SearchRescueConfig(assembly="pairwise")).fingerprint()
    assert default.fingerprint() != search_and_rescue(SearchRescueConfig(assembly="vectorised")).fingerprint()


def test_auto_is_vectorised_above_the_pairwise_limit():
    assert resolve_assembly("auto", PAIRWISE_MAX_AGENTS) == "pairwise"
    assert resolve_assembly("auto", PAIRWISE_MAX_AGENTS + 1) == "vectorised"
    n = PAIRWISE_MAX_AGENTS + 1
    auto = search_and_rescue(SearchRescueConfig(n_agents=n, n_survivors=2))
    vec = search_and_rescue(SearchRescueConfig(n_agents=n, n_survivors=2, assembly="vectorised"))
    assert auto.fingerprint() == vec.fingerprint()


@pytest.mark.parametrize("bad", ["matrix", "Vectorised", "", None])
def test_unknown_assembly_is_refused_naming_the_valid_values(bad):
    with pytest.raises(ParameterError) as info:
        SearchRescueConfig(assembly=bad)
    assert all(a in str(info.value) for a in ASSEMBLIES) and "assembly" in str(info.value)
    with pytest.raises(ParameterError):
        resolve_assembly(bad, 10)


def test_assembly_is_a_setting_of_the_command_line_and_of_certificate_records():
    _, config, loop, _ = resolve_model("search_and_rescue", {"assembly": "vectorised", "n_agents": "3"})
    assert config.assembly == "vectorised"
    with pytest.raises(ParameterError, match="assembly must be one of"):
        resolve_model("search_and_rescue", {"assembly": "loops"})
    record = _record(config, loop, loop.params.values({}), {})
    again = config_from_record(record)
    assert again == config
    # a record written before the setting existed (the stored certificates, 10 agents) rebuilds pairwise
    old = dict(record, settings={k: v for k, v in record["settings"].items() if k != "assembly"})
    assert resolve_assembly(config_from_record(old).assembly, config.n_agents) == "pairwise"


def test_a_record_from_before_the_setting_rebuilds_pairwise_at_any_size():
    """Before ``assembly`` existed every size was built pair by pair: a record without the key above
    PAIRWISE_MAX_AGENTS must rebuild that graph (its fingerprint), not the vectorised one."""
    from hai_analysis.library._certify_builtin import rebuild

    n = PAIRWISE_MAX_AGENTS + 1
    _, config, loop, _ = resolve_model("search_and_rescue", {"n_agents": str(n), "assembly": "pairwise"})
    record = _record(config, loop, loop.params.values({}), {})
    del record["settings"]["assembly"]
    assert config_from_record(record).assembly == "pairwise"
    _, rebuilt, _ = rebuild(record)
    assert rebuilt.fingerprint() == loop.fingerprint()


def test_vectorised_mission_samples_at_the_same_instants():
    pairwise, vectorised = _loops(7, 3)
    params = {"tau_p": 0.1, "tau_c": 0.1}
    arcs = []
    for loop in (pairwise, vectorised):
        z0 = mission_initial_state(loop, "C", params=params)
        arcs.append(Simulator(loop.hybrid).run(z0, (0.0, 5.0), params=params))
    a, b = arcs
    assert a.sample_t.size >= 10 and set(a.sample_component) == {0, 1} and a.termination == b.termination
    assert np.array_equal(a.sample_component, b.sample_component)
    np.testing.assert_allclose(b.sample_t, a.sample_t, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(b.x[-1], a.x[-1], rtol=1e-8, atol=1e-8)
