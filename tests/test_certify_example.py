"""Certificates of the paper's example: stored ones re-verified, negative outcomes, broken copies rejected."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hai_analysis.certify import CertificateStatus, SmallGainCertificate
from hai_analysis.library import (SearchRescueConfig, certify_search_and_rescue, mission_initial_state,
                                  search_and_rescue, verify_search_and_rescue)
from hai_analysis.library._search_rescue_verify import broken_copy
from hai_analysis.simulate import simulate

STORED = Path(__file__).resolve().parent.parent / "certificates" / "search_and_rescue"


@pytest.fixture(scope="module")
def forced():
    return SmallGainCertificate.load(STORED / "forced.json")


@pytest.mark.parametrize("name", ["forced.json", "feedforward_reference.json", "reference.json",
                                  "check_paper_triggers.json"])
def test_stored_certificates_reverify(name):
    cert = SmallGainCertificate.load(STORED / name)
    report = verify_search_and_rescue(cert)
    assert report.accepted, report.message()


def test_forced_certificate_claims(forced):
    """Relative to the forced motion: numeric tau*, named manifold, gains with chi_p o chi_c < id."""
    assert forced.certified and forced.extras["manifold"] == "forced"
    assert "forced steady-state motion" in forced.operating_point["label"]
    assert forced.tau_p_star > 0.1 and forced.tau_c_star > 0.1          # covers the paper's tau = 0.1
    sg = forced.small_gain
    assert sg["c_p"] * sg["c_c"] < 1 and sg["c_p"] < sg["rho"] < 1 / sg["c_c"]
    assert forced.region["sublevel"] > 0 and forced.margins and all(m.ok for m in forced.margins)


def test_periodic_sampling_at_tau_star_converges_in_the_region(forced):
    """Periodic sampling with period tau* is one behaviour the certificate covers: from a state in the
    certified region (|x_p| = 0.05 km <= r, S1 = 0) the offsets decay towards the manifold."""
    from hai_analysis.library import search_and_rescue_problem
    from hai_analysis.loop import offset_coordinates

    cfg = SearchRescueConfig(trigger="periodic")
    loop, problem = search_and_rescue_problem(cfg)
    oc, p = offset_coordinates(loop, problem.operating_point), loop.param_values(problem.params)
    q0 = np.zeros(len(oc.names))
    rng = np.random.default_rng(1)
    x = rng.normal(size=20)
    q0[oc.slices["x_p"]] = 0.05 * x / np.linalg.norm(x)
    q0[oc.slices["x_c"]] = [0.02, -0.02]
    z0 = np.asarray(oc.from_q(0.0, q0, p)).ravel()
    tau = forced.tau_p_star
    tr = simulate(loop.hybrid, z0, (0.0, 20.0), params=loop.tau_overrides(tau))
    q_end = np.asarray(oc.to_q(tr.t[-1], tr.x[-1], p)).ravel()
    assert np.linalg.norm(q_end[oc.slices["x_p"]]) < 1e-3 * np.linalg.norm(q0[oc.slices["x_p"]]) + 1e-6
    assert np.linalg.norm(q_end[oc.slices["x_c"]]) < 0.05 * np.linalg.norm(q0[oc.slices["x_c"]])
    assert tr.sample_count("plant") == int(20.0 / tau)


def test_residual_bound_holds_against_simulation(forced):
    """Once x_p -> 0 the residual tends to |c_lag - c|; its sup bounds the simulated steady residual."""
    loop = search_and_rescue()
    tr = simulate(loop.hybrid, mission_initial_state(loop, "A"), (0.0, 40.0), params=loop.tau_overrides(0.5))
    steady = tr.output("residual")[tr.t > 5.0]
    bound = forced.extras["residual_bound"]["bound"]
    assert steady.max() <= bound + 0.01          # 0.01 km: slack for the decaying x_p transient
    assert steady.max() >= 0.95 * bound          # and the bound is not loose: the phases align on the arc
    assert forced.extras["residual_bound"]["iss_bound"] >= bound


def test_reference_attempt_not_certified_with_witness():
    cert = SmallGainCertificate.load(STORED / "reference.json")
    assert cert.status is CertificateStatus.NOT_CERTIFIED
    assert "not invariant" in cert.reason and cert.witness["flow"] == pytest.approx(-6.0)   # -A omega_1 at t = 0


def test_paper_triggers_fail_assumption_7_1():
    cert = SmallGainCertificate.load(STORED / "check_paper_triggers.json")
    assert cert.status is CertificateStatus.NOT_CERTIFIED and "Assumption 7.1" in cert.reason
    assert cert.witness["V_c"] == pytest.approx((1.3745101 - 1.41) ** 2, rel=1e-4)


def test_feedforward_variant_certified_relative_to_reference():
    cert = SmallGainCertificate.load(STORED / "feedforward_reference.json")
    assert cert.certified and cert.extras["manifold"] == "reference" and cert.extras["controller"] == "feedforward"
    assert cert.extras["residual_bound"]["bound"] == 0.0


def test_requested_tau_pair_certified_and_too_large_refused():
    ok = certify_search_and_rescue(tau_p=0.2, tau_c=0.5, front=False)
    assert ok.certified and ok.tau_p_star == 0.2 and ok.tau_c_star == 0.5
    bad = certify_search_and_rescue(tau_p=2.0, tau_c=2.0, front=False)
    assert bad.status is CertificateStatus.NOT_CERTIFIED and "small-gain" in bad.reason


@pytest.mark.parametrize("path, factor", [("plant.beta", 0.5), ("commander.a", 3.0)])
def test_edited_number_is_rejected(forced, path, factor):
    report = verify_search_and_rescue(broken_copy(forced, path, factor))
    assert not report.accepted
    assert any("matrix inequalities" in c.name or "small gain" in c.name for c in report.failed)


def test_edited_matrix_entry_is_rejected(forced):
    P = [np.asarray(M) for M in forced.blocks["plant"]["P"]]
    P[3] = P[3] * 0.5
    blocks = {**forced.blocks, "plant": {**forced.blocks["plant"], "P": P}}
    report = verify_search_and_rescue(dataclasses.replace(forced, blocks=blocks))
    assert not report.accepted and "plant" in report.failed[0].name


def test_different_model_is_rejected(forced):
    model = json.loads(json.dumps(forced.model))
    model["parameters"]["k_p"] = 40.0
    report = verify_search_and_rescue(dataclasses.replace(forced, model=model))
    assert not report.accepted
    assert {"fingerprint", "plant: blocks match the model"} & {c.name for c in report.failed}


def test_round_trip_and_format_errors(forced, tmp_path):
    p = forced.save(tmp_path / "c.json")
    again = SmallGainCertificate.load(p)
    assert again.tau_p_star == forced.tau_p_star and again.fingerprint == forced.fingerprint
    data = json.loads(p.read_text())
    data["format_version"] = "0.1"
    (tmp_path / "old.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="format_version"):
        SmallGainCertificate.load(tmp_path / "old.json")


def test_state_error_reading_is_not_certified_with_the_reason():
    """With e_m = S - Ya (the typeset reading) the set {x = 0, e = 0} is not invariant: P' != 0 there."""
    out = certify_search_and_rescue(SearchRescueConfig(error_reading="state"), front=False)
    assert out.status is CertificateStatus.NOT_CERTIFIED and "not invariant" in out.reason


