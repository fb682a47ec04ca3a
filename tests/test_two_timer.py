"""The two-timer certificate: joined system, triangulated P, soundness, verification and tampering."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

from hai_analysis._errors import CertificateError, ParameterError
from hai_analysis.certify import (LinearBlock, TwoTimerCertificate, TwoTimerLMI, TwoTimerLyapunov, TwoTimerSystem,
                                  UncertainInput, load_certificate, verify_certificate)
from hai_analysis.certify._tt_lyapunov import interp_triangulated
from hai_analysis.certify._two_timer import triangles

ROOT = Path(__file__).resolve().parents[1]
STORED = ROOT / "certificates" / "search_and_rescue" / "two_timer.json"
#: Tabuada's loop: its exact periodic limit (first loss of stability of A_d(h)) is 0.5949 s.
TABUADA_LIMIT = 0.5949


def _tabuada_blocks(coupling: float = 0.01):
    """Plant block: Tabuada's loop with its sampled state error; commander: a stable held scalar filter."""
    A = np.array([[0.0, 1.0], [-2.0, 3.0]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[1.0, -4.0]])
    acl, bk = A + B @ K, B @ K
    Fp = np.block([[acl, bk], [-acl, -bk]])
    Np = np.zeros((4, 2))
    Np[:2, 0] = coupling                     # the commander's state enters the plant weakly
    Fc = np.array([[-1.0, -1.0], [1.0, 1.0]])  # z' = -(z + e_z), e_z' = -z' (held copy of z)
    Nc = np.zeros((2, 4))
    Nc[0, 0] = coupling
    Nc[1, 0] = -coupling
    plant = LinearBlock("plant", Fp, Np, np.diag([1.0, 1.0, 0.0, 0.0]), ("x1", "x2", "e1", "e2"))
    commander = LinearBlock("commander", Fc, Nc, np.diag([1.0, 0.0]), ("z", "e_z"))
    return plant, commander


def _sync_radius(sys_: TwoTimerSystem, h: float) -> float:
    """Spectral radius of one period of synchronous periodic sampling at ``h`` (both samplers)."""
    return float(max(abs(np.linalg.eigvals(sys_.J_p @ sys_.J_c @ sl.expm(sys_.F * h)))))


def test_joined_system_keeps_both_blocks_and_their_remainder_bounds():
    rng = np.random.default_rng(3)
    Fp, Np = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    Fc, Nc = rng.normal(size=(2, 2)), rng.normal(size=(2, 3))
    Gp, Gc = rng.normal(size=(2, 5)), rng.normal(size=(1, 5))
    plant = LinearBlock("plant", Fp, Np, np.diag([1.0, 1.0, 0.0]), ("a", "b", "e"),
                        (UncertainInput("vp", np.ones((3, 1)), Gp, 0.3),))
    cmd = LinearBlock("commander", Fc, Nc, np.diag([1.0, 0.0]), ("c", "f"),
                      (UncertainInput("vc", np.ones((2, 1)), Gc, 0.2),))
    s = TwoTimerSystem.from_blocks(plant, cmd)
    xi_p, xi_c = rng.normal(size=3), rng.normal(size=2)
    xi = np.r_[xi_p, xi_c]
    assert np.allclose(s.F @ xi, np.r_[Fp @ xi_p + Np @ xi_c, Fc @ xi_c + Nc @ xi_p], atol=1e-14)
    # the commander's bound reads [xi_c; xi_p]; in joint coordinates it must read the same values
    assert np.allclose(s.G[1] @ xi, Gc @ np.r_[xi_c, xi_p], atol=1e-14)
    assert np.allclose(s.G[0] @ xi, Gp @ xi, atol=1e-14)
    assert np.array_equal(np.diag(s.J_p), [1, 1, 0, 1, 1]) and np.array_equal(np.diag(s.J_c), [1, 1, 1, 1, 0])


