"""H-infinity norm by Hamiltonian bisection (Boyd, Balakrishnan, Kabamba 1989), scale-invariant.

The norm is invariant under a state similarity (``A -> T^-1 A T``, ``B -> T^-1 B``, ``C -> C T``)
and under time scaling (``A, B -> s A, s B``), and scales with ``|B| |C|``.  :func:`hinf_norm`
uses all three: it balances ``A`` by a diagonal similarity (:func:`balance_diagonal`), divides ``A`` by its
norm and ``B``, ``C`` by theirs, computes the norm of that normalised realisation and scales back.
So the numbers it sees are of order one whatever the units of the loop.

Bisection on ``g`` (normalised): ``g`` is below the norm iff ``H(g)`` has an eigenvalue on the
imaginary axis.  The test is decided in two steps:

1. *candidates*: eigenvalues with ``|Re l| <= IMAG_AXIS_TOL |l| + IMAG_AXIS_COND n eps ||H|| kappa(l)``
   (``kappa`` = the eigenvalue's condition number, from the left and right eigenvectors), i.e.
   relative to the eigenvalue's own magnitude and to how far rounding can move it;
2. *confirmation*: ``sigma_max(G(j w))`` is evaluated at the candidates' frequencies and at the
   midpoints between consecutive ones (Bruinsma–Steinbuch).  A value ``>= g`` proves ``g <= ||G||``
   and is itself a lower bound (the bisection's lower end jumps to it); no confirmed candidate means
   ``g`` is above the norm.

The bisection's upper end is then **proved** an upper bound (or raised until it is) by
:func:`~hai_analysis.certify.linear._hinf_verify.verified_hinf_upper`: the bounded-real inequality at that
``gamma``, checked on the exact rational matrices of the given floats.  That is what :func:`hinf_norm`
returns, so it is an upper bound of the norm whatever the rounding of the bisection (which depends on
the BLAS kernel for ill-conditioned loops); :func:`hinf_bound` returns the record of how it was proved.

The lower end is always a realised value ``sigma_max(G(j w))`` and the upper bracket starts at
``HINF_BRACKET_FACTOR`` times a frequency-sweep estimate, so nothing can overflow.  A realised value above
an upper end whose axis test found no crossing (a missed, ill-conditioned candidate: a 26-state loop of the
completeness corpus) brackets again from that value, at most ``HINF_MAX_REOPENINGS`` times; a bracket that still
fails after ``HINF_MAX_DOUBLINGS`` doublings, or a bisection that does not converge, raises
:class:`~hai_analysis.certify.core._status.NumericalError`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eig, matrix_balance

from ..._errors import ParameterError
from ._freqresp import sigma_max
from ._hinf_verify import HinfBound, verified_hinf_upper
from ..core._status import NumericalError

__all__ = ["hinf_norm", "hinf_bound", "normalised_realisation", "sigma_max", "balance_diagonal"]

#: Osborne sweeps refining matrix_balance's powers of two (stop earlier when no factor moves by BALANCE_TOL).
BALANCE_SWEEPS = 50
BALANCE_TOL = 1e-15
#: Relative width at which the bisection stops.
HINF_REL_TOL = 1e-10
#: A Hamiltonian eigenvalue with |Re| below this times its modulus is a candidate for the imaginary axis.
IMAG_AXIS_TOL = 1e-6
#: ... or with |Re| below this many times its first-order rounding perturbation ``n eps ||H|| kappa``.
IMAG_AXIS_COND = 100.0
#: Points of the log-spaced frequency sweep that gives the first lower bound.
HINF_SWEEP_POINTS = 200
#: The first upper bracket is this factor times the sweep's lower bound.
HINF_BRACKET_FACTOR = 2.0
#: The upper bracket is doubled at most this many times.
HINF_MAX_DOUBLINGS = 60
#: A realised value above a crossing-free bracket (a missed candidate) re-brackets at most this many times.
HINF_MAX_REOPENINGS = 5
#: Relative allowance on sigma_max(D) when G = D is constant (B or C zero): far above an SVD's rounding.
CONSTANT_GAIN_REL = 1e-12
#: Where the proof ladder starts, relative to |B||C|/a, when every sampled sigma_max is zero.
ZERO_GAIN_START = 1e-12
#: Hard cap on bisection iterations (the interval halves at least every iteration: ~35 are needed).
HINF_MAX_ITER = 200


def balance_diagonal(M: np.ndarray) -> np.ndarray:
    """Diagonal ``t`` with ``diag(t)^-1 M diag(t)`` balanced (equal off-diagonal row and column 2-norms).

    Starts from :func:`scipy.linalg.matrix_balance` (powers of two) and refines it with Osborne sweeps
    without the radix restriction.  For an irreducible ``M`` the balanced matrix is unique, so two
    matrices related by **any** diagonal similarity (not only powers of two) give the same balanced
    matrix up to rounding; for a reducible one the sweeps stop after ``BALANCE_SWEEPS``.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    if n == 0:
        return np.ones(0)
    _, (t, _) = matrix_balance(M, permute=False, separate=True)
    t = np.asarray(t, dtype=float).copy()
    Bal = M * (t[None, :] / t[:, None])
    off = ~np.eye(n, dtype=bool)
    for _ in range(BALANCE_SWEEPS):
        worst = 0.0
        for i in range(n):
            c = np.linalg.norm(Bal[off[:, i], i])
            r = np.linalg.norm(Bal[i, off[i, :]])
            if c > 0 and r > 0 and np.isfinite(c) and np.isfinite(r):
                f = np.sqrt(r / c)
                Bal[i, :] /= f
                Bal[:, i] *= f
                t[i] *= f
                worst = max(worst, abs(np.log(f)))
        if worst < BALANCE_TOL:
            break
    return t / np.exp(np.mean(np.log(t)))


