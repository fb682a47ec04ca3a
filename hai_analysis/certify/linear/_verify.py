"""Solver-free re-verification of a :class:`Certificate` against a :class:`LinearLoop`."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ._certificate import Certificate
from ._certify import emulation_data
from ._loop import LinearLoop
from ._periodic import exact_periodic_limit
from ._lmi import closed_form_claims
from ._tight import tight_claims
from ..core import EXACT, Check, ExactMatrix, MatrixClaim, VerificationReport, exact_proofs, float_margins
from ..core import stated_margins_check
from ..core._status import CertificateStatus
from ._tau import phi_ode_tau

__all__ = ["verify", "VerificationReport", "Check"]

#: Certified tau may exceed the ODE-integrated bound by at most this relative amount (integration error).
TAU_ODE_REL_TOL = 1e-8
#: A stated number that verify recomputes (T_bound, the exact periodic limit) must agree to this, relative:
#: both come from iterative computations (an ODE, a bisection on the spectral radius) that differ in the last
#: digits between BLAS kernels, never at this size.
STATED_REL_TOL = 1e-6


def _claim_checks(float_claims, exact_claims=None) -> list[Check]:
    """Per claim, the eigenvalue check with its safety margin and, with ``exact_claims`` (the same list built
    exactly), the exact decision at any size (:func:`~hai_analysis.certify.core.exact_proofs`)."""
    out = []
    proofs = exact_proofs(exact_claims) if exact_claims is not None else [None] * len(float_claims)
    with np.errstate(over="ignore", invalid="ignore"):   # a huge stored entry overflows: the checks then fail
        margins = float_margins(float_claims)
    for mg, pr in zip(margins, proofs):
        out.append(Check(f"{mg.name} [eig]", mg.ok, f"lambda_min = {mg.value:.6e}, needs > {mg.required:.3e}",
                         "" if mg.ok else f"witness: lambda_min({mg.name}) = {mg.value:.6e}"))
        if pr is not None:
            out.append(Check(f"{pr.name} [exact]", pr.proved, f"exact rational matrix ({pr.rows} rows): {pr.detail}",
                             "" if pr.proved else f"witness: {pr.detail}"))
    return out


def _margins(claims):
    """The recomputed margins of ``claims`` (for the stated-margins check)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float_margins(claims)


def _periodic_limit_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    """The exact periodic limit, recomputed once: ``tau* <=`` it (tight, lifted: a sound tau* never exceeds it;
    the closed form is checked against its own, smaller bound) and the stored ``tau_periodic_exact`` as it."""
    h_ex, tau, out = exact_periodic_limit(loop), float(cert.tau_star), []
    if cert.method in ("tight", "lifted"):
        ok = tau <= h_ex
        out.append(Check("tau* <= exact periodic limit", ok, f"tau* = {tau:.6g}, periodic limit {h_ex:.6g}",
                         "" if ok else "witness: a sound tau* can never exceed the periodic limit"))
    stated = cert.tau_periodic_exact
    if stated is None:
        return out
    ok = (stated == h_ex) or (np.isfinite(h_ex) and abs(float(stated) - h_ex) <= STATED_REL_TOL * h_ex)
    out.append(Check("stated periodic limit is the recomputed one", bool(ok),
                     f"stored tau_periodic_exact {float(stated):.9g}, recomputed {h_ex:.9g}",
                     "" if ok else "witness: the stored exact periodic limit was edited"))
    return out


def _exact_or_none(build):
    """The claims built exactly, or None when a stored entry is not finite (the float checks then fail)."""
    try:
        return build()
    except (ValueError, OverflowError):
        return None