def test_triangulated_interpolation_is_continuous_and_affine_on_each_triangle():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(4, 3, 2, 2))
    tp, tc = 0.9, 0.5
    # vertices are reproduced
    for i in range(4):
        for j in range(3):
            assert np.allclose(interp_triangulated(P, [i * tp / 3], [j * tc / 2], tp, tc)[0], P[i, j], atol=1e-12)
    # continuity across the diagonal of a cell and across a cell edge
    for eta_p, eta_c in ((0.45, 0.125), (0.6, 0.3)):      # on the diagonal of cell (1, 0); on the edge eta_p = 0.6
        a = interp_triangulated(P, [eta_p - 1e-9], [eta_c], tp, tc)[0]
        b = interp_triangulated(P, [eta_p + 1e-9], [eta_c], tp, tc)[0]
        assert np.allclose(a, b, atol=1e-7)
    # affine on a triangle: the midpoint value is the mean of two points' values
    (v0, v1, v2), _cell, _up = next(iter(triangles(3, 2)))
    pts = [np.array([v[0] * tp / 3, v[1] * tc / 2]) for v in (v0, v1, v2)]
    x, y = 0.6 * pts[0] + 0.3 * pts[1] + 0.1 * pts[2], 0.2 * pts[0] + 0.5 * pts[1] + 0.3 * pts[2]
    m = 0.5 * (x + y)
    vals = [interp_triangulated(P, [z[0]], [z[1]], tp, tc)[0] for z in (x, y, m)]
    assert np.allclose(vals[2], 0.5 * (vals[0] + vals[1]), atol=1e-12)


def test_certified_tau_never_exceeds_the_exact_periodic_limit():
    """Soundness on a linear loop: the two-timer claim includes synchronous periodic sampling at tau."""
    plant, cmd = _tabuada_blocks()
    s = TwoTimerSystem.from_blocks(plant, cmd)
    lmi = TwoTimerLMI(s, (6, 2))
    a = 1e-3
    assert lmi.solve(0.1, 0.1, a).certified
    lo, hi = 0.1, 1.0
    for _ in range(6):
        mid = float(np.sqrt(lo * hi))
        lo, hi = (mid, hi) if lmi.solve(mid, 0.1, a).certified else (lo, mid)
    hs = np.linspace(0.005, lo, 200)
    # with both samplers at h <= tau_c* = 0.1 ... and the plant at h <= lo: the periodic loop at min(h, .) is stable
    assert max(_sync_radius(s, h) for h in hs if h <= 0.1) < 1
    # the plant sampler alone (commander every 0.1 s) cannot be certified above Tabuada's periodic limit
    assert lo < TABUADA_LIMIT
    assert not lmi.solve(0.62, 0.1, a).certified


def test_solve_refuses_bad_taus():
    s = TwoTimerSystem.from_blocks(*_tabuada_blocks())
    lmi = TwoTimerLMI(s, (2, 2))
    with pytest.raises(ParameterError, match="positive and finite"):
        lmi.solve(0.0, 0.1, 1e-3)
    with pytest.raises(ParameterError, match="segments"):
        TwoTimerLMI(s, (0, 2))


@pytest.fixture(scope="module")
def stored():
    return load_certificate(STORED)


@pytest.fixture(scope="module")
def example():
    from hai_analysis.library._search_rescue_problem import search_and_rescue_problem

    return search_and_rescue_problem(radial="mean")    # the stored certificate's units (remade in mean offsets)


def test_stored_example_certificate_is_accepted_and_beats_the_small_gain_front(stored, example):
    loop, prob = example
    assert isinstance(stored, TwoTimerCertificate) and stored.certified
    rep = verify_certificate(stored, loop, prob)
    assert rep.accepted, [c for c in rep.checks if not c.passed]
    names = [c.name for c in rep.checks]
    exact = [c for c in rep.checks if c.name.startswith("every claim proved exactly")]
    assert len(exact) == 1 and exact[0].passed and "claims proved on the exact rational matrices" in exact[0].detail
    sg = load_certificate(ROOT / "certificates" / "search_and_rescue" / "forced.json")
    assert stored.tau_p_star > sg.tau_p_star and stored.tau_c_star > sg.tau_c_star
    front = dict(map(tuple, stored.front))
    shared = [(tp, tc) for tp, tc in sg.front if tp in front]
    assert len(shared) >= 3
    for tp, tc in shared:                   # strictly above the small-gain front at every tau_p both have
        assert front[tp] > tc
    # (the decay rates are certified at different taus, 8.51 s and 1.018 s, and are not compared)


