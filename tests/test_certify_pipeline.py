"""The general certificate pipeline on models other than the paper's example.

Facts pinned here: the one-sampler Tabuada loop as a ClosedLoop gets the linear-loop tau* (1e-6); the linear
five-state HAI loop (tau parameters h_status, h_intervention) is certified, verified and validated; the dense
interval remainder bound encloses the true remainder; check mode keeps the model's triggers; requested taus.
"""

import numpy as np
import pytest

from hai_analysis.certify import (CertificateStatus, CertificationProblem, CertifySettings, LinearLoop, certify,
                                  certify_linear, exact_periodic_limit, verify_certificate)
from hai_analysis.certify._dense import dense_blocks
from hai_analysis.certify._pipeline import equilibrium_of
from hai_analysis.certify._problem import BlockContext
from hai_analysis.library import MODELS, builtin_problem, tabuada_loop, verify_builtin
from hai_analysis.loop import offset_coordinates
from hai_analysis.validate import validate_certificate

TABUADA = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], name="tabuada2007")
FAST = CertifySettings(front=False)
STORED = __import__("pathlib").Path(__file__).resolve().parent.parent / "certificates"


@pytest.mark.parametrize("method", ["closed-form", "tight"])
def test_tabuada_closed_loop_matches_the_linear_loop_path(method):
    cert = certify(tabuada_loop(), settings=CertifySettings(linear_method=method))
    ref = certify_linear(TABUADA, method=method)
    assert cert.certified and ref.certified
    assert cert.taus["plant"] == pytest.approx(ref.tau_star, abs=1e-6)
    assert cert.model["sampler_tau"] == "tau"            # the sampler's tau parameter is not called tau_p
    assert verify_certificate(cert, tabuada_loop()).accepted


def test_requested_tau_below_certified_and_above_exact_limit():
    loop = tabuada_loop()
    star = certify(loop).taus["plant"]
    below = certify(loop, CertificationProblem(taus={"plant": 0.99 * star}))
    assert below.certified and below.taus["plant"] == pytest.approx(0.99 * star)
    exact = exact_periodic_limit(TABUADA)
    above = certify(loop, CertificationProblem(taus={"plant": 1.01 * exact}))
    assert above.status is not CertificateStatus.CERTIFIED


def test_requested_taus_must_name_the_loops_samplers():
    with pytest.raises(ValueError, match="sampler"):
        certify(tabuada_loop(), CertificationProblem(taus={"commander": 0.1}))


@pytest.fixture(scope="module")
def linear_hai():
    spec = MODELS["linear_hai"]
    loop, problem = builtin_problem(spec, spec.config_type())
    return loop, problem, certify(loop, problem, FAST)


def test_linear_hai_certified_with_its_own_tau_names(linear_hai):
    loop, _problem, cert = linear_hai
    assert loop.samplers.tau_names == ("h_status", "h_intervention")
    assert cert.certified and cert.reduction == "dense" and cert.region["global"]   # linear: no remainder
    assert cert.small_gain["product"] < 1 and cert.small_gain["kappa"] > 0
    assert cert.taus["plant"] == cert.taus["commander"] > 1.0
    assert cert.operating_point["residual"] < 1e-10


def test_linear_hai_verified_and_validated(linear_hai):
    loop, problem, cert = linear_hai
    assert verify_builtin(cert).accepted
    rep = validate_certificate(cert, runs=6, horizon=4.0)
    assert rep.passed and len(rep.arcs) == 6


def test_tau_just_below_certified_is_certified(linear_hai):
    loop, problem, cert = linear_hai
    from dataclasses import replace

    t = 0.99 * cert.taus["plant"]
    again = certify(loop, replace(problem, taus={"plant": t, "commander": t}), FAST)
    assert again.certified and again.taus == {"plant": t, "commander": t}


def test_check_mode_keeps_the_models_triggers_and_says_why(linear_hai):
    loop, problem, _cert = linear_hai
    from dataclasses import replace

    out = certify(loop, replace(problem, mode="check", taus={"plant": 0.2, "commander": 0.2}), FAST)
    assert out.status is CertificateStatus.NOT_CERTIFIED and "S-lemma" in out.reason


def test_one_sampler_check_mode_is_refused_with_the_reason():
    out = certify(tabuada_loop(), CertificationProblem(mode="check"))
    assert out.status is CertificateStatus.NOT_CERTIFIED and "(0, tau*]" in out.reason


