"""The scipy baseline of the benchmarks (benchmarks/scipy_baseline.py) against the toolkit.

The baseline is an independent numpy implementation of the paper's example
integrated by scipy's DOP853 with scipy events; the toolkit simulates the
CasADi model.  Facts checked, with their tolerances:

* the baseline's flow, guards, jump maps and initial states are the
  toolkit's at random points (to ``MAP_TOL``: they are the same formulas);
* on the paper's six missions (M^A, M^B, M^C at tau = 0.1 and 1, 40 s) both
  take the same samples in the same order, at instants that agree to
  ``SAMPLE_TIME_TOL = 1e-8`` s (issue 9), and the states after each sample
  agree to ``SAMPLE_STATE_TOL``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from hai_analysis.library import HORIZON, mission_initial_state, search_and_rescue
from hai_analysis.simulate import Simulator

#: Sample instants of the baseline and of the toolkit agree to this (s): the issue's requirement.
SAMPLE_TIME_TOL = 1e-8
#: States just after each sample agree to this (both integrate at rtol 1e-12; measured ~3e-9).
SAMPLE_STATE_TOL = 1e-7
#: The baseline's maps equal the toolkit's to rounding.
MAP_TOL = 1e-12
#: Random points at which the maps are compared.
N_POINTS = 5

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "scipy_baseline.py"


def _load_baseline():
    """Import benchmarks/scipy_baseline.py by its path (benchmarks/ is not a package)."""
    name = "benchmarks_scipy_baseline"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, _PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module          # dataclasses look the module up while the class is made
    spec.loader.exec_module(module)
    return module


baseline = _load_baseline()


@pytest.fixture(scope="module")
def toolkit():
    loop = search_and_rescue()
    return loop, Simulator(loop.hybrid)


def test_maps_equal_the_toolkit(toolkit):
    loop, _ = toolkit
    overrides = {"tau_p": 0.3, "tau_c": 0.7, "trust_rate": 0.8, "k_p": 5.0}
    model = baseline.BaselineModel.from_config(overrides=overrides)
    p = loop.param_values(overrides)
    assert model.n_z == loop.n_z
    rng = np.random.default_rng(9)
    rhs = model.make_rhs()
    for _ in range(N_POINTS):
        z, t = rng.uniform(-3.0, 3.0, loop.n_z), rng.uniform(0.0, HORIZON)
        np.testing.assert_allclose(rhs(t, z), np.asarray(loop.hybrid.flow(t, z, p)).ravel(), atol=MAP_TOL)
        ours = (model.plant_guard(t, z), model.commander_guard(t, z))
        for k, jc in enumerate(loop.hybrid.jumps):
            assert abs(ours[k] - float(jc.guard(t, z, p))) <= MAP_TOL
            np.testing.assert_allclose(model.jump(k, z), np.asarray(jc.jump_map(t, z, p)).ravel(), atol=MAP_TOL)
    for mission in "ABC":
        np.testing.assert_allclose(model.initial_state(mission), mission_initial_state(loop, mission, params=p),
                                   atol=MAP_TOL)


@pytest.mark.parametrize("tau", [0.1, 1.0])
@pytest.mark.parametrize("mission", ["A", "B", "C"])
def test_samples_agree_with_the_toolkit(toolkit, mission, tau):
    loop, sim = toolkit
    params = {"tau_p": tau, "tau_c": tau}
    traj = sim.run(mission_initial_state(loop, mission, params=params), (0.0, HORIZON), params=params)
    arc = baseline.simulate_mission(baseline.BaselineModel.from_config(overrides=params), mission, HORIZON)
    assert traj.n_jumps > 10
    np.testing.assert_array_equal(arc.sample_component, traj.sample_component)
    assert np.max(np.abs(arc.sample_t - traj.sample_t)) <= SAMPLE_TIME_TOL
    assert np.max(np.abs(arc.sample_z_after - traj.sample_x_after)) <= SAMPLE_STATE_TOL


def test_a_sample_due_at_the_horizon_is_not_taken():
    """M^C, tau = 1: the commander falls due at t = 2 exactly; a run to 2 s stops before it, as the toolkit does."""
    model = baseline.BaselineModel.from_config(overrides={"tau_p": 1.0, "tau_c": 1.0})
    short, longer = baseline.simulate_mission(model, "C", 2.0), baseline.simulate_mission(model, "C", 2.5)
    assert short.sample_t.size == longer.sample_t.size - 1
    assert longer.sample_t[-1] == pytest.approx(2.0, abs=SAMPLE_TIME_TOL)