def test_lyapunov_function_reads_xi_and_the_vertex_matrices(stored, example):
    lyap = TwoTimerLyapunov.from_certificate(stored)
    loop, prob = example
    n_q = max(max(c["q_index"]) for c in stored.coordinates.values()) + 1
    n_q = max(n_q, max(stored.timers.values()) + 1)
    rng = np.random.default_rng(1)
    q = np.zeros((1, n_q))
    for c in stored.coordinates.values():
        q[0, c["q_index"]] = rng.normal(size=len(c["q_index"])) * 0.01
    P = np.asarray(stored.P)
    q[0, stored.timers["plant"]] = stored.tau_p_star            # vertex (N_p, 0)
    xi = lyap.xi(q)[0]
    assert np.isclose(lyap.U(q)[0], xi @ P[-1, 0] @ xi, rtol=1e-12)
    assert lyap.sandwich_gap(q)[0] >= 0


def _tampered(stored, tmp_path, edit):
    data = stored.to_dict()
    edit(data)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    return load_certificate(path)


@pytest.mark.parametrize("edit, check", [
    (lambda d: d["P"][2][3][0].__setitem__(0, d["P"][2][3][0][0] * 0.5), "matrix inequalities"),
    (lambda d: d.__setitem__("decay_rate", d["decay_rate"] * 50), "matrix inequalities"),
    (lambda d: d["taus"].__setitem__("plant", d["taus"]["plant"] * 3), "matrix inequalities"),
    (lambda d: d["system"]["F"][0].__setitem__(0, d["system"]["F"][0][0] + 0.5), "joined system matches the model"),
    (lambda d: d["system"]["delta"].__setitem__(0, d["system"]["delta"][0] * 0.5), "joined system matches the model"),
    (lambda d: [d["P"][0][2][0].__setitem__(2, 1e-6), d["P"][0][2][2].__setitem__(0, 1e-6)], "structural zeros exact"),
    (lambda d: d["region"].__setitem__("sublevel", d["region"]["sublevel"] * 4), "region of attraction"),
])
def test_edited_certificates_are_rejected_naming_the_check(stored, example, tmp_path, edit, check):
    loop, prob = example
    rep = verify_certificate(_tampered(stored, tmp_path, edit), loop, prob)
    assert not rep.accepted
    failed = [c.name for c in rep.checks if not c.passed]
    assert any(check in name for name in failed), failed


def test_relabelled_kinds_are_refused_with_the_reason(stored, tmp_path):
    data = stored.to_dict()
    data["kind"] = "two-block-small-gain"
    path = tmp_path / "relabelled.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CertificateError, match="format_version|lacks required key"):
        load_certificate(path)
    sg = json.loads((ROOT / "certificates" / "search_and_rescue" / "forced.json").read_text())
    sg["kind"] = "two-timer"
    path.write_text(json.dumps(sg))
    with pytest.raises(CertificateError, match="two-timer|format_version|lacks"):
        load_certificate(path)


def test_round_trip_is_exact(stored, tmp_path):
    path = stored.save(tmp_path / "again.json")
    again = load_certificate(path)
    assert again.to_dict() == stored.to_dict()


def test_validation_on_arcs_of_the_nonlinear_model(stored):
    from hai_analysis.validate._tt_validation import validate_two_timer

    report = validate_two_timer(stored, runs=4, seed=5)
    assert len(report.arcs) == 4 and report.passed, report.summary()
    with pytest.raises(ParameterError, match="no trigger rule"):
        validate_two_timer(stored, runs=2, patterns=("trigger",))


def _cli(*args):
    from click.testing import CliRunner

    from hai_analysis.cli import main

    return CliRunner().invoke(main, list(args))


def test_cli_verifies_the_stored_two_timer_certificate():
    res = _cli("verify", str(STORED))
    assert res.exit_code == 0, res.output
    assert "accepted" in res.output.lower()