def _closed_form_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    gamma, L = float(cert.constants["gamma"]), float(cert.constants["L"])
    P = np.array(cert.lyapunov["P"], dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):   # a huge stored entry overflows: the checks then fail
        claims = closed_form_claims(*emulation_data(loop), P, gamma, L)
    checks = _claim_checks(claims, _exact_or_none(lambda: closed_form_claims(*emulation_data(loop, EXACT), P, gamma,
                                                                             L, EXACT)))
    checks.append(stated_margins_check(cert.margins, _margins(claims)))
    bound = phi_ode_tau(gamma, L, float(cert.constants.get("lam", 0.0)))
    ok = cert.tau_star <= bound * (1.0 + TAU_ODE_REL_TOL)
    checks.append(Check("tau* <= phi-ODE bound", ok, f"tau* = {cert.tau_star:.9g}, phi ODE gives {bound:.9g}",
                        "" if ok else f"witness: tau* exceeds T(gamma={gamma:.9g}, L={L:.9g})"))
    if "T_bound" in cert.constants:
        stated = float(cert.constants["T_bound"])
        ok = abs(stated - bound) <= STATED_REL_TOL * bound
        checks.append(Check("stated T(gamma, L) is the phi-ODE bound", ok, f"stored T_bound {stated:.9g}, "
                            f"recomputed {bound:.9g}", "" if ok else "witness: the stored bound was edited"))
    return checks


def _tight_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    P = [np.array(M, dtype=float) for M in cert.lyapunov["P_grid"]]
    timer = cert.constants["timer"]
    N = len(P) - 1
    tau = float(cert.tau_star)
    n, d = loop.n_states, loop.n_states + loop.n_outputs
    checks = []
    seg = cert.constants["segments"]
    ok = (isinstance(seg, int) and not isinstance(seg, bool) and N == seg and all(M.shape == (d, d) for M in P)
          and timer in ("elapsed", "remaining"))
    checks.append(Check("grid shape", ok, f"{N} segments of {d}x{d} matrices, timer {timer!r}"))
    if not ok:
        return checks
    zero = bool(np.all(P[0][:n, n:] == 0.0) and np.all(P[0][n:, :n] == 0.0))
    checks.append(Check("P(0) x-e block exactly zero", zero, "needed by the jump at eta -> 0",
                        "" if zero else f"witness: max |P(0)[x,e]| = {np.max(np.abs(P[0][:n, n:])):.3e}"))
    with np.errstate(over="ignore", invalid="ignore"):
        claims = tight_claims(loop, P, tau / N, timer)
    checks += _claim_checks(claims,
                            _exact_or_none(lambda: tight_claims(loop, [ExactMatrix.from_float(M) for M in P],
                                                                Fraction(tau) / N, timer, EXACT)))
    checks.append(stated_margins_check(cert.margins, _margins(claims)))
    return checks


_LIFTED_SHAPES = "wrong shape of P, non-increasing edges or non-positive eps / p_bar"


def _lifted_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    from ._lifted import lifted_claims
    from ._lifted_coords import LiftedCoordinates

    c = cert.constants
    n, tau = loop.n_states, float(cert.tau_star)
    try:
        P = np.array(cert.lyapunov["P"], dtype=float)
        edges = np.array(c["edges"], dtype=float)
        eps, p_bar = float(c["eps"]), float(c["p_bar"])
    except (KeyError, TypeError, ValueError) as exc:
        return [Check("lifted certificate data", False, "P, edges, eps, p_bar",
                      f"witness: missing or malformed entry ({type(exc).__name__}: {exc})")]
    try:
        coords, why = LiftedCoordinates.from_constants(c, n), ""
    except (TypeError, ValueError) as exc:
        coords, why = None, f"{type(exc).__name__}: {exc}"
    ok = (coords is not None and P.shape == (n, n) and edges.ndim == 1 and edges.size >= 2 and edges[0] == 0.0
          and bool(np.all(np.diff(edges) > 0)) and eps > 0 and p_bar > 0)
    checks = [Check("lifted data shapes", bool(ok), f"P {P.shape}, {edges.size - 1} cells, eps {eps:.3g}",
                    "" if ok else f"witness: {why or _LIFTED_SHAPES}")]
    if not ok:
        return checks
    cells = c.get("cells", edges.size - 1)
    checks.append(Check("stated cell count", cells == edges.size - 1, f"{cells} cells stated, {edges.size - 1} "
                        "between the stored edges", "" if cells == edges.size - 1 else
                        "witness: the cell count or the edges were edited"))
    ok = Fraction(float(edges[-1])) ** 2 >= Fraction(tau) / Fraction(coords.unit)
    checks.append(Check("cells cover [0, tau*]", ok, f"last edge^2 = {edges[-1] ** 2:.12g} vs tau* / time_unit = "
                        f"{tau / coords.unit:.12g}",
                        "" if ok else "witness: intervals near tau* are not covered by any cell"))
    # each claim exactly on its matrix: P and p_bar I - P from the stored floats, each cell LMI as computed
    # (its expm-rounded entries; the solver's margin mu p_bar is left as room for that rounding)
    with np.errstate(over="ignore", invalid="ignore"):
        claims = lifted_claims(loop, P, p_bar, coords, edges, eps)
    checks += _claim_checks(claims, _exact_or_none(lambda: [
        MatrixClaim("P > 0", ExactMatrix.from_float(P)),
        MatrixClaim("p_bar I - P > 0", EXACT.eye(n, p_bar) - ExactMatrix.from_float(P)),
        *(MatrixClaim(c.name, ExactMatrix.from_float(c.matrix)) for c in claims[2:])]))
    checks.append(stated_margins_check(cert.margins, _margins(claims)))
    return checks


