"""Falsification of a two-timer certificate on the nonlinear model: random states where the claim is made,
the dissipation inequality ``U' + a U <= 0`` evaluated on the model's own flow.

The certificate claims ``U' <= -a U`` between samples for every state of ``{U <= sublevel}`` with timers in
``[0, tau_p] x [0, tau_c]`` (:mod:`~hai_analysis.certify._two_timer`).  The matrix inequalities prove it for
the joined *linear* blocks with their remainder bounds; this check looks for a counterexample on the
nonlinear flow itself, as the small-gain verifier does for each block (``_verify_general._falsify``): a
search, not a proof, reported with how many states it tried.

``U' = 2 xi' P(eta) xi' + xi' (dP/dt) xi`` with ``xi' = (d xi / d q) f(t, q)`` from CasADi (the block
coordinates' ``xi_sym``) and ``dP/dt`` the derivative of the piecewise-affine ``P`` along the timers' own
flow, a one-sided difference over ``FD_CELL_FRACTION`` of a grid cell (exact on a triangle, where ``P`` is
affine; at a triangle's edge it is the next triangle's derivative, which the claim covers as well).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ._tt_lyapunov import TwoTimerLyapunov, interp_triangulated
from ._verify_common import FALSIFICATION_TOL, check as _check

__all__ = ["falsify_two_timer", "FD_CELL_FRACTION"]

#: Step of the one-sided difference of ``P(eta)`` along the timers, as a fraction of the smaller grid cell.
FD_CELL_FRACTION = 1e-6
#: Timers are drawn in ``[0, (1 - TIMER_EDGE) tau]``: at ``tau`` a sample is due and the claim ends.
TIMER_EDGE = 1e-6


def _flow_of_xi(lyap: TwoTimerLyapunov, oc, p) -> ca.Function:
    """``(t, q) -> (xi, d xi/dt, f_timers)`` along the model's flow."""
    q, t = ca.SX.sym("q", len(oc.names)), ca.SX.sym("t")
    parts = [blk.coords.xi_sym(ca.vertcat(*[q[i] for i in blk.coords.q_index]))
             for blk in (lyap.plant, lyap.commander)]
    xi = ca.vertcat(*parts)
    f = oc.flow(t, q, p)
    return ca.Function("tt_xi_flow", [t, q], [xi, ca.jtimes(xi, q, f), ca.vertcat(*[f[i] for i in lyap.timers])])


def _sample(lyap: TwoTimerLyapunov, n_q: int, level: float, complete, p, rng) -> np.ndarray:
    """A random state of ``{U <= level}`` with timers in their intervals."""
    qs = np.zeros(n_q)
    for blk in (lyap.plant, lyap.commander):
        qs[list(blk.coords.q_index)] = rng.normal(size=len(blk.coords.q_index))
    for i, tau in zip(lyap.timers, (lyap.tau_p, lyap.tau_c)):
        qs[i] = rng.uniform(0.0, (1.0 - TIMER_EDGE) * tau)
    u = float(lyap.U(qs)[0])
    idx = list(lyap.plant.coords.q_index) + list(lyap.commander.coords.q_index)
    qs[idx] *= np.sqrt(level * rng.uniform() / max(u, 1e-300))
    return complete(qs, p) if complete is not None else qs


def falsify_two_timer(cert, oc, p, data, settings, rng, lyap: TwoTimerLyapunov | None = None):
    """Search for a state of the certified set where ``U' + a U > 0`` on the nonlinear flow.

    Parameters
    ----------
    cert : TwoTimerCertificate
        Certified.
    oc : OffsetCoordinates
        The model in the certificate's offset coordinates (``flow``, ``names``).
    p : casadi.DM
        Parameter values.
    data : BlockData
        The recomputed blocks (its ``complete`` map ties states a hook derives).
    settings : CertifySettings
        ``falsification_samples`` (states tried) and ``check_times`` (times of the flow drawn in ``[0, max]``).
    rng : numpy.random.Generator
    lyap : TwoTimerLyapunov, optional
        Default: the certificate's own (tests pass another to see the search fail).

    Returns
    -------
    Check
        Passed when no state violates the inequality by more than ``FALSIFICATION_TOL`` (relative); else the
        worst state as witness.
    """
    lyap = lyap or TwoTimerLyapunov.from_certificate(cert)
    fun = _flow_of_xi(lyap, oc, p)
    level, a = float(cert.region["sublevel"]), float(lyap.kappa)
    n_p, n_c = lyap.P.shape[0] - 1, lyap.P.shape[1] - 1
    delta = FD_CELL_FRACTION * min(lyap.tau_p / n_p, lyap.tau_c / n_c)
    samples = int(settings.falsification_samples)
    worst, witness = -np.inf, None
    for _ in range(samples):
        qs = _sample(lyap, len(oc.names), level, data.complete, p, rng)
        tt = float(rng.uniform(0.0, max(settings.check_times)))
        x, dx, rate = (np.asarray(v, float).ravel() for v in fun(tt, qs))
        eta = qs[list(lyap.timers)]
        P0 = interp_triangulated(lyap.P, [eta[0]], [eta[1]], lyap.tau_p, lyap.tau_c)[0]
        P1 = interp_triangulated(lyap.P, [eta[0] + delta * rate[0]], [eta[1] + delta * rate[1]],
                                 lyap.tau_p, lyap.tau_c)[0]
        U = float(x @ P0 @ x)
        gap = (2.0 * float(x @ P0 @ dx) + float(x @ ((P1 - P0) / delta) @ x) + a * U) / max(1.0, abs(U))
        if gap > worst:
            worst, witness = gap, {"t": tt, "q": qs.tolist(), "violation": gap}
    ok = worst <= FALSIFICATION_TOL
    return _check("falsification on the nonlinear model", ok,
                  f"{samples} random states in the attraction estimate with timers in their intervals (random search, "
                  f"no local refinement); worst U' + aU = {worst:.3e} (relative)", None if ok else witness)