def normalised_realisation(A, B, C):
    """Balanced, normalised realisation: ``A = a T An T^-1``, ``B = b T Bn``, ``C = c Cn T^-1``.

    ``T = diag(t)`` from :func:`balance_diagonal` (``T^-1 A T`` balanced), ``a`` the spectral
    radius of ``A`` (the fastest mode: the time unit), ``b = ||T^-1 B||_2``, ``c = ||C T||_2`` (each
    replaced by 1 when zero).  The spectral radius rather than ``||T^-1 A T||`` keeps the slowest modes
    of a strongly non-normal ``A`` away from zero, which the strict bounded-real SDP needs.
    Returns ``(t, a, b, c, An, Bn, Cn)``.  The transfer function is ``G(s) = (c b / a) Gn(s / a)``,
    so ``||G||_inf = (c b / a) ||Gn||_inf``.
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        raise NumericalError("normalised_realisation: non-finite state-space data")
    t = balance_diagonal(A)
    Ab = A * (t[None, :] / t[:, None])
    Bb = B / t[:, None]
    Cb = C * t[None, :]
    a = float(np.max(np.abs(np.linalg.eigvals(Ab)))) if Ab.size else 0.0
    b, c = (float(np.linalg.norm(M, 2)) if M.size else 0.0 for M in (Bb, Cb))
    a, b, c = (v if v > 0 and np.isfinite(v) else 1.0 for v in (a, b, c))
    return t, a, b, c, Ab / a, Bb / b, Cb / c


class _Hamiltonian:
    """Normalised data and the crossing test of the bisection."""

    def __init__(self, A, B, C, D):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.n, self.m, self.p = A.shape[0], B.shape[1], C.shape[0]

    def matrix(self, g: float) -> np.ndarray:
        """``diag(I, g I)^-1 H(g) diag(I, g I)``: similar to BBK's Hamiltonian, blocks of comparable size."""
        A, B, C, D = self.A, self.B, self.C, self.D
        R = g * g * np.eye(self.m) - D.T @ D
        Ri = np.linalg.inv(R)
        Ah = A + B @ Ri @ D.T @ C
        return np.block([[Ah, g * (B @ Ri @ B.T)],
                         [-(C.T @ (np.eye(self.p) + D @ Ri @ D.T) @ C) / g, -Ah.T]])

    def crossing(self, g: float) -> float:
        """Largest ``sigma_max`` at the confirmed candidate frequencies (0.0 when there is none)."""
        H = self.matrix(g)
        if not np.all(np.isfinite(H)):
            raise NumericalError(f"hinf_norm: non-finite Hamiltonian at gamma = {g:.6g} (normalised)")
        lam, vl, vr = eig(H, left=True, right=True)
        if not np.all(np.isfinite(lam)):
            raise NumericalError("hinf_norm: Hamiltonian eigenvalues are not finite")
        s = np.abs(np.sum(vl.conj() * vr, axis=0)) / (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0))
        kappa = 1.0 / np.maximum(s, np.finfo(float).tiny)
        pert = IMAG_AXIS_COND * H.shape[0] * np.finfo(float).eps * np.linalg.norm(H, 2) * kappa
        cand = np.abs(lam.real) <= IMAG_AXIS_TOL * np.abs(lam) + pert
        if not np.any(cand):
            return 0.0
        w = np.sort(np.concatenate([lam[cand].imag, -lam[cand].imag]))
        pts = np.unique(np.abs(np.concatenate([w, 0.5 * (w[1:] + w[:-1])])))
        return float(np.max(sigma_max(self.A, self.B, self.C, self.D, pts)))