@pytest.mark.parametrize("model", ["tabuada2007", str(ROOT / "certificates" / "linear" / "tabuada2007.loop.json")])
def test_cli_refuses_two_timer_for_one_sampler(model, tmp_path):
    out = tmp_path / "c.json"
    res = _cli("certify", model, "--method", "two-timer", "--out", str(out), "--quiet")
    assert res.exit_code == 2, res.output
    assert "does not apply" in res.output and "one sampler" in res.output and not out.exists()


@pytest.mark.parametrize("args, what", [(("--tau-hi", "-1"), "--tau-hi"), (("--front-grid", "0.1,x"), "--front-grid"),
                                        (("--front-grid", "0"), "--front-grid")])
def test_cli_refuses_bad_search_settings_before_work(args, what, tmp_path):
    out = tmp_path / "c.json"
    res = _cli("certify", "search_and_rescue", "--method", "two-timer", *args, "--out", str(out), "--quiet")
    assert res.exit_code == 2, res.output
    assert what in res.output and not out.exists()


def test_cli_validates_the_stored_two_timer_certificate(tmp_path):
    out = tmp_path / "val"
    res = _cli("validate", str(STORED), "--runs", "2", "--out", str(out), "--quiet", "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["passed"] and data["arcs"] == 2
    # the two-timer default horizon holds several of the longest certified interval
    assert data["horizon"] >= 5 * max(json.loads(STORED.read_text())["taus"].values()) - 1e-9
    assert {p.name for p in out.iterdir()} == {"arcs.csv", "validation.json", "U.png"}


@pytest.mark.parametrize("search", ["small-gain block", "two timers"])
def test_two_sampler_solves_that_end_inaccurate_are_retried_with_other_settings(search, monkeypatch):
    """The first Clarabel attempt is made to end ``optimal_inaccurate``; the search solves again with the next
    settings of the retry list (as the linear methods do), certifies, and its reason lists the attempts."""
    import hai_analysis.certify.core._status as status_mod
    from hai_analysis.certify import solve_block
    from hai_analysis.certify.core._status import CVXPY_RETRY_SETTINGS, CertificateStatus, SolveOutcome

    real, seen = status_mod._solve_once, []

    def first_inaccurate(problem, block, settings):
        seen.append(settings)
        if len(seen) == 1:
            return SolveOutcome(CertificateStatus.SOLVER_INACCURATE, f"{block}: optimal_inaccurate",
                                "optimal_inaccurate", 0.0)
        return real(problem, block, settings)

    plant, cmd = _tabuada_blocks()
    monkeypatch.setattr(status_mod, "_solve_once", first_inaccurate)
    if search == "two timers":
        sol = TwoTimerLMI(TwoTimerSystem.from_blocks(plant, cmd), (6, 2)).solve(0.1, 0.1, 1e-3)
    else:
        sol = solve_block(plant, 0.1, 0.5)
    assert sol.status is CertificateStatus.CERTIFIED and seen[:2] == list(CVXPY_RETRY_SETTINGS[:2])
    assert "Clarabel attempts: optimal_inaccurate with Clarabel defaults" in sol.reason


def test_a_two_timer_certificate_of_an_earlier_release_in_unit_coordinates_still_verifies():
    """``tests/data/two_timer_unit_coordinates.json``: the stored example certificate of an earlier release (no
    ``radial`` option in its record, so it is rebuilt in unit coordinates); same tau* and front as the one
    in mean offsets made by the same search (``tests/data/two_timer_fixed_grid.json``, the stored example
    until the adaptive grid)."""
    from hai_analysis.library._certify_builtin import verify_builtin

    old = load_certificate(Path(__file__).with_name("data") / "two_timer_unit_coordinates.json")
    assert "radial" not in old.model["options"]
    report = verify_builtin(old)
    assert report.accepted, report.message()
    new = load_certificate(Path(__file__).with_name("data") / "two_timer_fixed_grid.json")
    assert "radial" in new.model["options"] and verify_builtin(new).accepted
    assert old.tau_p_star == pytest.approx(new.tau_p_star, rel=1e-6) and old.front == new.front
