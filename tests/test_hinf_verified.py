"""Issue 21: ``hinf_norm`` is an upper bound of the H-infinity norm whatever the rounding.

The guarantee the tests rely on: ``hinf_norm`` returns a ``gamma`` for which the bounded-real inequality was
proved on the exact rational matrices of the given floats (a verified Cholesky factorisation, whose error
bound holds for every order of summation, so for every BLAS kernel).  So for every frequency ``w`` the
exact ``sigma_max(G(j w))`` is below it.  The tests check that against a dense frequency sweep of each loop
of ``tests/data`` and of the corpus the other tests use: a point whose double-precision value comes within
its own rounding-error estimate of ``gamma`` is evaluated again in 30-digit arithmetic, because on
ill-conditioned loops the double-precision sweep itself is off by up to 6e-8 (``hinf_reopened_26``: a
swept 5516237.22 whose 30-digit value is 5516236.87).  ``test_the_same_guarantee_under_the_other_blas_kernel``
runs this file again in a subprocess with the other ``OPENBLAS_CORETYPE`` setting (``Haswell`` when it is
unset here, unset when it is set), so one run of the suite covers both kernels the CI machines use.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mpmath
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from hai_analysis._errors import HaiError, ParameterError
from hai_analysis.certify import (LinearLoop, classic_loops, emulation_data, hinf_bound, hinf_norm,
                                  linear_corpus)
from hai_analysis.certify.linear._hinf import balance_diagonal
from hai_analysis.certify.core._status import NumericalError
from hai_analysis.certify.core import UNIT_ROUNDOFF

from scaled_loops import BIG, SMALL, TAB

DATA = Path(__file__).with_name("data")
#: Every linear loop stored in tests/data.
LOOP_FILES = sorted(DATA.glob("*.loop.json"))
#: Relative agreement of the bisection's lower end with the sweep on the corpus (where no inflation is needed).
HINF_REL = 1e-8
#: Agreement of two double-precision sigma_max values on the ill-conditioned loops (the bisection's, the sweep's).
LOWER_REL = 1e-6
#: Digits of the arithmetic that re-evaluates a swept point close to gamma.
MP_DIGITS = 30
#: Factor on the first-order rounding estimate n u cond(jwI - A) of a double-precision sweep value.
SWEEP_ERROR_FACTOR = 10.0
#: At most this many points are re-evaluated per loop (more would mean the estimate is useless: the test fails).
MP_MAX_POINTS = 60


def _load(path: Path) -> LinearLoop:
    d = json.loads(path.read_text())
    return LinearLoop(d["A"], d["B"], d["K"], d["C"], name=d["name"])


HINF_LOOPS = [*(_load(p) for p in LOOP_FILES), *SMALL.values(), TAB, BIG, *classic_loops().values(),
              *linear_corpus(50)]


def _response(A, B, C, w):
    """``sigma_max`` and ``cond(jwI - A)`` in double precision, chunked."""
    n = A.shape[0]
    sig, cond = [], []
    for chunk in np.array_split(np.atleast_1d(w), max(1, len(np.atleast_1d(w)) // 400)):
        M = 1j * chunk[:, None, None] * np.eye(n)[None] - A[None]
        G = C[None] @ np.linalg.solve(M, np.broadcast_to(B.astype(complex), (chunk.size,) + B.shape))
        sig.append(np.linalg.svd(G, compute_uv=False)[:, 0])
        cond.append(np.linalg.cond(M))
    return np.concatenate(sig), np.concatenate(cond)


def pow2_balanced(A, B, C):
    """The realisation in the coordinates of a diagonal balancing rounded to powers of two: the same transfer
    function exactly (every entry is scaled by a power of two), and a far smaller ``cond(jwI - A)``."""
    t = 2.0 ** np.round(np.log2(balance_diagonal(A)))
    return A * (t[None, :] / t[:, None]), B / t[:, None], C * t[None, :]


def sweep(A, B, C, points: int = 3000, refine: int = 3):
    """Dense log-spaced sweep of sigma_max(C (jwI - A)^-1 B) (in power-of-two balanced coordinates), plus a
    bounded scalar maximisation (Brent, in log w) around each of the best ``refine`` local maxima.  Returns
    the frequencies, the double-precision values and their rounding estimates."""
    A, B, C = pow2_balanced(A, B, C)
    lam = np.linalg.eigvals(A)
    mod = np.abs(lam)
    w = np.unique(np.concatenate([[0.0], np.logspace(np.log10(mod.min()) - 3, np.log10(mod.max()) + 3, points),
                                  mod, np.abs(lam.imag)]))
    vals, _ = _response(A, B, C, w)
    peaks = [i for i in range(1, len(w) - 1) if vals[i] >= vals[i - 1] and vals[i] >= vals[i + 1]]
    extra = []
    for i in sorted(peaks, key=lambda k: -vals[k])[:refine]:
        res = minimize_scalar(lambda lw: -_response(A, B, C, np.exp(lw))[0][0],
                              bounds=(math.log(w[i - 1]) if w[i - 1] > 0 else math.log(w[i]) - 30.0,
                                      math.log(w[i + 1])), method="bounded", options={"xatol": 1e-12})
        extra.append(math.exp(res.x))
    w = np.concatenate([w, extra])
    vals, cond = _response(A, B, C, w)
    return w, vals, SWEEP_ERROR_FACTOR * A.shape[0] * UNIT_ROUNDOFF * cond * vals


def exceeds_mp(A, B, C, w: float, gamma: float) -> bool:
    """Whether ``sigma_max(C (jwI - A)^-1 B) >= gamma``, decided in MP_DIGITS-digit arithmetic (the floats taken
    exactly): Gaussian elimination for ``X = (jwI - A)^-1 B``, then a Cholesky factorisation of
    ``gamma^2 I - G^H G``, ``G = C X``, fails at a non-positive pivot iff the inequality fails."""
    mp = mpmath.mp
    with mpmath.workdps(MP_DIGITS):
        n, m = B.shape
        M = [[(1j * mp.mpf(float(w)) if r == c else 0) - mp.mpf(float(A[r, c])) for c in range(n)] for r in range(n)]
        X = [[mp.mpf(float(v)) for v in row] for row in B]
        for k in range(n):                       # elimination with partial pivoting on [M | X]
            piv = max(range(k, n), key=lambda r: abs(M[r][k]))
            M[k], M[piv], X[k], X[piv] = M[piv], M[k], X[piv], X[k]
            for r in range(k + 1, n):
                f = M[r][k] / M[k][k]
                if f:
                    M[r] = [a - f * b for a, b in zip(M[r], M[k])]
                    X[r] = [a - f * b for a, b in zip(X[r], X[k])]
        for k in range(n - 1, -1, -1):
            X[k] = [(X[k][j] - sum(M[k][i] * X[i][j] for i in range(k + 1, n))) / M[k][k] for j in range(m)]
        G = [[sum(mp.mpf(float(C[r, i])) * X[i][j] for i in range(n)) for j in range(m)] for r in range(C.shape[0])]
        g2 = mp.mpf(float(gamma)) ** 2
        H = [[(g2 if i == j else 0) - sum(mp.conj(G[r][i]) * G[r][j] for r in range(len(G))) for j in range(m)]
             for i in range(m)]
        for k in range(m):                       # Cholesky of the Hermitian H
            d = mp.re(H[k][k])
            if d <= 0:
                return True
            for i in range(k + 1, m):
                f = H[i][k] / d
                H[i] = [a - f * b for a, b in zip(H[i], H[k])]
        return False


def realised_above(A, B, C, gamma: float):
    """Sweep points whose exact value is at least ``gamma`` (decided in MP_DIGITS digits where the double value
    cannot decide), and the double-precision sweep's maximum."""
    w, vals, err = sweep(A, B, C)
    undecided = np.flatnonzero(vals + err >= gamma)
    assert undecided.size <= MP_MAX_POINTS, f"{undecided.size} swept points within their rounding of gamma"
    Ab, Bb, Cb = pow2_balanced(A, B, C)
    above = [(float(w[i]), float(vals[i])) for i in undecided if exceeds_mp(Ab, Bb, Cb, w[i], gamma)]
    return above, float(vals.max())


