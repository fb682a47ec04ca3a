"""``certify_linear``: linear loop + method -> :class:`Certificate`."""

from __future__ import annotations

import time

import numpy as np

from .._errors import ParameterError
from ._certificate import METHODS, Certificate
from ._hinf import hinf_norm
from ._lmi import bounded_real_gamma, certify_brl
from ._loop import LinearLoop
from ._periodic import exact_periodic_limit
from ._status import CertificateStatus, margin_of, solver_record
from ._tau import closed_form_tau
from ._tight import JUMP_MARGIN, TIGHT_GRID_SEGMENTS, TIMERS, tight_feasible, tight_tau

__all__ = ["certify_linear", "emulation_data"]

#: gamma used in the bound is the H-inf norm inflated by this relative slack (makes the BRL strict).
GAMMA_SLACK = 1e-5
#: L used in the bound is ||C B K|| inflated by this relative slack (makes L^2 I - (CBK)'CBK > 0).
L_SLACK = 1e-9
#: Bisection bracket of the tight method when no periodic limit was found: this many closed-form bounds.
TAU_MAX_OVER_CLOSED_FORM = 10.0


def emulation_data(loop: LinearLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A_cl, B_e, C_h, G)``: ``x' = A_cl x + B_e e``, ``H(x) = |C_h x|``, ``e' = -C_h x - G e``.

    With ``W(e) = |e|``: ``d|e|/dt <= ||G|| |e| + |C_h x|`` so ``L = ||G|| = ||C B K||``,
    and ``gamma`` is the H-infinity norm of ``(A_cl, B_e, C_h)``.
    """
    acl = loop.closed_loop_matrix
    bk = loop.B @ loop.K
    return acl, bk, loop.C @ acl, loop.C @ bk


def _cert(loop, method, status, reason, tau_star, tau_exact, constants, lyapunov, margins, t0, solve_time):
    return Certificate(method=method, status=status, reason=reason, loop=loop.to_dict(),
                       fingerprint=loop.fingerprint(), tau_star=tau_star,
                       tau_periodic_exact=float(tau_exact) if np.isfinite(tau_exact) else None,
                       constants=constants, lyapunov=lyapunov, margins=tuple(margins), solver=solver_record(),
                       timings={"solve_s": float(solve_time), "total_s": time.perf_counter() - t0})


def _closed_form(loop: LinearLoop, tau, tau_exact, t0) -> Certificate:
    acl, be, ch, G = emulation_data(loop)
    args = (loop, "closed-form")
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED, "closed form: A + BKC is not Hurwitz (no finite gamma)",
                     None, tau_exact, {}, {}, (), t0, 0.0)
    g_hinf = hinf_norm(acl, be, ch)
    g_lmi, _ = bounded_real_gamma(acl, be, ch)
    gamma = g_hinf * (1.0 + GAMMA_SLACK)
    L = float(np.linalg.norm(G, 2)) * (1.0 + L_SLACK)
    brl = certify_brl(acl, be, ch, gamma)
    constants = {"gamma": gamma, "L": L, "lam": 0.0, "gamma_hinf": g_hinf, "gamma_lmi": g_lmi,
                 "W": "|e|", "H": "|C (A + B K C) x|"}
    margins = list(brl.margins) + [margin_of("L^2 I - (CBK)'(CBK) > 0", L**2 * np.eye(G.shape[1]) - G.T @ G)]
    lyap = {"P": brl.P.tolist()} if brl.P is not None else {}
    if brl.status is not CertificateStatus.CERTIFIED:
        return _cert(*args, brl.status, brl.reason, None, tau_exact, constants, lyap, margins, t0, brl.solve_time)
    if not margins[-1].ok:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED, "closed form: L bound margin fails", None, tau_exact,
                     constants, lyap, margins, t0, brl.solve_time)
    bound = closed_form_tau(gamma, L)
    if tau is not None and tau > bound:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                     f"closed form: requested tau={tau:.6g} exceeds the bound T(gamma, L)={bound:.6g}",
                     None, tau_exact, {**constants, "T_bound": bound}, lyap, margins, t0, brl.solve_time)
    return _cert(*args, CertificateStatus.CERTIFIED, f"closed form: {brl.reason}; T(gamma, L) = {bound:.6g}",
                 bound if tau is None else float(tau), tau_exact, {**constants, "T_bound": bound}, lyap, margins,
                 t0, brl.solve_time)


def _tight(loop: LinearLoop, tau, tau_exact, segments, timer, t0) -> Certificate:
    constants = {"segments": int(segments), "timer": timer, "jump_margin": JUMP_MARGIN}
    args = (loop, "tight")
    if tau_exact == 0.0:
        return _cert(*args, CertificateStatus.NOT_CERTIFIED,
                     "tight: A + BKC is not Hurwitz (periodic sampling unstable for every small period)",
                     None, tau_exact, constants, {}, (), t0, 0.0)
    if tau is not None:
        sol = tight_feasible(loop, tau, segments, timer)
        total = sol.solve_time
    else:
        if np.isfinite(tau_exact):
            tau_max = tau_exact
        else:       # periodic sampling never lost stability in the scan: bracket by the emulation bound
            acl, be, ch, G = emulation_data(loop)
            tau_max = TAU_MAX_OVER_CLOSED_FORM * closed_form_tau(hinf_norm(acl, be, ch), float(np.linalg.norm(G, 2)))
        sol, trace = tight_tau(loop, tau_max, segments, timer)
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


def certify_linear(loop: LinearLoop, method: str | None = None, tau: float | None = None, *,
                   segments: int = TIGHT_GRID_SEGMENTS, timer: str = "elapsed") -> Certificate:
    """Certify a minimum inter-sample time for a linear ZOH loop.

    Parameters
    ----------
    loop : LinearLoop
    method : {"tight", "closed-form"}, optional
        ``"closed-form"``: emulation bound ``T(gamma, L)`` (PAPER-NOTES 3) with
        ``gamma`` from a strict bounded-real LMI; ``"tight"``: timer-dependent
        ``P(eta)`` (see :mod:`hai_analysis.certify._tight`), bisected on tau.
        Default: :attr:`CertifySettings.linear_method` (``"tight"``), the one
        default of the toolkit (the CLI uses it too).
    tau : float, optional
        Certify this value instead of searching for the largest one.
    segments, timer :
        Grid and timer convention of the tight method.

    Returns
    -------
    Certificate
        Always returned; ``status`` says whether it certifies and ``reason`` why
        not.  Misuse (unknown method, bad tau) raises :class:`ParameterError`.

    Examples
    --------
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> cert = certify_linear(loop, "closed-form")
    >>> cert.status.name, round(cert.tau_star, 4)
    ('CERTIFIED', 0.1619)
    """
    if method is None:
        from ._problem import CertifySettings

        method = CertifySettings().linear_method
    if not isinstance(loop, LinearLoop):
        raise ParameterError(f"loop must be a LinearLoop; got {type(loop).__name__}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}; got {method!r}")
    if timer not in TIMERS:
        raise ParameterError(f"timer must be one of {TIMERS}; got {timer!r}")
    if tau is not None and not (np.isfinite(tau) and tau > 0):
        raise ParameterError(f"tau must be a finite number > 0 (or None to search); got {tau!r}")
    t0 = time.perf_counter()
    tau_exact = exact_periodic_limit(loop)
    if method == "closed-form":
        cert = _closed_form(loop, tau, tau_exact, t0)
    else:
        cert = _tight(loop, tau, tau_exact, segments, timer, t0)
    return cert