def hinf_norm(A, B, C, D=None) -> float:
    """Proved upper bound of the H-infinity norm of ``(A, B, C, D)`` for Hurwitz ``A``, tight to the bisection.

    Bisection on ``g``: ``g`` exceeds the norm iff the Hamiltonian ``H(g)`` has
    no eigenvalue on the imaginary axis (``g > sigma_max(D)``); see the module
    docstring for the balancing, the normalisation and the axis test.  The bisection's upper end is
    then proved (the bounded-real inequality, checked exactly) or raised until it is: ``hinf_bound(...).upper``.

    Parameters
    ----------
    A, B, C : array_like
        State-space data, ``A`` Hurwitz.
    D : array_like, optional
        Feedthrough (zero if omitted).

    Returns
    -------
    float
        ``gamma`` with ``||G||_inf < gamma`` proved; within ``HINF_REL_TOL`` of the bisection's realised lower
        end on well-conditioned loops (the inflation a proof needed is ``hinf_bound(...).inflation``).

    Raises
    ------
    ParameterError
        ``A`` is not Hurwitz (the norm is infinite, or undefined for poles on the axis): stabilise first.
    NumericalError
        A linear-algebra routine failed, a value is not finite, the bracket / bisection did not close, or
        no upper bound could be proved.

    Examples
    --------
    >>> import numpy as np
    >>> acl = np.array([[0., 1.], [-1., -1.]]); bk = np.array([[0., 0.], [1., -4.]])
    >>> round(hinf_norm(acl, bk, acl), 5)
    7.25616
    >>> s = 1e8   # time scaling leaves the norm unchanged
    >>> round(hinf_norm(s * acl, s * bk, acl), 5)
    7.25616
    """
    return hinf_bound(A, B, C, D).upper


