"""Blocks: parameters, interface protocols and subsystem definitions."""

import casadi as ca
import numpy as np
import pytest

from hai_analysis import ModelDefinitionError, ModelDimensionError, ParameterError
from hai_analysis.blocks import (
    Parameter,
    ParameterSet,
    PerformanceEstimation,
    SystemDynamics,
    custom_protocol,
    foh,
    zoh,
)


def vec(x):
    return np.asarray(x, dtype=float).ravel()


def test_parameter_set_overrides_and_errors():
    ps = ParameterSet([Parameter("k_p", 4.0), Parameter("tau", 1.0)])
    assert ps.values({"k_p": 40}).tolist() == [40.0, 1.0]
    assert ps.defaults.tolist() == [4.0, 1.0]
    with pytest.raises(ParameterError, match="unknown parameter 'kp'"):
        ps.values({"kp": 1})
    with pytest.raises(ParameterError, match="finite"):
        ps.values({"tau": float("nan")})
    with pytest.raises(ParameterError, match="unique"):
        ParameterSet([Parameter("a", 1), Parameter("a", 2)])


def test_zoh_holds_and_resets():
    z = zoh(2)
    s_plus, _ = z.jump([1.0, 2.0], [5.0, 6.0], [], 0.0, [])
    ds, _ = z.flow([1.0, 2.0], [5.0, 6.0], [], 0.0, [])
    assert np.allclose(vec(s_plus), [1, 2]) and np.allclose(vec(ds), 0)
    # the sampling error is held minus current and vanishes right after a sample
    assert np.allclose(vec(z.sampling_error([1.0, 2.0], s_plus, [])), 0)


def test_foh_extrapolates_slope_of_last_two_samples():
    f = foh(1)
    m0 = np.asarray(f.initial_memory(1.0, 1.0, 0.0)).ravel()  # slope 0, last 1 at t=0
    assert m0.tolist() == [0.0, 1.0, 0.0]
    s_plus, m_plus = f.jump(3.0, 1.0, m0, 2.0, [])  # new sample 3 at t=2: slope (3-1)/2
    ds, _ = f.flow(3.0, s_plus, m_plus, 2.5, [])
    assert float(s_plus) == 3.0 and float(ds) == pytest.approx(1.0, abs=1e-15)


def test_custom_protocol_held_error_resets_even_when_jump_processes_sample():
    y, s = ca.SX.sym("y", 2), ca.SX.sym("s", 2)
    pr = custom_protocol("product", y, s, ca.SX.zeros(2), s * y)
    m = [0.3, 0.3]  # held sample
    s_plus, m_plus = pr.jump([0.5, 0.9], [1.0, 1.0], m, 0.0, [])
    assert np.allclose(vec(s_plus), [0.5, 0.9])
    assert np.allclose(vec(pr.sampling_error([0.5, 0.9], s_plus, m_plus)), 0)
    # the paper's literal reading s - y does not vanish after the same sample
    lit = custom_protocol("product_lit", y, s, ca.SX.zeros(2), s * y, error="state")
    s2, m2 = lit.jump([0.5, 0.9], [0.5, 0.5], [], 0.0, [])
    assert not np.allclose(vec(lit.sampling_error([0.5, 0.9], s2, m2)), 0)


def test_state_error_reading_needs_matching_dimensions():
    y, s = ca.SX.sym("y", 3), ca.SX.sym("s", 2)
    with pytest.raises(ModelDimensionError, match="error='held'"):
        custom_protocol("bad", y, s, ca.SX.zeros(2), s, error="state")


def test_stray_symbol_is_named():
    X, R, stray = ca.SX.sym("X"), ca.SX.sym("R"), ca.SX.sym("k_unknown")
    with pytest.raises(ModelDefinitionError, match="k_unknown"):
        SystemDynamics.define(X, R, stray * (R - X), X)


def test_dimension_mismatch_is_reported():
    X, R = ca.SX.sym("X", 2), ca.SX.sym("R")
    with pytest.raises(ModelDimensionError, match="f_a has 1 components; X has 2"):
        SystemDynamics.define(X, R, R - X[0], X)
    P, Ys = ca.SX.sym("P"), ca.SX.sym("Ys")
    with pytest.raises(ModelDefinitionError, match="symbols only"):
        PerformanceEstimation.define(P, 2 * Ys, Ys - P)
