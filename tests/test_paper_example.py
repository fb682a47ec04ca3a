"""The paper's numerical example (§IV-B): the reported facts, pinned with stated tolerances.

One module-scoped set of runs (about 5 s of simulation) serves every test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hai_analysis.library import TAUS, SearchRescueConfig, mission_initial_state, search_and_rescue
from hai_analysis.loop import check_assumptions
from hai_analysis.reporting import (
    CONVERGENCE_TOL,
    FIGURE_FILES,
    commander_equilibrium,
    make_figures,
    paper_report,
    run_paper_missions,
)

#: Paper: "after 0.4 s the residual under k_p = 4 oscillates between 0 and 1.47".
KP4_BAND_MAX = (1.40, 1.50)
#: Paper: k_p = 40 shrinks the oscillation by a factor of 10, i.e. to about 0.147.
KP40_BAND_MAX = (0.13, 0.17)
SHRINK_FACTOR = (8.0, 12.0)
#: Measured and analytic forced-response maxima agree to this relative error.
ANALYTIC_REL_TOL = 0.01
#: A reading "does not match" the paper's 1.47 when its steady band maximum is below this.
TYPESET_MISMATCH_BELOW = 0.5
CONVERGING_TAUS = (0.1, 1.0)
DIVERGING_TAU = 20.0


@pytest.fixture(scope="module")
def runs():
    return run_paper_missions()


@pytest.fixture(scope="module")
def report(runs):
    return paper_report(runs)


def _band(report, k_p):
    return next(b for b in report.residual if b.k_p == k_p)


def test_commander_equilibrium_is_the_fixed_point_of_the_blocks():
    """With every survivor found Ys = [1, cohesion(R)], so P* = 0.9 + 0.1 cohesion(1.5 T*) = T*.

    The cohesion of the ring of radius R* ≈ 1.37 km is small (neighbours 0.85 km
    apart), so P* sits just above 0.9; the trust block gives T* = P*, the
    intervention R* = 1.5 T*.  Under the typeset status reading (a = 0) only
    the cohesion term is left, P* = 0.1 cohesion <= 0.1.
    """
    loop = search_and_rescue()
    P, T, R = commander_equilibrium(loop)
    assert P == pytest.approx(T, abs=1e-12)
    assert R == pytest.approx(1.5 * T, rel=1e-12)
    assert 0.9 < P < 1.0
    theta = 2 * np.pi * np.arange(10) / 10
    ring = np.stack([R * np.cos(theta), R * np.sin(theta)], axis=1).ravel()
    cohesion = float(np.asarray(loop.dynamics.h_a(ring, loop.param_values())).ravel()[-1])
    assert P == pytest.approx(0.9 * 1.0 + 0.1 * cohesion, abs=1e-10)
    P0, _, R0 = commander_equilibrium(search_and_rescue(SearchRescueConfig(status_reading="typeset")))
    assert 0.0 < P0 < 0.1 + 1e-9
    assert R0 == pytest.approx(1.5 * P0, rel=1e-12)


def test_residual_band_kp4_matches_the_paper(report):
    """The centroid error obeys e' = -k_p e - c'(t) (the ring directions average to zero, so R drops out).

    Its forced response has amplitudes 6/sqrt(17) = 1.455 in x and 0.6/sqrt(16.01) = 0.150
    in y: a residual band 0 .. 1.463, the paper's 0 .. 1.47.
    """
    band = _band(report, 4.0)
    assert KP4_BAND_MAX[0] <= band.horizon[1] <= KP4_BAND_MAX[1]
    assert KP4_BAND_MAX[0] <= band.fig5[1] <= KP4_BAND_MAX[1]
    assert band.steady[1] == pytest.approx(band.analytic_max, rel=ANALYTIC_REL_TOL)


def test_kp40_shrinks_the_band_by_about_ten(report):
    """At k_p = 40 the x amplitude is 6/sqrt(1601) = 0.150: 1.463 / 0.151 ≈ 9.7, the paper's "factor of 10"."""
    band = _band(report, 40.0)
    assert KP40_BAND_MAX[0] <= band.horizon[1] <= KP40_BAND_MAX[1]
    assert band.steady[1] == pytest.approx(band.analytic_max, rel=ANALYTIC_REL_TOL)
    assert SHRINK_FACTOR[0] <= report.shrink_factor <= SHRINK_FACTOR[1]
    assert report.shrink_factor == pytest.approx(report.analytic_shrink_factor, rel=ANALYTIC_REL_TOL)


