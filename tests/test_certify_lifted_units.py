"""The lifted method's stored time unit and factored similarity (``_lifted_coords.py``).

A time-scaled copy ``A, B -> s A, s B`` of a loop has periodic limit ``tau / s`` and, in the time unit of
its own ``tau``, the same LMIs as the base loop up to a power of two; a coordinate-scaled copy
``x = T x~`` needs only the dense factor within the condition limit, the diagonal factors may be anything.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from sampled_map import lifted_claim_gap

from hai_analysis.certify import Certificate, LinearLoop, certify_linear, exact_periodic_limit, verify
from hai_analysis.certify.linear._corpus import classic_loops
from hai_analysis.certify.linear._lifted_coords import (LIFTED_MAX_SIMILARITY_COND, LiftedCoordinates, balanced_data,
                                                 lifted_coordinates, time_unit)

CLASSIC = classic_loops()
NONNORMAL_13 = Path(__file__).with_name("data") / "nonnormal_13.loop.json"
#: Relative tolerance of the sampled claim check, against ||P|| in the stored coordinates (rounding of expm and
#: of the factors of S in the test itself; lambda_min(P) / ||P|| is at least 1e-6 on these loops).
CLAIM_RTOL = 1e-9


def test_time_unit_is_the_nearest_power_of_two():
    assert time_unit(1.0) == 1.0 and time_unit(0.75) == 1.0 and time_unit(0.7) == 0.5
    assert time_unit(3e-7) == 2.0 ** -22 and time_unit(8e4) == 2.0 ** 16
    assert time_unit(0.0) == 1.0 and time_unit(np.inf) == 1.0


@pytest.mark.parametrize("s", [1e6, 1e-6])
def test_a_time_scaled_loop_is_certified_like_its_base(s):
    """Tabuada's loop with A, B -> s A, s B: tau* / limit is the base loop's (to 1e-3), the stored unit is a
    power of two within a factor 2 of tau*, verify accepts, and the claim holds in the loop's own time
    (eps per second: s times the base loop's)."""
    base = CLASSIC["tabuada2007"]
    loop = LinearLoop(s * base.A, s * base.B, base.K, base.C, name=f"tabuada-t{s:g}")
    ref, cert = certify_linear(base, "lifted"), certify_linear(loop, "lifted")
    assert cert.certified and verify(cert, loop).accepted
    assert cert.tau_star / exact_periodic_limit(loop) == pytest.approx(ref.tau_star / exact_periodic_limit(base),
                                                                       rel=1e-3)
    u = cert.constants["time_unit"]
    assert np.log2(u) == round(np.log2(u)) and 0.5 <= cert.tau_star / u <= 2.0
    assert cert.constants["eps"] == pytest.approx(s * ref.constants["eps"], rel=1e-3)
    assert lifted_claim_gap(cert, loop) <= CLAIM_RTOL


def test_an_edited_time_unit_is_rejected():
    """A unit that is not a power of two fails the data check by name; another power of two changes every
    cell LMI (and the cover), so a check fails."""
    base = CLASSIC["tabuada2007"]
    loop = LinearLoop(1e6 * base.A, 1e6 * base.B, base.K, base.C)
    d = certify_linear(loop, "lifted").to_dict()
    u = d["constants"]["time_unit"]
    d["constants"]["time_unit"] = 3 * u
    rep = verify(Certificate.from_dict(d), loop)
    bad = [c for c in rep.checks if not c.passed]
    assert not rep.accepted and bad[0].name == "lifted data shapes" and "power of two" in bad[0].witness
    for v in (2 * u, u / 2):
        d["constants"]["time_unit"] = v
        rep = verify(Certificate.from_dict(d), loop)
        assert not rep.accepted and any(not c.passed and ("cell" in c.name or "cover" in c.name)
                                        for c in rep.checks)


@pytest.fixture(scope="module")
def scaled_nonnormal():
    """``r082-n13m1`` (needs a dense factor) in coordinates ``x = T x~``, ``T`` diagonal of condition 1e6."""
    d = json.loads(NONNORMAL_13.read_text())
    loop = LinearLoop(d["A"], d["B"], d["K"], d["C"], name=d["name"])
    t = 10.0 ** np.random.default_rng(5).permutation(np.linspace(-3.0, 3.0, loop.n_states))
    Ti = np.diag(1.0 / t)
    scaled = LinearLoop(Ti @ loop.A @ np.diag(t), Ti @ loop.B, loop.K, loop.C @ np.diag(t), name="r082-coord-1e6")
    return scaled, certify_linear(scaled, "lifted")


def test_a_coordinate_scaled_loop_needs_only_the_dense_factor_within_the_limit(scaled_nonnormal):
    """The whole S is worse conditioned than the limit, its dense factor is not; certified near the limit,
    verified, and the claim holds."""
    loop, cert = scaled_nonnormal
    assert cert.certified and verify(cert, loop).accepted
    assert 0.99 * exact_periodic_limit(loop) <= cert.tau_star <= exact_periodic_limit(loop)
    coords = LiftedCoordinates.from_constants(cert.constants, loop.n_states)
    assert coords.dense is not None and np.linalg.cond(coords.dense) <= LIFTED_MAX_SIMILARITY_COND
    assert np.linalg.cond(coords.matrix) > LIFTED_MAX_SIMILARITY_COND
    assert lifted_claim_gap(cert, loop) <= CLAIM_RTOL


def test_edited_diagonal_factors_are_rejected(scaled_nonnormal):
    loop, cert = scaled_nonnormal
    d = cert.to_dict()
    for key in ("balance", "balance_right"):
        e = json.loads(json.dumps(d))
        v = np.array(e["constants"][key])
        v[1] *= 1.5
        e["constants"][key] = v.tolist()
        rep = verify(Certificate.from_dict(e), loop)
        assert not rep.accepted and any(not c.passed and "cell" in c.name for c in rep.checks), key
        e["constants"][key] = (-v).tolist()
        rep = verify(Certificate.from_dict(e), loop)
        bad = [c for c in rep.checks if not c.passed]
        assert not rep.accepted and bad[0].name == "lifted data shapes" and key in bad[0].witness


def test_earlier_certificate_forms_are_read_as_before():
    """``balance`` alone (a diagonal) and ``similarity`` alone (the whole S) in unit time."""
    n = 3
    c = LiftedCoordinates.from_constants({"balance": [1.0, 2.0, 4.0]}, n)
    assert c.dense is None and c.right is None and c.unit == 1.0
    assert np.array_equal(c.matrix, np.diag([1.0, 2.0, 4.0]))
    S = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.2], [0.0, 0.0, 1.0]])
    c = LiftedCoordinates.from_constants({"similarity": S.tolist()}, n)
    assert np.array_equal(c.matrix, S) and c.unit == 1.0
    with pytest.raises(ValueError, match="condition number"):
        LiftedCoordinates.from_constants({"similarity": np.diag([1.0, 1.0, 1e-9]).tolist()}, n)


