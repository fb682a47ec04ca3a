"""``certify_linear``: linear loop + method -> :class:`Certificate`."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..._errors import ParameterError
from ._certificate import DEFAULT_LINEAR_METHOD, METHODS, Certificate
from ._hinf import balance_diagonal, hinf_bound
from ._lmi import bounded_real_gamma, certify_brl, l_bound_claim, riccati_brl
from ._loop import LinearLoop
from ..core import FLOAT, Algebra, float_margins
from ._periodic import exact_periodic_limit, periodic_scan_end
from ..core._status import CertificateStatus, NumericalError, solver_record
from ._tau import closed_form_tau
from ._lifted import LIFTED_MARGIN_REL
from ._lifted_rate import lifted_max_rate, rate_bound
from ._lifted_search import lifted_feasible, lifted_tau
from ._tight import JUMP_MARGIN, TIMERS, resolve_segments, tight_feasible, tight_tau

__all__ = ["certify_linear", "emulation_data"]

#: Relative slacks tried in turn for gamma = ||G||_inf (1 + slack): the first whose strict bounded-real LMI
#: is solved **and** whose margins hold (recomputed in the loop's coordinates) is used and stored.  0.1 and 1
#: serve loops whose Riccati Hamiltonian stays too close to the imaginary axis just above ||G||_inf (two
#: 22- and 28-state loops of the completeness corpus): a larger gamma only lowers tau*.
GAMMA_SLACKS = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: The first of them (the value of every loop that needed no retry).
GAMMA_SLACK = GAMMA_SLACKS[0]
#: Relative slacks tried in turn for L = ||C B K|| (1 + slack) until L^2 I - (CBK)'(CBK) > 0 holds with
#: the relative safety margin (2 slack > LMI_SAFETY_REL is enough: the first normally does).
L_SLACKS = (1e-9, 1e-8, 1e-7, 1e-6)
L_SLACK = L_SLACKS[0]
#: Up to this many states the strict bounded-real inequality is solved as an SDP (and the minimised LMI
#: gamma is stored as a cross-check); above it (the SDP grows like n^6) only the Riccati construction is
#: used, which is also the fallback when the SDP does not certify at a slack.
BRL_SDP_MAX_STATES = 16
#: Bisection bracket of the tight method when no periodic limit was found: this many closed-form bounds.
TAU_MAX_OVER_CLOSED_FORM = 10.0
#: Decay-rate options of the lifted method (``rate`` of :func:`certify_linear`).
LIFTED_RATES = ("fixed", "max")

#: Exceptions of numerical routines that become NUMERICAL_ERROR (LinAlgError is a ValueError).
_NUMERICAL_EXCEPTIONS = (ArithmeticError, ValueError, np.linalg.LinAlgError)


def emulation_data(loop: LinearLoop, alg: Algebra = FLOAT):
    """``(A_cl, B_e, C_h, G)``: ``x' = A_cl x + B_e e``, ``H(x) = |C_h x|``, ``e' = -C_h x - G e``.

    With ``W(e) = |e|``: ``d|e|/dt <= ||G|| |e| + |C_h x|`` so ``L = ||G|| = ||C B K||``,
    and ``gamma`` is the H-infinity norm of ``(A_cl, B_e, C_h)``.  In ``alg`` (exact: from the stored data).
    """
    return loop.emulation_matrices(alg)


def _numeric(routine: str, fn, *args, **kwargs):
    """Call ``fn``; a numerical exception or a non-finite float result becomes :class:`NumericalError`."""
    try:
        out = fn(*args, **kwargs)
    except NumericalError as exc:
        raise NumericalError(f"{routine}: {exc}") from None
    except ParameterError:
        raise
    except _NUMERICAL_EXCEPTIONS as exc:
        raise NumericalError(f"{routine}: {type(exc).__name__}: {exc}") from None
    if isinstance(out, float) and np.isnan(out):
        raise NumericalError(f"{routine}: returned NaN")
    return out


def _finite_constants(constants: dict) -> dict:
    """Constants safe for JSON (NaN / inf floats replaced by None)."""
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in constants.items()}


def _cert(loop, method, status, reason, tau_star, tau_exact, constants, lyapunov, margins, t0, solve_time):
    return Certificate(method=method, status=status, reason=reason, loop=loop.to_dict(),
                       fingerprint=loop.fingerprint(), tau_star=tau_star,
                       tau_periodic_exact=float(tau_exact) if np.isfinite(tau_exact) else None,
                       constants=constants, lyapunov=lyapunov, margins=tuple(margins), solver=solver_record(),
                       timings={"solve_s": float(solve_time), "total_s": time.perf_counter() - t0})


def _hurwitz(acl: np.ndarray) -> bool:
    """``A + BKC`` Hurwitz, decided on the balanced matrix (as :func:`hinf_norm` does)."""
    t = balance_diagonal(acl)
    return bool(np.max(np.linalg.eigvals(acl * (t[None, :] / t[:, None])).real) < 0)


def _gamma_hinf(acl, be, ch):
    """:func:`hinf_bound` (a proved upper bound and its record), or None when ``A + BKC`` is not Hurwitz."""
    try:
        return _numeric("hinf_norm", hinf_bound, acl, be, ch)
    except ParameterError:
        return None


def _closed_form(loop: LinearLoop, tau, tau_exact, t0) -> Certificate:
    acl, be, ch, G = emulation_data(loop)
    args = (loop, "closed-form")
    if not _numeric("eigenvalues of A + BKC", _hurwitz, acl):
        return _cert(*args, CertificateStatus.NOT_CERTIFIED, "closed form: A + BKC is not Hurwitz (no finite gamma)",
                     None, tau_exact, {}, {}, (), t0, 0.0)
    g_bound = _gamma_hinf(acl, be, ch)
    if g_bound is None:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED, "closed form: A + BKC is not Hurwitz (no finite gamma)",
                     None, tau_exact, {}, {}, (), t0, 0.0)
    g_hinf = g_bound.upper
    use_sdp = acl.shape[0] <= BRL_SDP_MAX_STATES
    g_lmi = _numeric("bounded_real_gamma", bounded_real_gamma, acl, be, ch)[0] if use_sdp else None
    sig = float(_numeric("numpy.linalg.norm(C B K, 2)", np.linalg.norm, G, 2))
    if not (np.isfinite(g_hinf) and np.isfinite(sig)):
        raise NumericalError(f"closed form: non-finite constant (gamma_hinf = {g_hinf!r}, ||CBK|| = {sig!r})")
    for l_slack in L_SLACKS:
        L = sig * (1.0 + l_slack)
        l_margin = float_margins([l_bound_claim(G, L)])[0]
        if l_margin.ok:
            break
    solve_time, tried, source = 0.0, [], None
    for g_slack in GAMMA_SLACKS:
        gamma = g_hinf * (1.0 + g_slack)
        tried.append(g_slack)
        if use_sdp:
            brl = _numeric("certify_brl (bounded-real LMI)", certify_brl, acl, be, ch, gamma)
            solve_time += brl.solve_time
            if brl.status is CertificateStatus.CERTIFIED:
                source = "sdp"
                break
        ric = _numeric("riccati_brl (bounded-real Riccati equation)", riccati_brl, acl, be, ch, gamma)
        if ric.status is CertificateStatus.CERTIFIED:
            brl, source = ric, "riccati"
            break
        if not use_sdp:
            brl = ric
        else:
            brl = replace(brl, reason=f"{brl.reason}; Riccati fallback: {ric.reason}")
    constants = _finite_constants({"gamma": gamma, "L": L, "lam": 0.0, "gamma_hinf": g_hinf, "gamma_lmi": g_lmi,
                                   "gamma_slack": g_slack, "L_slack": l_slack, "P_source": source, "W": "|e|",
                                   "gamma_hinf_verification": g_bound.to_dict(),
                                   "H": "|C (A + B K C) x|"})
    margins = list(brl.margins) + [l_margin]
    lyap = {"P": brl.P.tolist()} if brl.P is not None else {}
    if brl.status is not CertificateStatus.CERTIFIED:
        return _cert(*args, brl.status, f"{brl.reason} (gamma slacks tried: {', '.join(f'{x:g}' for x in tried)})",
                     None, tau_exact, constants, lyap, margins, t0, solve_time)
    if not l_margin.ok:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                     f"closed form: L bound margin fails (lambda_min {l_margin.value:.3e}, needs > "
                     f"{l_margin.required:.3e})", None, tau_exact, constants, lyap, margins, t0, solve_time)
    bound = _numeric("closed_form_tau", closed_form_tau, gamma, L)
    if not np.isfinite(bound):
        raise NumericalError(f"closed_form_tau: T(gamma={gamma!r}, L={L!r}) is not finite")
    constants["T_bound"] = bound
    if tau is not None and tau > bound:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                     f"closed form: requested tau={tau:.6g} exceeds the bound T(gamma, L)={bound:.6g}",
                     None, tau_exact, constants, lyap, margins, t0, solve_time)
    slack = f" (gamma slack {g_slack:g})" if g_slack != GAMMA_SLACK else ""
    return _cert(*args, CertificateStatus.CERTIFIED, f"closed form: {brl.reason}{slack}; T(gamma, L) = {bound:.6g}",
                 bound if tau is None else float(tau), tau_exact, constants, lyap, margins, t0, solve_time)


def _tight(loop: LinearLoop, tau, tau_exact, segments, timer, t0) -> Certificate:
    segments = _numeric("reduced_rows", resolve_segments, loop, segments, timer)[0]
    constants = {"segments": segments, "timer": timer, "jump_margin": JUMP_MARGIN}
    args = (loop, "tight")
    if tau_exact == 0.0:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                     "tight: A + BKC is not Hurwitz (periodic sampling unstable for every small period)",
                     None, tau_exact, constants, {}, (), t0, 0.0)
    if tau is not None:
        sol = _numeric("tight_feasible", tight_feasible, loop, tau, segments, timer)
        total = sol.solve_time
    else:
        if np.isfinite(tau_exact):
            tau_max = tau_exact
        else:       # periodic sampling never lost stability in the scan: bracket by the emulation bound
            acl, be, ch, G = emulation_data(loop)
            g = _gamma_hinf(acl, be, ch)
            if g is not None:
                g = g.upper
            if g is None:
                return _cert(*args, CertificateStatus.NOT_CERTIFIED, "tight: A + BKC is not Hurwitz", None,
                             tau_exact, constants, {}, (), t0, 0.0)
            tau_max = TAU_MAX_OVER_CLOSED_FORM * _numeric("closed_form_tau", closed_form_tau, g,
                                                          float(np.linalg.norm(G, 2)))
            if not (np.isfinite(tau_max) and tau_max > 0):
                raise NumericalError(f"tight: no finite bisection bracket (10 T(gamma, L) = {tau_max!r})")
        sol, trace = _numeric("tight_tau", tight_tau, loop, tau_max, segments, timer)
        total = sum(s.solve_time for s in trace)
        if sol is None:
            last = trace[-1]
            return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                         f"tight: no tau in the bisection certified; last: {last.reason}", None, tau_exact,
                         constants, {}, last.margins, t0, total)
    lyap = {"P_grid": [P.tolist() for P in sol.P]} if sol.P is not None else {}
    certified = sol.status is CertificateStatus.CERTIFIED
    return _cert(*args, sol.status, sol.reason, float(sol.tau) if certified else None, tau_exact, constants, lyap,
                 sol.margins, t0, total)


def _lifted(loop: LinearLoop, tau, tau_exact, t0, rate: str = "fixed") -> Certificate:
    args = (loop, "lifted")
    if tau_exact == 0.0:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED, "lifted: A + BKC is not Hurwitz", None, tau_exact, {},
                     {}, (), t0, 0.0)
    if tau is not None:
        sol = _numeric("lifted_feasible", lifted_feasible, loop, float(tau))
        trace = [sol]
    else:
        # no loss of periodic stability up to the scan end: the bisection's bracket is the scan end itself
        bracket = tau_exact if np.isfinite(tau_exact) else periodic_scan_end(loop)
        best, trace = _numeric("lifted_tau", lifted_tau, loop, bracket)
        sol = best if best is not None else trace[-1]
    note = ""
    if rate == "max" and sol.status is CertificateStatus.CERTIFIED:
        fixed = sol.eps
        sol, more = _numeric("lifted_max_rate", lifted_max_rate, loop, sol)
        trace = [*trace, *more]
        note = (f"; decay rate maximised at this tau ({len(more)} bisection steps from {fixed:.4g}/s towards the "
                f"bound {rate_bound(loop):.4g}/s)")
    if tau is None and sol.status is CertificateStatus.CERTIFIED and not np.isfinite(tau_exact):
        note += (f" (periodic sampling stays stable up to the scan end {periodic_scan_end(loop):.6g} s, the "
                 f"bisection's bracket)")
    total = sum(s.solve_time for s in trace)
    constants = {"eps": sol.eps, "p_bar": sol.p_bar, "cells": len(sol.edges) - 1, "edges": sol.edges.tolist(),
                 "margin_rel": LIFTED_MARGIN_REL, "rate": rate}
    constants.update(sol.t.to_constants(), V="x_b' P x_b at sampling instants, x = S x_b with S = diag(balance) "
                     "similarity diag(balance_right) (the factors present); edges on s = sqrt(h / time_unit)")
    if sol.status is not CertificateStatus.CERTIFIED:
        return _cert(*args, sol.status, sol.reason if tau is not None else
                     f"lifted: no tau in the bisection certified; last: {sol.reason}", None, tau_exact,
                     _finite_constants(constants), {}, sol.margins, t0, total)
    return _cert(*args, CertificateStatus.CERTIFIED,
                 f"{sol.reason}; V decreases at every sample at least at rate {sol.eps:.4g}/s{note}", float(sol.tau),
                 tau_exact, constants, {"P": sol.P.tolist()}, sol.margins, t0, total)


def certify_linear(loop: LinearLoop, method: str | None = None, tau: float | None = None, *,
                   segments: int | None = None, timer: str = "elapsed", rate: str = "fixed") -> Certificate:
    """Certify a minimum inter-sample time for a linear ZOH loop.

    Parameters
    ----------
    loop : LinearLoop
    method : {"tight", "closed-form", "lifted"}, optional
        ``"closed-form"``: emulation bound ``T(gamma, L)`` (docs/certify.md, closed form) with
        ``gamma`` from a strict bounded-real LMI; ``"tight"``: timer-dependent
        ``P(eta)`` (see :mod:`hai_analysis.certify.linear._tight`), bisected on tau;
        ``"lifted"``: a common quadratic Lyapunov function of the sampled state
        for every interval in ``(0, tau]`` on a refined grid with a sound Taylor
        bound (:mod:`hai_analysis.certify.linear._lifted`), the tightest.
        Default: :attr:`CertifySettings.linear_method` (``"lifted"``), the one
        default of the toolkit (the CLI's ``--method auto`` uses it too).
    tau : float, optional
        Certify this value instead of searching for the largest one.
    segments, timer :
        Grid and timer convention of the tight method; ``segments`` defaults
        by the size of its reduced SDP (12 segments up to 24 rows, 2 up to the
        limit of 40, see :mod:`hai_analysis.certify.linear._tight`).
    rate : {"fixed", "max"}
        Lifted method only: the certified decay rate ``eps`` of ``V`` at samples.  ``"fixed"`` (default):
        :data:`~._lifted.LIFTED_DECAY_FRACTION` of the decay rate of ``A + BKC``; ``"max"``: after ``tau``
        is found (or for the given ``tau``), the largest ``eps`` certified at it, by bisection
        (:func:`~._lifted_rate.lifted_max_rate`), so that ``validate`` compares the observed decay with the
        best rate ``V`` proves.  Larger ``tau``, smaller rate: certify several ``tau`` for the trade-off.

    Returns
    -------
    Certificate
        Always returned; ``status`` says whether it certifies and ``reason`` why
        not.  Misuse (unknown method, bad tau) raises :class:`ParameterError`.
        A numerical routine that fails on the (valid) loop -- an exception of
        numpy / scipy linear algebra, a non-finite intermediate, a bisection that
        does not close -- gives status ``NUMERICAL_ERROR`` with the routine named
        in ``reason``; it is never raised.

    Examples
    --------
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> cert = certify_linear(loop, "closed-form")
    >>> cert.status.name, round(cert.tau_star, 4)
    ('CERTIFIED', 0.1619)
    """
    if method is None:
        method = DEFAULT_LINEAR_METHOD
    if not isinstance(loop, LinearLoop):
        raise ParameterError(f"loop must be a LinearLoop; got {type(loop).__name__}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}; got {method!r}")
    if timer not in TIMERS:
        raise ParameterError(f"timer must be one of {TIMERS}; got {timer!r}")
    if rate not in LIFTED_RATES:
        raise ParameterError(f"rate must be one of {LIFTED_RATES}; got {rate!r}")
    if rate != "fixed" and method != "lifted":
        raise ParameterError(f"rate={rate!r} is available for the lifted method only; got method {method!r}")
    if tau is not None and not (np.isfinite(tau) and tau > 0):
        raise ParameterError(f"tau must be a finite number > 0 (or None to search); got {tau!r}")
    t0 = time.perf_counter()
    tau_exact = math.nan
    try:
        tau_exact = _numeric("exact_periodic_limit", exact_periodic_limit, loop)
        if method == "closed-form":
            cert = _closed_form(loop, tau, tau_exact, t0)
        elif method == "lifted":
            cert = _lifted(loop, tau, tau_exact, t0, rate)
        else:
            cert = _tight(loop, tau, tau_exact, segments, timer, t0)
    except NumericalError as exc:
        cert = _cert(loop, method, CertificateStatus.NUMERICAL_ERROR, f"{method}: numerical error in {exc}", None,
                     tau_exact, {}, {}, (), t0, 0.0)
    return cert