@pytest.mark.parametrize("mission", "ABC")
@pytest.mark.parametrize("tau", CONVERGING_TAUS)
def test_q_c_converges_for_small_tau(report, mission, tau):
    """Small tau: the status keeps sampling while the swarm passes the survivors, so S1 -> 0.

    P, T then settle at A_c within CONVERGENCE_TOL, with |e_u| ending inside the
    commander trigger's dead band |Yc - 1.41|/sqrt(10): q_c reaches a small
    neighbourhood of A_c (V_c is centred at 1.41, not at Yc* = 1.5 T*).
    """
    m = report.mission(mission, tau)
    assert m.converged and m.settled, m
    assert m.distance_P < CONVERGENCE_TOL and m.distance_T < CONVERGENCE_TOL
    assert m.survivors_found == m.n_survivors
    assert m.inside_dead_band and m.e_u_end > 0.0


@pytest.mark.parametrize("mission", "ABC")
def test_q_c_does_not_converge_for_tau_20(report, mission):
    """tau = 20: the plant sampler may sample only at t = 20 s, after the swarm has passed most survivors.

    S1 stays near 1, Ys_1 near 0, so P settles near 0.3, far from P* ≈ 0.92 (paper Fig. 6).
    """
    m = report.mission(mission, DIVERGING_TAU)
    assert not m.converged
    assert m.distance_P > 10 * CONVERGENCE_TOL
    assert m.plant_samples <= 2


def test_commander_samples_less_than_periodic_and_not_with_the_plant(report):
    """Fig. 7: once x_c settles, |e_u| stays in the dead band and the commander stops sampling.

    So it samples fewer times than a periodic sampler at min(tau_p, tau_c) = 1 s,
    and its instants are set by its own trigger, not the plant's.
    """
    tr = report.triggering
    assert tr["commander_fewer_than_periodic"]
    assert tr["commander_samples"] < tr["periodic_samples"]
    assert tr["commander_only_samples"] >= 1


def test_plant_sampler_keeps_triggering_after_5s(report):
    """The reference keeps moving, so the detection outputs Ya_1 keep changing and e_m crosses the threshold."""
    assert report.triggering["plant_samples_after"] >= 10


def test_typeset_reference_reading_does_not_match_the_paper(report):
    """As typeset, ω1 = 1/2π: the forced amplitude is 6 ω1/sqrt(16 + ω1²) ≈ 0.24, far from 1.47."""
    reading = report.readings["typeset_reference"]
    assert reading["residual_band_steady"][1] < TYPESET_MISMATCH_BELOW
    assert reading["residual_band_steady"][1] == pytest.approx(6 / (2 * np.pi) / np.hypot(4, 1 / (2 * np.pi)),
                                                               rel=ANALYTIC_REL_TOL)


def test_state_error_reading_is_reported(report):
    """The literal e_m = S - Ya reading changes when the plant sampler fires; both counts are reported."""
    reading = report.readings["state_error"]
    assert reading["plant_samples"] > 0 and reading["commander_samples"] > 0


def test_report_is_strict_json(report, tmp_path):
    """to_dict holds plain numbers (nan -> None), so the file is strict JSON."""
    path = report.save_json(tmp_path / "report.json")
    data = json.loads(path.read_text())
    assert len(data["missions"]) == 3 * len(TAUS)
    assert str(report).startswith("A_c")


def test_make_figures_writes_every_png(runs, tmp_path):
    """Each of the paper's Figs. 2-7 is written, atomically, as a PNG."""
    paths = make_figures(runs, tmp_path)
    assert [p.name for p in paths] == [FIGURE_FILES[k] for k in sorted(FIGURE_FILES)]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))


def test_assumption_2_fails_where_agents_coincide():
    """Every mission starts with all agents at one point: |X_j - X_i| = 0, where the norm has no derivative.

    So h_a is not continuously differentiable there, though the paper says Assumption 2 holds.
    """
    loop = search_and_rescue()
    rep = check_assumptions(loop, [mission_initial_state(loop, "A")], n_samples=4)
    failed = [r for r in rep.failures() if r.assumption == 2]
    assert any("h_a" in r.condition and "differentiable" in r.condition for r in failed)
