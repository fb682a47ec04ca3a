"""Validation of the shipped certificates on simulated arcs, and wrong certificates caught."""

import dataclasses
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from hai_analysis import ParameterError
from hai_analysis.certify import SmallGainCertificate
from hai_analysis.validate import validate_certificate
from hai_analysis.validate import falsify_certificate

matplotlib.use("Agg")
STORED = Path(__file__).resolve().parent.parent / "certificates" / "search_and_rescue"
ARCS_IN_TESTS = 24   # the documented full run uses 1000 arcs per certificate (README)


@pytest.fixture(scope="module")
def forced():
    return SmallGainCertificate.load(STORED / "forced.json")


@pytest.mark.parametrize("name", ["forced.json", "feedforward_reference.json"])
def test_shipped_certificates_pass_on_arcs(name):
    """U non-increasing on flows and at jumps, U(t) <= U(0) e^{-kappa t}, sandwich, region, dwell time:
    on every arc, for the trigger, periodic and random-period patterns and both jump orders."""
    cert = SmallGainCertificate.load(STORED / name)
    rep = validate_certificate(cert, runs=ARCS_IN_TESTS, seed=3)
    assert rep.passed, rep.summary()
    counts = rep.counts()
    assert all(v["passed"] == ARCS_IN_TESTS for v in counts.values())
    assert {a.pattern for a in rep.arcs} == {"trigger", "periodic", "random"}
    assert {a.jump_order for a in rep.arcs} == {"plant-first", "commander-first"}
    assert rep.decrease_rates()["slowest"] <= -rep.kappa + 1e-9
    df = rep.to_pandas()
    assert len(df) == ARCS_IN_TESTS and {"margin_flow", "failed_rate"} <= set(df.columns)
    assert rep.plot()["arcs"]


def test_tau_above_the_boundary_is_caught_with_witness(forced):
    """tau* = 3 s lies above the empirical boundary (about 1.2-1.6 s): U increases along flows."""
    bad = dataclasses.replace(forced, taus={"plant": 3.0, "commander": 3.0})
    rep = validate_certificate(bad, runs=6, seed=0, patterns=("periodic", "random"))
    assert not rep.passed
    fail = rep.failures()[0]
    assert fail["check"] == "flow" and len(fail["z"]) == 47 and fail["t"] > 0
    assert falsify_certificate(bad, budget=8)["broken"]


#: Edits that break U (the plant's: rho weighted 25 times, caught by the flow check at t = 3 s; in the
#: certificate's mean-offset units a factor 5 is still a Lyapunov function on these 6 arcs).
@pytest.mark.parametrize("block, entry, factor", [("commander", (2, 2), 0.2), ("plant", (0, 0), 25.0)])
def test_edited_matrix_with_unchanged_fingerprint_is_caught(forced, block, entry, factor):
    """The model fingerprint stays valid (only P changed); simulation shows U is not a Lyapunov function."""
    P = [np.array(M) for M in forced.blocks[block]["P"]]
    for M in P:
        M[entry] *= factor
    bad = dataclasses.replace(forced, blocks={**forced.blocks, block: {**forced.blocks[block], "P": P}})
    assert bad.fingerprint == forced.fingerprint
    rep = validate_certificate(bad, runs=6, seed=0)
    assert not rep.passed and rep.failures()


def test_falsification_reports_best_attempt(forced):
    res = falsify_certificate(forced, budget=6, seed=1)
    assert not res["broken"] and res["evaluations"] == 6
    assert 0 < res["taus"]["plant"] <= forced.tau_p_star and len(res["z0"]) == 47


def test_negative_certificate_cannot_be_validated():
    with pytest.raises(ParameterError, match="only a certified certificate"):
        validate_certificate(SmallGainCertificate.load(STORED / "reference.json"), runs=1)


def test_arc_that_ends_early_fails_the_complete_check(forced):
    """An arc stopped by the jump limit is not a pass on the part that exists."""
    from hai_analysis.simulate import SimulationSettings, Simulator
    from hai_analysis.validate._cert_loops import context_for
    from hai_analysis.validate._cert_validation import _check_arc

    c = context_for(forced)
    sim = Simulator(c.periodic_loop.hybrid, SimulationSettings(max_jumps=2))
    z0 = c.initial_state(np.random.default_rng(0))
    traj = sim.run(z0, (0.0, 8.0), params=c.params_with(forced.taus))
    res = _check_arc(c, 0, "periodic", 0, dict(forced.taus), traj)
    assert traj.termination.name == "MAX_JUMPS" and res.failed["complete"]


LINEAR = STORED.parent / "linear"


@pytest.mark.parametrize("loop_name", ["tabuada2007", "zhang2001"])
@pytest.mark.parametrize("method", ["closed-form", "tight"])
def test_shipped_linear_certificates_pass_on_arcs(loop_name, method):
    """Intervals in (0, tau*]: U monotone on flows and at samples (and the tight method's rate)."""
    from hai_analysis.certify import Certificate, LinearLoop
    from hai_analysis.validate import validate_linear_certificate

    loop = LinearLoop.from_file(LINEAR / f"{loop_name}.loop.json")
    rep = validate_linear_certificate(Certificate.load(LINEAR / f"{loop_name}.{method}.json"), loop, runs=8)
    assert rep.passed, rep.summary()


def test_linear_tau_above_the_exact_limit_is_caught():
    """tau* = 0.9 s exceeds the exact periodic limit 0.5949 s of the check-value loop."""
    from hai_analysis.certify import Certificate, LinearLoop
    from hai_analysis.validate import validate_linear_certificate

    loop = LinearLoop.from_file(LINEAR / "tabuada2007.loop.json")
    cert = Certificate.load(LINEAR / "tabuada2007.tight.json")
    rep = validate_linear_certificate(dataclasses.replace(cert, tau_star=0.9), loop, runs=4)
    assert not rep.passed and rep.counts()["flow"]["failed"] == 4 and rep.failures()[0]["z"]


def test_summary_prints_no_negative_zero_and_decay_rates_as_positive_numbers():
    """A passed check with margin -0.0 reads +0.000e+00; the certified and observed rates are decay rates."""
    from hai_analysis.validate._validation_report import CHECKS, ArcResult, ValidationReport

    arc = ArcResult(0, "random", "plant_first", 0.5, 0.5, "horizon", 3, 1.0, float(np.exp(-2.0)), -0.2,
                    {k: -0.0 for k in CHECKS}, {k: False for k in CHECKS}, {})
    text = ValidationReport((arc,), 0.0008, {"label": "x"}, 0.5, 0.5, 10.0, 0).summary()
    assert "-0.000e+00" not in text and "worst margin +0.000e+00" in text
    assert "certified at least 0.0008/s" in text and "observed median 0.2/s" in text and "-0." not in text
