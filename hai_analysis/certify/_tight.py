"""Timer-dependent quadratic Lyapunov function for linear ZOH loops (the tight method).

With ``xi = [x; e]``, flow ``xi' = F xi`` and reset ``xi+ = J xi`` (``e+ = 0``),
search ``U(xi, eta) = xi' P(eta) xi`` with ``P`` piecewise linear on the grid
``eta_k = k tau / N`` (``k = 0..N``), decision variables ``P_k = P(eta_k)``.

Soundness of the grid (why finitely many LMIs prove a statement on all of ``[0, tau]``):

* On segment ``[eta_k, eta_k+1]`` the slope ``dP/deta = (P_k+1 - P_k)/h`` is
  constant, so ``Q(eta) = dP/deta + F'P(eta) + P(eta)F`` is **affine** in
  ``eta``; a convex combination of two negative definite matrices is negative
  definite, so ``Q(eta_k) < 0`` and ``Q(eta_k+1) < 0`` (each with the
  segment's slope) give ``Q < 0`` on the whole segment.
* Likewise ``P_k > 0`` at the grid points gives ``P(eta) > 0`` everywhere, and
  the jump inequalities at grid points extend to each segment (affine in
  ``eta``).

Timer ``"elapsed"`` (default; ``eta`` = time since the last sample):
``P(0)`` has a zero ``x``–``e`` block (this is forced by the jump inequality at
``eta -> 0``) and ``P(eta_k) - J'P(0)J > 0`` for ``k = 1..N``.  Then ``U``
decreases along flows for ``eta in [0, tau]`` and does not increase at a sample
taken at any ``eta in (0, tau]``: **every** sampling sequence with
inter-sample intervals in ``(0, tau]`` (and ``t_k -> inf``) is GES.  Periodic
sampling with any period ``<= tau`` is such a sequence, so the certified
``tau`` can never exceed :func:`exact_periodic_limit` (a built-in sanity check).

The trigger this implies beyond ``tau`` (time regularisation, PAPER-NOTES 2.1):
while ``eta >= tau`` freeze ``P = P(tau)`` and sample when
``xi'(F'P(tau) + P(tau)F + sigma P(tau)) xi >= 0`` for a chosen ``sigma > 0``,
i.e. ``D = {eta >= tau} ∩ {decrease of xi'P(tau)xi no longer guaranteed}``;
the sample is covered by ``P(tau) - J'P(0)J > 0``.

Timer ``"remaining"`` (Briat 2013's range dwell-time form): ``P`` is indexed
by the time left to the next sample, the flow LMI carries ``-dP/deta`` and
the jump LMI is ``P(0) - J'P(eta_k)J > 0``; it certifies the same class of
sequences (intervals in ``(0, tau]``) but is not causal for triggering.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .._errors import ParameterError
from ._hinf import balance_diagonal
from ._loop import LinearLoop
from ._status import CertificateStatus, Margin, NumericalError, margin_of, solve_problem

__all__ = ["TightSolution", "tight_feasible", "tight_tau", "tight_margins", "TIMERS"]

#: Grid segments of P(eta) on [0, tau].
TIGHT_GRID_SEGMENTS = 12
#: Bisection steps on tau (relative resolution 2**-steps of the bracket).
TIGHT_BISECTION_STEPS = 9
#: Jump LMIs ask P(eta_k) - J'P(0)J >= JUMP_MARGIN * (k/N) P(eta_k) (scale-free strictness).
JUMP_MARGIN = 1e-3
TIMERS = ("elapsed", "remaining")


@dataclass(frozen=True)
class TightSolution:
    """Outcome of one tight-method feasibility solve at ``tau`` (``P`` in original coordinates)."""

    status: CertificateStatus
    reason: str
    tau: float
    P: tuple[np.ndarray, ...] | None
    margins: tuple[Margin, ...]
    solve_time: float


def tight_margins(loop: LinearLoop, P, tau: float, timer: str = "elapsed") -> tuple[Margin, ...]:
    """Recompute every asserted matrix inequality of the tight method with numpy.

    Each margin is ``lambda_min`` of the matrix claimed positive definite:
    ``P_k``; ``-(dP/deta +- ... )`` at both ends of each segment (written
    ``-Q`` so all claims read ``> 0``); and the jump matrices.
    """
    F, J = loop.flow_matrix(), loop.jump_matrix()
    N = len(P) - 1
    h = tau / N
    sign = 1.0 if timer == "elapsed" else -1.0
    out = [margin_of(f"P({k}) > 0", P[k]) for k in range(N + 1)]
    for k in range(N):
        dP = (P[k + 1] - P[k]) / h
        for end, Q in (("start", P[k]), ("end", P[k + 1])):
            out.append(margin_of(f"flow segment {k} {end}", -(sign * dP + F.T @ Q + Q @ F)))
    for k in range(1, N + 1):
        jm = P[k] - J.T @ P[0] @ J if timer == "elapsed" else P[0] - J.T @ P[k] @ J
        out.append(margin_of(f"jump at eta_{k}", jm))
    return tuple(out)


class _TightProblem:
    """The SDP for one loop and grid, with ``tau`` as a cvxpy Parameter (compiled once).

    Solved in balanced, time-normalised coordinates: ``xi = T xi~`` with ``T = diag(t)``
    (:func:`~hai_analysis.certify._hinf.balance_diagonal` of ``F``), ``F~ = T^-1 F T``, and time measured in units of
    ``1/omega``, ``omega = ||F~||_2`` (the parameter is ``tau omega``).  The flow LMI asks
    ``dP/deta + F'P + PF <= -omega I`` (``-I`` in normalised time), so the SDP is the same for
    ``A, B -> s A, s B`` up to rounding and its ``tau`` scales by ``1/s``.  ``P_k = T^-T P~_k T^-1``
    is mapped back and every margin is recomputed in the loop's own coordinates.
    """

    def __init__(self, loop: LinearLoop, segments: int, timer: str):
        F, J = loop.flow_matrix(), loop.jump_matrix()
        if not np.all(np.isfinite(F)):
            raise NumericalError("tight method: the flow matrix F is not finite")
        scale = balance_diagonal(F)
        self.t = scale
        Fb = F * (scale[None, :] / scale[:, None])          # T^-1 F T
        omega = float(np.linalg.norm(Fb, 2))
        self.omega = omega if np.isfinite(omega) and omega > 0 else 1.0
        Fn = Fb / self.omega
        d, n = F.shape[0], loop.n_states
        eye = np.eye(d)
        self.tau_n = cp.Parameter(nonneg=True, value=1.0)   # tau * omega
        self.P = [cp.Variable((d, d), symmetric=True) for _ in range(segments + 1)]
        s = cp.Variable()
        cons = [self.P[0][:n, n:] == 0]
        for Pk in self.P:
            cons += [Pk >> eye, Pk << s * eye]
        sign = 1.0 if timer == "elapsed" else -1.0
        for k in range(segments):
            dPs = segments * (self.P[k + 1] - self.P[k])           # dP/ds with s = eta/tau
            for Q in (self.P[k], self.P[k + 1]):
                M = sign * dPs + self.tau_n * (Fn.T @ Q + Q @ Fn)
                cons.append(0.5 * (M + M.T) << -self.tau_n * eye)   # i.e. dP/deta + F'P + PF <= -omega I
        for k in range(1, segments + 1):
            jm = self.P[k] - J.T @ self.P[0] @ J if timer == "elapsed" else self.P[0] - J.T @ self.P[k] @ J
            cons.append(0.5 * (jm + jm.T) >> JUMP_MARGIN * (k / segments) * self.P[k])
        self.problem = cp.Problem(cp.Minimize(s), cons)
        self.loop, self.timer = loop, timer

    def solve(self, tau: float) -> TightSolution:
        self.tau_n.value = float(tau) * self.omega
        out = solve_problem(self.problem, f"tight method (timer={self.timer}, tau={tau:.6g})")
        if out.status is not CertificateStatus.CERTIFIED:
            return TightSolution(out.status, out.reason, tau, None, (), out.solve_time)
        ti = 1.0 / self.t
        P = []
        for var in self.P:
            Pk = 0.5 * (var.value + var.value.T) * ti[:, None] * ti[None, :]     # T^-T P~ T^-1
            P.append(0.5 * (Pk + Pk.T))
        if not all(np.all(np.isfinite(Pk)) for Pk in P):
            return TightSolution(CertificateStatus.NUMERICAL_ERROR, "tight method: P mapped back to the loop's "
                                 "coordinates is not finite", tau, None, (), out.solve_time)
        n = self.loop.n_states
        P[0][:n, n:] = 0.0          # structural zero block of P(0), exact by construction
        P[0][n:, :n] = 0.0
        margins = tight_margins(self.loop, P, tau, self.timer)
        bad = [m for m in margins if not m.ok]
        if bad:
            m = bad[0]
            return TightSolution(CertificateStatus.NOT_CERTIFIED,
                                 f"tight method: recomputed margin of '{m.name}' is {m.value:.3e}, "
                                 f"needs > {m.required:.3e}", tau, tuple(P), margins, out.solve_time)
        return TightSolution(CertificateStatus.CERTIFIED, f"tight method: all {len(margins)} margins hold",
                             tau, tuple(P), margins, out.solve_time)


def _check_args(loop: LinearLoop, segments: int, timer: str) -> None:
    if timer not in TIMERS:
        raise ParameterError(f"timer must be one of {TIMERS}; got {timer!r}")
    if int(segments) != segments or segments < 1:
        raise ParameterError(f"segments must be a positive integer; got {segments!r}")
    if not isinstance(loop, LinearLoop):
        raise ParameterError(f"loop must be a LinearLoop; got {type(loop).__name__}")


def tight_feasible(loop: LinearLoop, tau: float, segments: int = TIGHT_GRID_SEGMENTS,
                   timer: str = "elapsed") -> TightSolution:
    """Solve the tight-method LMIs at one ``tau`` and recheck every margin.

    Examples
    --------
    >>> from hai_analysis.certify import LinearLoop
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> tight_feasible(loop, 0.3).status.name
    'CERTIFIED'
    """
    _check_args(loop, segments, timer)
    if not tau > 0:
        raise ParameterError(f"tau must be > 0; got {tau!r}")
    return _TightProblem(loop, segments, timer).solve(tau)


def tight_tau(loop: LinearLoop, tau_max: float, segments: int = TIGHT_GRID_SEGMENTS, timer: str = "elapsed",
              steps: int = TIGHT_BISECTION_STEPS) -> tuple[TightSolution | None, list[TightSolution]]:
    """Bisect on ``tau`` in ``(0, tau_max]`` for the largest certified value.

    ``tau_max`` is normally :func:`exact_periodic_limit` (no sound tau can
    exceed it).  Any non-certified solve counts as "not feasible" for the
    bisection.  Returns the best certified solution (or ``None``) and the trace.
    """
    _check_args(loop, segments, timer)
    prob = _TightProblem(loop, segments, timer)
    lo, hi, best, trace = 0.0, float(tau_max), None, []
    first = prob.solve(hi)
    trace.append(first)
    if first.status is CertificateStatus.CERTIFIED:
        return first, trace
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        sol = prob.solve(mid)
        trace.append(sol)
        if sol.status is CertificateStatus.CERTIFIED:
            lo, best = mid, sol
        else:
            hi = mid
    return best, trace