@pytest.mark.parametrize("loop", HINF_LOOPS, ids=lambda lp: lp.name)
def test_hinf_norm_is_above_every_realised_sigma_max(loop):
    acl, be, ch, _ = emulation_data(loop)
    b = hinf_bound(acl, be, ch)
    assert hinf_norm(acl, be, ch) == b.upper
    above, best = realised_above(acl, be, ch, b.upper)
    assert not above, f"realised sigma_max above the proved bound {b.upper!r}: {above}"
    # and it is tight: within its recorded inflation of the bisection, whose lower end (a double-precision
    # sigma_max, like the sweep's) agrees with the sweep to their rounding (2e-7 measured on nonnormal_13)
    assert b.lower <= b.upper and b.upper == pytest.approx(b.bisection_upper * (1 + b.inflation), rel=1e-15)
    assert abs(b.lower - best) / best < LOWER_REL
    assert b.margins[0] > 0 and b.margins[1] > 0


@pytest.mark.parametrize("loop", [*SMALL.values(), TAB, BIG, *linear_corpus(50)], ids=lambda lp: lp.name)
def test_hinf_norm_is_tight_on_the_corpus(loop):
    acl, be, ch, _ = emulation_data(loop)
    b = hinf_bound(acl, be, ch)
    _, best = realised_above(acl, be, ch, b.upper)
    assert b.inflation <= 1e-9
    assert (b.upper - best) / best < HINF_REL