def hinf_bound(A, B, C, D=None):
    """The proved upper bound of :func:`hinf_norm` with its record (:class:`~._hinf_verify.HinfBound`).

    ``upper`` is proved; ``lower`` (a floating-point ``sigma_max`` value) and ``bisection_upper`` are
    informational; ``inflation`` says how far above the bisection the proof had to go.
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(np.asarray(D, dtype=float))
    try:
        return _hinf(A, B, C, D)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(f"hinf_norm: linear algebra failed ({exc})") from None


def _upper_bracket(ham: _Hamiltonian, lo: float, hi: float) -> tuple[float, float]:
    """``(lo, hi)`` with ``hi`` free of confirmed crossings, doubling ``hi`` from a realised lower bound."""
    for _ in range(HINF_MAX_DOUBLINGS):
        found = ham.crossing(hi)
        if found < hi:
            return lo, hi
        lo = found
        hi = 2.0 * lo
    raise NumericalError(f"hinf_norm: no upper bracket after {HINF_MAX_DOUBLINGS} doublings of the "
                         f"sweep estimate (normalised gamma {hi:.3e})")


def _hinf(A, B, C, D) -> HinfBound:
    t, a, b, c, An, Bn, Cn = normalised_realisation(A, B, C)
    if not np.all(np.isfinite(D)):
        raise NumericalError("hinf_norm: non-finite feedthrough D")
    scale = c * b / a
    Dn = D / scale
    ev = np.linalg.eigvals(An) if An.size else np.zeros(0)
    if ev.size and np.max(ev.real) >= 0:
        raise ParameterError("hinf_norm needs a Hurwitz A (the norm is infinite otherwise); stabilise the loop first")
    sig_d = float(np.linalg.norm(Dn, 2)) if Dn.size else 0.0
    if An.shape[0] == 0 or not np.any(Bn) or not np.any(Cn):
        # G = D, a constant: sigma_max(D) from a backward-stable SVD, plus an allowance for its rounding
        sig = float(np.linalg.norm(D, 2)) if D.size else 0.0
        value = sig * (1.0 + CONSTANT_GAIN_REL)
        return HinfBound(value, sig, sig, CONSTANT_GAIN_REL if sig else 0.0, (math.inf, math.inf), 0,
                         "G = D is constant: sigma_max(D) (SVD) with a relative allowance of "
                         f"{CONSTANT_GAIN_REL:g} for its rounding")
    # lower bound: a log-spaced sweep over the range of the poles' moduli, plus 0 and the poles themselves
    mod = np.abs(ev)
    grid = np.logspace(np.log10(mod.min()) - 2.0, np.log10(mod.max()) + 1.0, HINF_SWEEP_POINTS)
    freqs = np.concatenate([[0.0], grid, mod, np.abs(ev.imag)])
    ham = _Hamiltonian(An, Bn, Cn, Dn)
    lo = max(sig_d, float(np.max(sigma_max(An, Bn, Cn, Dn, freqs))))
    if lo == 0.0:
        # every sampled sigma_max is zero: start the proof ladder from a tiny fraction of |B||C|/a
        return verified_hinf_upper(A, B, C, D, scale * ZERO_GAIN_START, 0.0, t)
    lo, hi = _upper_bracket(ham, lo, HINF_BRACKET_FACTOR * lo)
    reopened = 0
    for _ in range(HINF_MAX_ITER):
        if hi - lo <= HINF_REL_TOL * hi:
            break
        mid = 0.5 * (lo + hi)
        found = ham.crossing(mid)
        if found >= mid:
            lo = found
            if lo >= hi:
                # a realised sigma_max above a bracket whose axis test found no crossing: that test missed a
                # candidate (an ill-conditioned eigenvalue); lo is still a true lower bound, so bracket again
                reopened += 1
                if reopened > HINF_MAX_REOPENINGS:
                    raise NumericalError(f"hinf_norm: inconsistent imaginary-axis tests (bracket reopened "
                                         f"{reopened} times)")
                lo, hi = _upper_bracket(ham, lo, lo * (1.0 + 4.0 * HINF_REL_TOL))
        else:
            hi = mid
    else:
        raise NumericalError(f"hinf_norm: bisection did not converge in {HINF_MAX_ITER} iterations")
    out = hi * scale
    if not np.isfinite(out):
        raise NumericalError("hinf_norm: the result is not finite")
    return verified_hinf_upper(A, B, C, D, float(out), float(lo * scale), t)