def test_tampered_trigger_and_region_claim_are_rejected(forced):
    """The trigger forms and the attraction estimate are claims too: edited, they must be rejected."""
    trig = {**forced.blocks["plant"], "trigger": (-1000.0 * np.eye(3)).tolist()}
    rep = verify_search_and_rescue(dataclasses.replace(forced, blocks={**forced.blocks, "plant": trig}))
    assert not rep.accepted and any("trigger form" in c.name for c in rep.failed)
    rep = verify_search_and_rescue(dataclasses.replace(forced, region={**forced.region, "sublevel": 100.0}))
    assert not rep.accepted and any("region of attraction" in c.name for c in rep.failed)
    rep = verify_search_and_rescue(dataclasses.replace(forced, region={**forced.region, "radius": 0.2}))
    assert not rep.accepted and any("region radius" in c.name for c in rep.failed)


def test_negative_outcome_at_requested_tau_is_reproduced(tmp_path):
    neg = certify_search_and_rescue(tau_p=3.0, tau_c=3.0, front=False)
    assert neg.status is CertificateStatus.NOT_CERTIFIED and neg.witness["requested_taus"]["plant"] == 3.0
    loaded = SmallGainCertificate.load(neg.save(tmp_path / "neg.json"))
    assert verify_search_and_rescue(loaded).accepted


def test_malformed_certified_file_is_refused(forced, tmp_path):
    data = forced.to_dict()
    data["blocks"] = {}
    (tmp_path / "m.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="blocks 'plant' and 'commander'"):
        SmallGainCertificate.load(tmp_path / "m.json")
