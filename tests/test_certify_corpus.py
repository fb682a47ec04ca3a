"""Soundness on a corpus subset: every certified tau* stays below the exact periodic limit."""

import numpy as np
import pytest

from hai_analysis.certify import (certify_linear, exact_periodic_limit, linear_corpus, tight_feasible,
                                  verify)

#: Subset kept small so the suite stays fast; benchmarks/tightness_table.py runs the full corpus.
SUBSET = linear_corpus(4, seed=7)
SMALL = [lp for lp in SUBSET if lp.n_states <= 4]


def test_corpus_is_seeded_and_stable():
    a, b = linear_corpus(5, seed=3), linear_corpus(5, seed=3)
    assert [x.fingerprint() for x in a] == [y.fingerprint() for y in b]
    for lp in a:
        assert 2 <= lp.n_states <= 8
        assert np.max(np.linalg.eigvals(lp.closed_loop_matrix).real) < 0


@pytest.mark.parametrize("loop", SUBSET, ids=lambda lp: lp.name)
def test_closed_form_below_exact(loop):
    cert = certify_linear(loop, "closed-form")
    assert cert.certified, cert.reason
    assert cert.tau_star < exact_periodic_limit(loop)


@pytest.mark.slow
@pytest.mark.parametrize("loop", SMALL, ids=lambda lp: lp.name)
def test_tight_below_exact_and_verified(loop):
    cert = certify_linear(loop, "tight")
    assert cert.certified, cert.reason
    assert cert.tau_star <= exact_periodic_limit(loop)
    assert verify(cert, loop).accepted


def test_tight_certifies_smaller_tau_when_it_certifies_larger():
    # monotonicity of the certified class: intervals in (0, tau] shrink with tau
    loop = SUBSET[0]
    h = exact_periodic_limit(loop)
    assert tight_feasible(loop, 0.5 * h).status.name == "CERTIFIED"
    assert tight_feasible(loop, 0.25 * h).status.name == "CERTIFIED"


def test_closed_form_sound_on_the_full_corpus():
    """All 50 seeded loops plus the classic ones: every certified closed-form tau* is below the exact
    periodic limit (the tight method on the same corpus: benchmarks/tightness_table.py --n 50)."""
    corpus = linear_corpus(50)
    assert len(corpus) >= 52
    certified = 0
    for loop in corpus:
        cert = certify_linear(loop, "closed-form")
        if cert.certified:
            certified += 1
            assert cert.tau_star < exact_periodic_limit(loop), loop.name
    assert certified >= 45
