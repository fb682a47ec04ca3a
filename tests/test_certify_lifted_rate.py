"""The lifted method's maximised decay rate (``rate="max"``, ``_lifted_rate.py``, ``--max-rate``)."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from sampled_map import lifted_claim_gap

from hai_analysis._errors import ParameterError
from hai_analysis.certify import Certificate, LinearLoop, certify_linear, exact_periodic_limit, verify
from hai_analysis.certify.linear._corpus import classic_loops
from hai_analysis.certify.linear._lifted import LIFTED_DECAY_FRACTION
from hai_analysis.certify.linear._lifted_rate import rate_bound
from hai_analysis.cli import main

TAB = classic_loops()["tabuada2007"]
LOOP_FILE = Path(__file__).resolve().parent.parent / "certificates" / "linear" / "tabuada2007.loop.json"
NONNORMAL_13 = Path(__file__).with_name("data") / "nonnormal_13.loop.json"
#: Relative tolerance of the sampled claim check, against ||P|| in the stored coordinates.
CLAIM_RTOL = 1e-9


@pytest.fixture(scope="module")
def half():
    """Tabuada's loop at half its periodic limit, fixed and maximised rate."""
    tau = 0.5 * exact_periodic_limit(TAB)
    return certify_linear(TAB, "lifted", tau=tau), certify_linear(TAB, "lifted", tau=tau, rate="max")


def test_the_maximised_rate_is_much_larger_below_its_bound_and_the_claim_holds(half):
    """eps from 5e-4 to at least 0.5 of the bound 2 alpha = 1/s (no quadratic V decays faster), verified, and
    V(Gamma(h) x) <= (1 - eps h) V(x) at sampled h, independently of the method's code."""
    fixed, best = half
    assert best.certified and verify(best, TAB).accepted and best.constants["rate"] == "max"
    assert fixed.constants["eps"] == pytest.approx(LIFTED_DECAY_FRACTION * 0.5 * rate_bound(TAB), rel=1e-12)
    assert 0.5 * rate_bound(TAB) <= best.constants["eps"] < rate_bound(TAB)
    assert best.tau_star == fixed.tau_star and "maximised" in best.reason
    assert lifted_claim_gap(best, TAB) <= CLAIM_RTOL


def test_a_raised_rate_is_rejected_by_verify(half):
    """The maximised eps is near what this V can prove: 1.1 times it fails a cell LMI."""
    _, best = half
    d = best.to_dict()
    d["constants"]["eps"] *= 1.1
    rep = verify(Certificate.from_dict(d), TAB)
    assert not rep.accepted and any(not c.passed and "cell" in c.name for c in rep.checks)


def test_larger_tau_smaller_rate():
    """The tau-rate trade-off: the maximised rate decreases with tau."""
    ex = exact_periodic_limit(TAB)
    rates = [certify_linear(TAB, "lifted", tau=f * ex, rate="max").constants["eps"] for f in (0.3, 0.9)]
    assert rates[0] > rates[1] > LIFTED_DECAY_FRACTION * 0.5 * rate_bound(TAB)


def test_validation_compares_with_the_maximised_rate(half):
    """Simulated arcs decay at least at the maximised rate (20 arcs)."""
    from hai_analysis.validate import validate_linear_certificate

    _, best = half
    report = validate_linear_certificate(best, TAB, runs=20, seed=4)
    assert report.passed, report.summary()
    assert report.kappa == best.constants["eps"]


def test_validation_reads_every_factor_of_the_similarity():
    """A certificate with a dense factor (r082-n13m1): V is read in x = S x_b with all of S, and passes."""
    from hai_analysis.validate import validate_linear_certificate

    d = json.loads(NONNORMAL_13.read_text())
    loop = LinearLoop(d["A"], d["B"], d["K"], d["C"], name=d["name"])
    cert = certify_linear(loop, "lifted")
    assert cert.certified and "similarity" in cert.constants
    report = validate_linear_certificate(cert, loop, runs=10, seed=1)
    assert report.passed, report.summary()


def test_the_rate_option_is_refused_where_it_does_not_apply():
    with pytest.raises(ParameterError, match="lifted method only"):
        certify_linear(TAB, "tight", rate="max")
    with pytest.raises(ParameterError, match="rate must be one of"):
        certify_linear(TAB, "lifted", rate="fast")


def test_cli_max_rate(tmp_path):
    runner = CliRunner()
    out = tmp_path / "cert.json"
    res = runner.invoke(main, ["certify", str(LOOP_FILE), "--method", "lifted", "--tau", "0.3", "--max-rate",
                               "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["constants"]["rate"] == "max" and "maximised" in res.output
    for args in (["certify", str(LOOP_FILE), "--method", "tight", "--max-rate"], ["certify", "linear_hai", "--max-rate"]):
        bad = tmp_path / "bad.json"
        res = runner.invoke(main, [*args, "--out", str(bad)])
        assert res.exit_code == 2 and "--max-rate" in res.output and not bad.exists(), res.output
    # with no --method a loop file takes the lifted method, so --max-rate applies
    res = runner.invoke(main, ["certify", str(LOOP_FILE), "--tau", "0.3", "--max-rate", "--json"])
    assert res.exit_code == 0 and json.loads(res.output)["method"] == "lifted", res.output
