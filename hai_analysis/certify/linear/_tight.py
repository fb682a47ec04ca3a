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

The trigger this implies beyond ``tau`` (time regularisation, docs/model.md, flow and jump sets):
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

from dataclasses import dataclass, replace

import numpy as np

from ..._errors import ParameterError
from ._hinf import balance_diagonal
from ._loop import LinearLoop
from ..core import float_margins
from ..core._status import CertificateStatus, Margin, NumericalError, SolveOutcome
from ._tight_claims import tight_claims
from ._tight_sdp import TightSDP, cascade_basis

__all__ = ["TightSolution", "tight_feasible", "tight_tau", "tight_margins", "tight_claims", "TIMERS", "reduced_rows",
           "default_segments", "resolve_segments", "check_tight_size"]

#: Grid segments of P(eta) on [0, tau].
TIGHT_GRID_SEGMENTS = 12
#: Normalised ``tau omega`` below which a requested tau that does not solve is certified through a larger one
#: (the claim is monotone in tau; the fixed relative jump margin makes the SDP infeasible at tiny tau).
TIGHT_MONOTONE_TAU_N = 0.05
#: Bisection steps on tau (relative resolution 2**-steps of the bracket).
TIGHT_BISECTION_STEPS = 9
#: Jump LMIs ask P(eta_k) - J'P(0)J >= JUMP_MARGIN * (k/N) P(eta_k) (scale-free strictness).
JUMP_MARGIN = 1e-3
#: Weight of the driven block in the lifted candidate: ``rho = 1 / (divisor tau_n ||F21||^2)`` (capped at 1).
CASCADE_WEIGHT_DIVISOR = 8.0
#: Statuses of the reduced solve after which the unreduced SDP is tried at the same tau.
RETRY_FULL = (CertificateStatus.SOLVER_INACCURATE, CertificateStatus.SOLVER_ERROR)
#: Largest ``n + p`` for that retry (Clarabel's KKT memory grows like ``(n + p)^4`` per cone: > 17 GB at 60).
RETRY_FULL_MAX_ROWS = 24
#: Largest reduced SDP (``n + rank(BK)`` rows) solved on the full grid of :data:`TIGHT_GRID_SEGMENTS`.
TIGHT_FULL_GRID_MAX_ROWS = 24
#: Largest reduced SDP the tight method attempts at all.  Between :data:`TIGHT_FULL_GRID_MAX_ROWS` and
#: this size the grid is coarse (:data:`TIGHT_LARGE_SEGMENTS` by default, at most
#: :data:`TIGHT_LARGE_MAX_SEGMENTS`): the 30-state loop of the tests (38 rows) takes about 40 s per solve
#: with 2 segments and about 3.5 minutes with 4 (faer, shared 2-core machine); above 40 rows the cost per
#: interior-point iteration (dense ``(d (d + 1) / 2)^2`` KKT blocks per cone) grows past minutes.
TIGHT_MAX_ROWS = 40
#: Default grid of P(eta) for a reduced SDP above :data:`TIGHT_FULL_GRID_MAX_ROWS` rows.
TIGHT_LARGE_SEGMENTS = 2
#: Largest grid accepted for a reduced SDP above :data:`TIGHT_FULL_GRID_MAX_ROWS` rows.
TIGHT_LARGE_MAX_SEGMENTS = 4
#: Bisection steps above :data:`TIGHT_FULL_GRID_MAX_ROWS` rows (resolution 1/32 of the bracket).
TIGHT_LARGE_BISECTION_STEPS = 5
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
    """Recompute, with numpy, the margin of every claim of :func:`tight_claims`."""
    return float_margins(tight_claims(loop, P, tau / (len(P) - 1), timer))