def verify(certificate: Certificate, loop: LinearLoop) -> VerificationReport:
    """Recheck a certificate without any SDP solver.

    Checks, in order: status is CERTIFIED; the loop's fingerprint equals the
    certificate's and the certificate's stored matrices hash to it; every
    asserted matrix inequality (the method's claims, the list its search
    solved) by eigenvalues (with the safety margin of :func:`margin_of`)
    **and** exactly at every size (the loop's flow and emulation matrices
    formed exactly from the stored A, B, K, C; the verified Cholesky test, or
    exact elimination below its resolution); tau* against the phi ODE
    (closed form) or the periodic limit (tight, lifted).  The lifted method's
    matrices are recomputed from the loop (matrix exponentials in floats, in
    the stored balanced coordinates); each cell LMI is checked without the
    solver's margin ``mu p_bar``, which is left as room for the rounding of
    ``expm`` (about 1e-13 relative against ``mu`` = 1e-7).  An unknown or
    relabelled method fails a named check instead of raising.

    Examples
    --------
    >>> from hai_analysis.certify import LinearLoop, certify_linear
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> verify(certify_linear(loop), loop).accepted
    True
    """
    checks = [Check("status", certificate.status is CertificateStatus.CERTIFIED,
                    f"status = {certificate.status.value}", "" if certificate.certified else certificate.reason)]
    fp = loop.fingerprint()
    ok = certificate.fingerprint == fp
    checks.append(Check("fingerprint", ok, "certificate vs loop",
                        "" if ok else f"witness: certificate {certificate.fingerprint[:12]}, loop {fp[:12]}"))
    try:
        stored = LinearLoop.from_dict(certificate.loop).fingerprint()
    except ValueError as exc:
        stored = f"unreadable ({exc})"
    ok = stored == certificate.fingerprint
    checks.append(Check("stored model matches fingerprint", ok, "hash of the certificate's own matrices",
                        "" if ok else "witness: a matrix entry of the certificate was edited"))
    if not all(c.passed for c in checks) or certificate.tau_star is None:
        return VerificationReport(tuple(checks))
    kinds = {"closed-form": _closed_form_checks, "tight": _tight_checks, "lifted": _lifted_checks}
    if certificate.method not in kinds:
        checks.append(Check("method", False, f"method {certificate.method!r}",
                            f"witness: unknown method; known: {', '.join(kinds)}"))
        return VerificationReport(tuple(checks))
    try:
        checks += kinds[certificate.method](certificate, loop)
        checks += _periodic_limit_checks(certificate, loop)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        checks.append(Check(f"{certificate.method} certificate data", False, "the data its method needs",
                            f"witness: {type(exc).__name__}: {exc} (a certificate of another kind relabelled?)"))
    return VerificationReport(tuple(checks))
