"""Solver-free re-verification of a :class:`Certificate` against a :class:`LinearLoop`."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ._certificate import Certificate
from ._certify import emulation_data
from ._loop import LinearLoop
from ._periodic import exact_periodic_limit
from ._rational import (RATIONAL_MAX_DIM, exact_positive_definite, frac_add, frac_matmul, frac_scale, frac_T,
                        to_fractions)
from ._status import CertificateStatus, margin_of
from ._tau import phi_ode_tau

__all__ = ["verify", "VerificationReport", "Check"]

#: Certified tau may exceed the ODE-integrated bound by at most this relative amount (integration error).
TAU_ODE_REL_TOL = 1e-8


@dataclass(frozen=True)
class Check:
    """One verification check: ``witness`` names the matrix / eigenvalue / pivot that failed."""

    name: str
    passed: bool
    detail: str
    witness: str = ""


@dataclass(frozen=True)
class VerificationReport:
    """All checks of :func:`verify`; ``accepted`` iff every check passed."""

    checks: tuple[Check, ...]

    @property
    def accepted(self) -> bool:
        """Whether every check passed (and there was at least one)."""
        return bool(self.checks) and all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        """The checks that did not pass."""
        return tuple(c for c in self.checks if not c.passed)

    def message(self) -> str:
        """``accepted (n checks)`` or ``rejected:`` followed by every failed check and its witness."""
        if self.accepted:
            return f"accepted ({len(self.checks)} checks)"
        return "rejected: " + "; ".join(f"{c.name}: {c.detail} {c.witness}".strip() for c in self.failed)

    def to_pandas(self):
        """One row per check (name, passed, detail, witness)."""
        import pandas as pd

        return pd.DataFrame([c.__dict__ for c in self.checks])


def _pd_checks(name: str, M: np.ndarray, M_exact=None) -> list[Check]:
    """Eigenvalue check with safety margin, plus the exact rational check when small enough."""
    mg = margin_of(name, M)
    out = [Check(f"{name} [eig]", mg.ok, f"lambda_min = {mg.value:.6e}, needs > {mg.required:.3e}",
                 "" if mg.ok else f"witness: lambda_min({name}) = {mg.value:.6e}")]
    if M_exact is not None and len(M_exact) <= RATIONAL_MAX_DIM:
        ok, wit = exact_positive_definite(M_exact)
        out.append(Check(f"{name} [exact]", ok, "rational LDL' pivots", "" if ok else f"witness: {wit}"))
    return out


def _sym(M):
    """Exact rational symmetrisation (M + M')/2."""
    return frac_scale(frac_add(M, frac_T(M)), Fraction(1, 2))


def _closed_form_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    acl, be, ch, G = emulation_data(loop)
    gamma, L = float(cert.constants["gamma"]), float(cert.constants["L"])
    P = np.array(cert.lyapunov["P"], dtype=float)
    checks = _pd_checks("P > 0", P, to_fractions(P))
    n, m = acl.shape[0], be.shape[1]
    with np.errstate(over="ignore", invalid="ignore"):   # a huge stored entry overflows: the checks then fail
        brl = np.block([[acl.T @ P + P @ acl + ch.T @ ch, P @ be], [be.T @ P, -gamma**2 * np.eye(m)]])
    exact = None
    if n + m <= RATIONAL_MAX_DIM:
        Af, Bf, Cf, Pf = (to_fractions(M) for M in (acl, be, ch, P))
        g2 = Fraction(gamma) ** 2
        tl = frac_add(frac_add(frac_matmul(frac_T(Af), Pf), frac_matmul(Pf, Af)), frac_matmul(frac_T(Cf), Cf))
        pb = frac_matmul(Pf, Bf)
        rows = [r + list(pr) for r, pr in zip(tl, pb)]
        rows += [list(c) + [-g2 * (i == j) for j in range(m)] for i, c in enumerate(frac_T(pb))]
        exact = frac_scale(rows, Fraction(-1))      # -BRL, claimed positive definite
        exact = _sym(exact)
    checks += _pd_checks("-BRL(P, gamma) > 0", -brl, exact)
    Gf = to_fractions(G)
    LtL = [[Fraction(L) ** 2 * (i == j) for j in range(G.shape[1])] for i in range(G.shape[1])]
    checks += _pd_checks("L^2 I - (CBK)'(CBK) > 0", L**2 * np.eye(G.shape[1]) - G.T @ G,
                         frac_add(LtL, frac_matmul(frac_T(Gf), Gf), Fraction(-1)))
    bound = phi_ode_tau(gamma, L, float(cert.constants.get("lam", 0.0)))
    ok = cert.tau_star <= bound * (1.0 + TAU_ODE_REL_TOL)
    checks.append(Check("tau* <= phi-ODE bound", ok, f"tau* = {cert.tau_star:.9g}, phi ODE gives {bound:.9g}",
                        "" if ok else f"witness: tau* exceeds T(gamma={gamma:.9g}, L={L:.9g})"))
    return checks


def _tight_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    P = [np.array(M, dtype=float) for M in cert.lyapunov["P_grid"]]
    timer = cert.constants["timer"]
    N = len(P) - 1
    tau = float(cert.tau_star)
    F, J = loop.flow_matrix(), loop.jump_matrix()
    n, d = loop.n_states, F.shape[0]
    checks = []
    ok = N == int(cert.constants["segments"]) and all(M.shape == (d, d) for M in P)
    checks.append(Check("grid shape", ok, f"{N} segments of {d}x{d} matrices"))
    if not ok:
        return checks
    zero = bool(np.all(P[0][:n, n:] == 0.0) and np.all(P[0][n:, :n] == 0.0))
    checks.append(Check("P(0) x-e block exactly zero", zero, "needed by the jump at eta -> 0",
                        "" if zero else f"witness: max |P(0)[x,e]| = {np.max(np.abs(P[0][:n, n:])):.3e}"))
    use_exact = d <= RATIONAL_MAX_DIM
    Pf = [to_fractions(M) for M in P] if use_exact else [None] * (N + 1)
    Ff, Jf = (to_fractions(F), to_fractions(J)) if use_exact else (None, None)
    hf = Fraction(tau) / N
    sign = 1.0 if timer == "elapsed" else -1.0
    for k in range(N + 1):
        checks += _pd_checks(f"P({k}) > 0", P[k], Pf[k])
    for k in range(N):
        dP = (P[k + 1] - P[k]) / (tau / N)
        for end, idx in (("start", k), ("end", k + 1)):
            Q = sign * dP + F.T @ P[idx] + P[idx] @ F
            Qf = None
            if use_exact:
                dPf = frac_scale(frac_add(Pf[k + 1], Pf[k], Fraction(-1)), Fraction(int(sign)) / hf)
                Qf = frac_add(dPf, frac_add(frac_matmul(frac_T(Ff), Pf[idx]), frac_matmul(Pf[idx], Ff)))
                Qf = frac_scale(_sym(Qf), Fraction(-1))
            checks += _pd_checks(f"flow segment {k} {end}", -Q, Qf)
    for k in range(1, N + 1):
        if timer == "elapsed":
            jm, a, b = P[k] - J.T @ P[0] @ J, k, 0
        else:
            jm, a, b = P[0] - J.T @ P[k] @ J, 0, k
        jf = None
        if use_exact:
            jf = _sym(frac_add(Pf[a], frac_matmul(frac_matmul(frac_T(Jf), Pf[b]), Jf), Fraction(-1)))
        checks += _pd_checks(f"jump at eta_{k}", jm, jf)
    h_ex = exact_periodic_limit(loop)
    ok = tau <= h_ex
    checks.append(Check("tau* <= exact periodic limit", ok, f"tau* = {tau:.6g}, periodic limit {h_ex:.6g}",
                        "" if ok else "witness: a sound tau* can never exceed the periodic limit"))
    return checks


def _lifted_checks(cert: Certificate, loop: LinearLoop) -> list[Check]:
    from fractions import Fraction

    from ._lifted import balanced_data, lifted_cells, lifted_lmis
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
                    "" if ok else f"witness: {why or 'wrong shape of P, non-increasing edges or non-positive eps / p_bar'}")]
    if not ok:
        return checks
    ok = Fraction(float(edges[-1])) ** 2 >= Fraction(tau) / Fraction(coords.unit)
    checks.append(Check("cells cover [0, tau*]", ok, f"last edge^2 = {edges[-1] ** 2:.12g} vs tau* / time_unit = "
                        f"{tau / coords.unit:.12g}",
                        "" if ok else "witness: intervals near tau* are not covered by any cell"))
    A, Acl, _ = balanced_data(loop, coords)
    eps = eps * coords.unit                   # the LMIs are in the time unit (exact: a power of two)
    exact = 2 * n <= RATIONAL_MAX_DIM
    checks += _pd_checks("P > 0", P, to_fractions(P))
    bound = p_bar * np.eye(n) - P
    checks += _pd_checks("p_bar I - P > 0", bound, to_fractions(bound) if exact else None)
    for name, M in lifted_lmis(lifted_cells(A, Acl, edges), P, p_bar, eps, mu=0.0):
        M = 0.5 * (M + M.T)
        checks += _pd_checks(name, M, to_fractions(M) if exact else None)
    h_ex = exact_periodic_limit(loop)
    ok = tau <= h_ex
    checks.append(Check("tau* <= exact periodic limit", ok, f"tau* = {tau:.6g}, periodic limit {h_ex:.6g}",
                        "" if ok else "witness: a sound tau* can never exceed the periodic limit"))
    return checks


def verify(certificate: Certificate, loop: LinearLoop) -> VerificationReport:
    """Recheck a certificate without any SDP solver.

    Checks, in order: status is CERTIFIED; the loop's fingerprint equals the
    certificate's and the certificate's stored matrices hash to it; every
    asserted matrix inequality by eigenvalues (with the safety margin of
    :func:`margin_of`) **and** exactly in rational arithmetic (LDL' pivots of
    the rationalised matrix; the floats are exact dyadic rationals) when the
    matrix has at most ``RATIONAL_MAX_DIM`` rows; tau* against the phi ODE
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
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        checks.append(Check(f"{certificate.method} certificate data", False, "the data its method needs",
                            f"witness: {type(exc).__name__}: {exc} (a certificate of another kind relabelled?)"))
    return VerificationReport(tuple(checks))