class _TightProblem:
    """The SDP for one loop and grid, assembled once (:class:`~._tight_sdp.TightSDP`), solved at any ``tau``.

    Solved in balanced, time-normalised coordinates: ``xi = T xi~`` with ``T = diag(t)``
    (:func:`~hai_analysis.certify.linear._hinf.balance_diagonal` of ``F``), ``F~ = T^-1 F T``, and time measured in units of
    ``1/omega``, ``omega = ||F~||_2`` (the parameter is ``tau omega``).  The flow LMI asks
    ``dP/deta + F'P + PF <= -omega I`` (``-I`` in normalised time), so the SDP is the same for
    ``A, B -> s A, s B`` up to rounding and its ``tau`` scales by ``1/s``.  ``P_k = T^-T P~_k T^-1``
    is mapped back and every margin is recomputed in the loop's own coordinates.

    Reduction (a restriction of the search to ``P`` block diagonal in these coordinates; the claim and
    its recheck are unchanged): in the orthogonal coordinates
    ``e~ = V [a; b]`` of :func:`~._tight_sdp.cascade_basis` the components ``b`` (the null space of the
    ``e`` columns of ``F~``, ``ker(BK)``) are driven by ``[x; a]`` and read by nothing, and a sample resets
    them.  The SDP is solved for ``[x; a]`` only (``n + rank(BK)`` rows instead of ``n + p``) and the
    candidate is completed by ``rho_k I`` on ``b`` (:meth:`_lift`).  If that solve is inaccurate or fails,
    the unreduced SDP is tried at the same ``tau`` when it has at most :data:`RETRY_FULL_MAX_ROWS` rows.
    """

    def __init__(self, loop: LinearLoop, segments: int, timer: str):
        F, J = loop.flow_matrix(), loop.jump_matrix()
        self.t, self.omega, Fn = _normalised(F)
        n, d = loop.n_states, F.shape[0]
        V, r = cascade_basis(Fn, n)
        self.Z = np.eye(d)
        self.Z[n:, n:] = V                                   # xi~ = Z zeta, zeta = [x; a; b], Z orthogonal
        Fz = self.Z.T @ Fn @ self.Z
        self.keep = n + r
        self.F21 = Fz[self.keep:, :self.keep]                # b' = F21 [x; a]: b is driven, never read
        Jr = np.zeros((self.keep, self.keep))
        Jr[:n, :n] = np.eye(n)
        self.sdp = TightSDP(Fz[:self.keep, :self.keep], Jr, n, segments, timer, JUMP_MARGIN)
        self._Fn, self._J, self._full = Fn, J, None         # the unreduced SDP, built on first need
        self.loop, self.timer, self.segments = loop, timer, int(segments)

    def check_size(self) -> "_TightProblem":
        """Refuse, before any solve, an SDP too large for its grid (see :func:`tight_size_limits`)."""
        check_tight_size(self.loop.name, self.keep, self.segments)
        return self

    def _lift(self, Pr: list[np.ndarray], tau_n: float) -> list[np.ndarray]:
        """``P~_k`` (normalised, balanced) from the reduced solution: ``Z blockdiag(P_r,k, rho_k I) Z'``.

        ``rho_k = rho (2 - k/N)`` (elapsed) or ``rho (1 + k/N)`` (remaining) decreases along the flow at the
        normalised rate ``rho``; with ``rho_k <= 2 rho`` the Schur complement of the flow LMI's ``b`` block
        costs at most ``4 rho tau_n^2 ||F21||^2 <= (4 / CASCADE_WEIGHT_DIVISOR) tau_n``, half of the
        reduced LMI's margin ``tau_n``.  Only a candidate: every margin is recomputed afterwards.
        """
        d, keep, N = self.Z.shape[0], self.keep, self.segments
        if keep == d:       # nothing to complete, but the solution is still in the rotated coordinates zeta
            return [self.Z @ Pk @ self.Z.T for Pk in Pr]
        g2 = float(np.linalg.norm(self.F21, 2)) ** 2
        rho = 1.0 if g2 == 0.0 else min(1.0, 1.0 / (CASCADE_WEIGHT_DIVISOR * tau_n * g2))
        out = []
        for k, Pk in enumerate(Pr):
            Pz = np.zeros((d, d))
            Pz[:keep, :keep] = Pk
            frac = 2.0 - k / N if self.timer == "elapsed" else 1.0 + k / N
            Pz[keep:, keep:] = rho * frac * np.eye(d - keep)
            out.append(self.Z @ Pz @ self.Z.T)
        return out

    def solve(self, tau: float) -> TightSolution:
        tau_n = float(tau) * self.omega
        block = f"tight method (timer={self.timer}, tau={tau:.6g})"
        out, Pr = self.sdp.solve(tau_n, block)
        Pn = None if Pr is None else self._lift(Pr, tau_n)
        if out.status in RETRY_FULL and self.keep < self.Z.shape[0] <= RETRY_FULL_MAX_ROWS:
            # another formulation of the same LMIs: the unreduced SDP (the solver discipline of issue 8)
            if self._full is None:
                self._full = TightSDP(self._Fn, self._J, self.loop.n_states, self.segments, self.timer,
                                      JUMP_MARGIN)
            first = out
            out, Pn = self._full.solve(tau_n, f"{block}, unreduced after '{first.cvxpy_status}'")
            out = SolveOutcome(out.status, out.reason, out.cvxpy_status, first.solve_time + out.solve_time)
        if out.status is not CertificateStatus.CERTIFIED or Pn is None:
            return TightSolution(out.status, out.reason, tau, None, (), out.solve_time)
        ti = 1.0 / self.t
        P = []
        for Pt in Pn:
            Pk = 0.5 * (Pt + Pt.T) * ti[:, None] * ti[None, :]     # T^-T P~ T^-1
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