def test_dense_interval_bound_encloses_the_remainder():
    """|f_k(xi) - A_k xi| <= delta_k |xi_{S_k}| at random points of the box, row by row (hover model)."""
    spec = MODELS["hover_trust"]
    loop, problem = builtin_problem(spec, spec.config_type())
    p = loop.param_values(problem.params)
    oc = offset_coordinates(loop, equilibrium_of(loop, problem, p))
    r = 0.02
    data = dense_blocks(BlockContext(loop, oc, p, r, FAST))
    assert not data.region["global"] and data.region["delta"]
    rng = np.random.default_rng(3)
    sel = [oc.names.index(n) for n in data.region["components"]]
    for name, block in (("plant", data.plant), ("commander", data.commander)):
        rows = list(data.coordinates[name].q_index)
        A = np.hstack([block.F, block.N]) if name == "plant" else np.hstack([block.N, block.F])
        for _ in range(200):
            q = np.zeros(len(oc.names))
            q[sel] = rng.uniform(-r, r, len(sel))
            f = np.asarray(oc.flow(0.0, q, p)).ravel()[rows]
            rem = f - A @ q[sel]
            xi = np.r_[q[rows], q[[i for i in sel if i not in rows]]]      # ordered [xi_i; xi_j]
            bound = np.zeros(len(rows))
            for u in block.uncertain:
                bound[int(np.argmax(u.E[:, 0]))] += u.delta * np.linalg.norm(u.G @ xi)
            assert np.all(np.abs(rem) <= bound + 1e-12)


def test_a_loop_whose_set_is_not_invariant_is_refused_with_a_witness():
    """The paper's example relative to the moving reference: the flow at q = 0 is -c'(t)."""
    spec = MODELS["search_and_rescue"]
    loop, problem = builtin_problem(spec, spec.config_type(), options={"manifold": "reference"})
    out = certify(loop, problem, FAST)
    assert out.status is CertificateStatus.NOT_CERTIFIED and "not invariant" in out.reason
    assert out.witness["flow"] == pytest.approx(-6.0)


def test_the_example_without_hooks_has_a_stored_certificate_that_reverifies():
    """Acceptance: the general pipeline with no model hook certifies the paper's example (dense, over all t);
    tau* 0.756 s with the retry list of Clarabel settings (0.519 s with one attempt per solve)."""
    from hai_analysis.certify import load_certificate

    cert = load_certificate(STORED / "search_and_rescue/forced_no_hooks.json")
    assert cert.certified and cert.model["options"]["hooks"] is False
    assert cert.reduction.startswith("dense") and cert.region["time_varying"]
    assert cert.region["fixed"] == [f"w_p[{k}]" for k in range(10)] and cert.region["copies"] == {"w_p[10]": "e_m[10]"}
    assert cert.taus["plant"] == pytest.approx(0.7560, abs=1e-3) and cert.small_gain["product"] < 1.0
    hooked = load_certificate(STORED / "search_and_rescue/forced.json")
    assert cert.taus["plant"] < hooked.taus["plant"]            # the hooks' bounds are tighter
    report = verify_builtin(cert)
    assert report.accepted, report.message()




@pytest.mark.parametrize("path, certified", [("linear_hai/design.json", True), ("tabuada2007/tight.json", True),
                                             ("tabuada2007/closed-form.json", True),
                                             ("hover_trust/design.json", False)])
def test_stored_certificates_of_the_new_models_reverify(path, certified):
    from hai_analysis.certify import load_certificate

    cert = load_certificate(STORED / path)
    assert cert.certified is certified
    report = verify_builtin(cert)
    assert report.accepted, report.message()


def test_linear_hai_swept_through_the_python_api(tmp_path):
    """Sweeps read the tau parameters from the sampler record: h_status, h_intervention."""
    from hai_analysis.validate import SweepSpec, run_sweep

    spec = SweepSpec.from_dict({"model": {"name": "linear_hai"},
                                "sweep": {"missions": ["cold_start"], "tau": [0.2, 0.6], "horizon": 30.0}})
    table = run_sweep(spec, tmp_path, scheduler="synchronous").table
    assert list(table["tau_plant"]) == [0.2, 0.6] and list(table["tau_commander"]) == [0.2, 0.6]
    assert table["converged"].all() and (table["plant_samples"] > 0).all()