def test_the_transformed_matrices_are_the_similarity_in_the_unit():
    """balanced_data is u S^-1 A S for S = diag(left) D diag(right), factor by factor."""
    loop = CLASSIC["zhang2001"]
    for coords in lifted_coordinates(loop, unit=0.25):
        A_b, Acl_b, _ = balanced_data(loop, coords)
        S = coords.matrix
        assert np.allclose(A_b, 0.25 * np.linalg.solve(S, loop.A @ S), rtol=1e-10, atol=1e-12)
        assert np.allclose(Acl_b, 0.25 * np.linalg.solve(S, loop.closed_loop_matrix @ S), rtol=1e-10, atol=1e-12)


def test_a_dense_factor_of_extreme_size_is_the_same_similarity(scaled_nonnormal):
    """S and 2^-1020 S are the same change of coordinates: verify normalises the dense factor by a power of
    two before forming D^-1 M D, so nothing underflows and the certificate is still accepted."""
    loop, cert = scaled_nonnormal
    d = cert.to_dict()
    d["constants"]["similarity"] = np.ldexp(np.array(d["constants"]["similarity"]), -1020).tolist()
    assert verify(Certificate.from_dict(d), loop).accepted


def test_a_time_unit_that_underflows_the_matrices_is_rejected(scaled_nonnormal):
    """u = 2^-1070 makes u A subnormal, so u A is not exact: forming the LMI data refuses by name, and verify
    rejects such a certificate (here also by its cover check: tau / u overflows)."""
    loop, cert = scaled_nonnormal
    coords = LiftedCoordinates.from_constants(cert.constants, loop.n_states)
    with pytest.raises(ValueError, match="under- or overflows"):
        balanced_data(loop, replace(coords, unit=2.0 ** -1070))
    d = cert.to_dict()
    d["constants"]["time_unit"] = 2.0 ** -1070
    assert not verify(Certificate.from_dict(d), loop).accepted