def _normalised(F: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Balancing ``t`` (``T = diag(t)``), ``omega = ||T^-1 F T||_2`` and ``Fn = T^-1 F T / omega``."""
    if not np.all(np.isfinite(F)):
        raise NumericalError("tight method: the flow matrix F is not finite")
    scale = balance_diagonal(F)
    Fb = F * (scale[None, :] / scale[:, None])          # T^-1 F T
    omega = float(np.linalg.norm(Fb, 2))
    omega = omega if np.isfinite(omega) and omega > 0 else 1.0
    return scale, omega, Fb / omega


def reduced_rows(loop: LinearLoop) -> int:
    """Rows of the tight method's reduced SDP: ``n + rank(BK)`` (see :class:`_TightProblem`)."""
    Fn = _normalised(loop.flow_matrix())[2]
    return loop.n_states + cascade_basis(Fn, loop.n_states)[1]


def resolve_segments(loop: LinearLoop, segments: int | None, timer: str) -> tuple[int, int]:
    """``(segments, rows)``: the grid to use (the default of :func:`default_segments` when ``None``)
    and the reduced SDP's rows; argument errors raise :class:`ParameterError`."""
    if not isinstance(loop, LinearLoop):
        raise ParameterError(f"loop must be a LinearLoop; got {type(loop).__name__}")
    rows = reduced_rows(loop)
    segments = default_segments(rows) if segments is None else segments
    _check_args(loop, segments, timer)
    return int(segments), rows


def default_segments(rows: int) -> int:
    """Grid of ``P(eta)`` for a reduced SDP of ``rows`` rows: the full grid up to
    :data:`TIGHT_FULL_GRID_MAX_ROWS`, :data:`TIGHT_LARGE_SEGMENTS` above."""
    return TIGHT_GRID_SEGMENTS if rows <= TIGHT_FULL_GRID_MAX_ROWS else TIGHT_LARGE_SEGMENTS


def default_steps(rows: int) -> int:
    """Bisection steps for a reduced SDP of ``rows`` rows (fewer for the large, slow solves)."""
    return TIGHT_BISECTION_STEPS if rows <= TIGHT_FULL_GRID_MAX_ROWS else TIGHT_LARGE_BISECTION_STEPS


def check_tight_size(name: str, rows: int, segments: int) -> None:
    """Raise :class:`ParameterError` for an SDP the tight method does not attempt.

    Up to :data:`TIGHT_FULL_GRID_MAX_ROWS` rows any grid; up to :data:`TIGHT_MAX_ROWS` rows at most
    :data:`TIGHT_LARGE_MAX_SEGMENTS` segments; above, nothing.
    """
    if rows > TIGHT_MAX_ROWS:
        raise ParameterError(
            f"the tight method's SDP for {name} has {rows} rows (n + rank(BK)), above its limit "
            f"of {TIGHT_MAX_ROWS} (TIGHT_MAX_ROWS): each interior-point iteration would take minutes and "
            "gigabytes. Fix: use method 'closed-form' (any size), or reduce the loop")
    if rows > TIGHT_FULL_GRID_MAX_ROWS and segments > TIGHT_LARGE_MAX_SEGMENTS:
        raise ParameterError(
            f"the tight method's SDP for {name} has {rows} rows (n + rank(BK)), above "
            f"{TIGHT_FULL_GRID_MAX_ROWS} (TIGHT_FULL_GRID_MAX_ROWS): at most {TIGHT_LARGE_MAX_SEGMENTS} segments "
            f"(TIGHT_LARGE_MAX_SEGMENTS); got {segments}. Fix: segments <= {TIGHT_LARGE_MAX_SEGMENTS} "
            f"(default {TIGHT_LARGE_SEGMENTS})")


def tight_feasible(loop: LinearLoop, tau: float, segments: int | None = None,
                   timer: str = "elapsed") -> TightSolution:
    """Solve the tight-method LMIs at one ``tau`` and recheck every margin.

    ``segments`` defaults to :func:`default_segments` of the reduced SDP's size (12 up to
    :data:`TIGHT_FULL_GRID_MAX_ROWS` rows, 2 above); a loop above :data:`TIGHT_MAX_ROWS` rows is refused
    with :class:`ParameterError` before any work.

    Examples
    --------
    >>> from hai_analysis.certify import LinearLoop
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]])
    >>> tight_feasible(loop, 0.3).status.name
    'CERTIFIED'
    """
    if not tau > 0:
        raise ParameterError(f"tau must be > 0; got {tau!r}")
    segments = resolve_segments(loop, segments, timer)[0]
    prob = _TightProblem(loop, segments, timer).check_size()
    sol = prob.solve(tau)
    floor = TIGHT_MONOTONE_TAU_N / prob.omega
    if sol.status is CertificateStatus.CERTIFIED or tau >= floor:
        return sol
    # The claim is monotone in tau: a certificate for intervals in (0, tau'] covers (0, tau] for tau < tau'.
    # Below tau' omega = TIGHT_MONOTONE_TAU_N the jump margin (fixed, relative) outgrows what the flow allows.
    up = prob.solve(floor)
    if up.status is not CertificateStatus.CERTIFIED:
        return sol
    return replace(up, reason=f"{up.reason}; certified at tau = {floor:.6g} s, above the requested {tau:.6g} s: "
                              f"the claim for every interval in (0, {floor:.6g}] contains the one for (0, {tau:.6g}] "
                              f"(the SDP at the requested tau: {sol.reason})", solve_time=sol.solve_time + up.solve_time)


def tight_tau(loop: LinearLoop, tau_max: float, segments: int | None = None, timer: str = "elapsed",
              steps: int | None = None) -> tuple[TightSolution | None, list[TightSolution]]:
    """Bisect on ``tau`` in ``(0, tau_max]`` for the largest certified value.

    ``tau_max`` is normally :func:`exact_periodic_limit` (no sound tau can
    exceed it).  Any non-certified solve counts as "not feasible" for the
    bisection.  Returns the best certified solution (or ``None``) and the trace.
    ``segments`` and ``steps`` default by the reduced SDP's size (:func:`default_segments`,
    :func:`default_steps`).
    """
    segments, rows = resolve_segments(loop, segments, timer)
    steps = default_steps(rows) if steps is None else int(steps)
    prob = _TightProblem(loop, segments, timer).check_size()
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