def test_ill_conditioned_loops_are_proved_with_their_inflation_recorded():
    # the 26-state loop whose bisection ends 6e-8 apart under two kernels: the proof needs gamma 1e-3 above it
    loop = _load(DATA / "hinf_reopened_26.loop.json")
    acl, be, ch, _ = emulation_data(loop)
    b = hinf_bound(acl, be, ch)
    assert 0.0 < b.inflation <= 1e-2 and b.attempts > 1
    assert "exact rational" in b.method and "Rump" in b.method
    # the peak the double sweep finds is real: its 30-digit value lies between lower (1 - 1e-6) and upper
    w, vals, _ = sweep(acl, be, ch)
    peak = float(w[np.argmax(vals)])
    Ab, Bb, Cb = pow2_balanced(acl, be, ch)
    assert exceeds_mp(Ab, Bb, Cb, peak, b.lower * (1 - 1e-6)) and not exceeds_mp(Ab, Bb, Cb, peak, b.upper)


def test_a_bound_below_the_norm_is_never_proved():
    from hai_analysis.certify.linear._hinf_verify import _Normalised, _candidate, _check
    from hai_analysis.certify.linear._hinf import balance_diagonal

    acl, be, ch, _ = emulation_data(TAB)
    D = np.zeros((ch.shape[0], be.shape[1]))
    true = hinf_bound(acl, be, ch).lower
    for gamma in (true * (1 - 1e-6), true * 0.5):
        n = _Normalised(acl, be, ch, D, gamma, balance_diagonal(acl))
        X = _candidate(n, 1e-12)
        if X is None:
            continue
        pq, pn = _check(acl, be, ch, D, n.q_original(X), gamma)
        assert not (pq.proved and pn.proved)


def test_hinf_of_the_issue_example_and_its_invariances():
    A = np.array([[-1.0, 1e8], [0.0, -2.0]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    # G(s) = 1e8 / ((s + 1)(s + 2)): peak at w = 0, 5e7 (relative 1e-9)
    assert hinf_norm(A, B, C) == pytest.approx(5e7, rel=1e-9)
    assert hinf_norm(A, B, C) >= 5e7
    acl, be, ch, _ = emulation_data(TAB)
    ref = hinf_norm(acl, be, ch)
    assert ref == pytest.approx(7.25616, abs=1e-4)
    for s in (1e8, 1e-8, 0.1):            # time scaling: A, B -> s A, s B
        assert hinf_norm(s * acl, s * be, ch) == pytest.approx(ref, rel=1e-9)
    for k in (1e-12, 1e12):               # amplitude: the norm scales with |B|
        assert hinf_norm(acl, k * be, ch) == pytest.approx(k * ref, rel=1e-9)
    T = np.diag([1.0, 1e6])
    Ti = np.diag([1.0, 1e-6])
    assert hinf_norm(Ti @ acl @ T, Ti @ be, ch @ T) == pytest.approx(ref, rel=1e-9)


def test_constant_transfer_and_feedthrough():
    # B = 0: G = D; the bound is sigma_max(D) with its rounding allowance
    D = np.array([[3.0, 0.0], [0.0, -4.0]])
    b = hinf_bound([[-1.0]], [[0.0, 0.0]], [[1.0], [0.0]], D)
    assert 4.0 <= b.upper <= 4.0 * (1 + 1e-11)
    # with feedthrough: G(s) = 1/(s + 1) + 1 peaks at w = 0 with 2
    g = hinf_norm([[-1.0]], [[1.0]], [[1.0]], [[1.0]])
    assert 2.0 <= g <= 2.0 * (1 + 1e-8)


def test_hinf_errors_are_not_bad_input():
    with pytest.raises(ParameterError, match="Hurwitz"):        # not Hurwitz: misuse, as before
        hinf_norm([[1.0]], [[1.0]], [[1.0]])
    with pytest.raises(NumericalError):
        hinf_norm([[-1.0, np.inf], [0.0, -2.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    assert not issubclass(NumericalError, (HaiError, ValueError))


def _blas(env) -> list[str]:
    code = ("import numpy, scipy.linalg; from threadpoolctl import threadpool_info; "
            "print(sorted({i.get('architecture', '?') for i in threadpool_info() if i['user_api'] == 'blas'}))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.replace("'", '"'))


def test_the_same_guarantee_under_the_other_blas_kernel():
    env = dict(os.environ)
    if env.get("OPENBLAS_CORETYPE"):
        env.pop("OPENBLAS_CORETYPE")
        env.pop("OPENBLAS_L2_SIZE", None)
        other = "unset"
    else:
        env["OPENBLAS_CORETYPE"] = "Haswell"
        other = "Haswell"
    kernels = _blas(env)
    if other == "Haswell":
        assert kernels == ["Haswell"], kernels
    proc = subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-q", "-p", "no:cacheprovider",
                           str(Path(__file__)), "-k", "not other_blas_kernel"],
                          env=env, capture_output=True, text=True, cwd=Path(__file__).parent.parent)
    tail = proc.stdout[-2000:]
    assert proc.returncode == 0, f"OPENBLAS_CORETYPE {other} (kernel {kernels}):\n{tail}"
    assert " passed" in tail and "failed" not in tail, tail
