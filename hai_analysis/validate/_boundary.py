"""Empirical stability boundary: the largest tau at which every simulated trajectory still converges.

Method.  The verdict at one ``tau`` is "stable" when every trajectory from
every initial state under every sampling pattern (the nominal trigger rule
with each order of simultaneous jumps) meets the convergence criterion at the
horizon.  The verdict is evaluated on a grid of ``grid_points`` values in
``[tau_lo, tau_hi]``; bisection then refines the bracket between the last
stable grid point before the first unstable one and that unstable point
until it is narrower than ``tol``.  Bisection assumes the verdict is monotone
in tau (stable below the boundary, unstable above); every evaluated point is
checked against that, and stable points above an unstable one are reported
in :attr:`BoundaryResult.non_monotone`, never hidden.

Criteria (named tolerances):

* the paper's commander block (a :class:`~hai_analysis.loop.ClosedLoop`):
  ``max(|P - P*|, |T - T*|) <= COMMANDER_TOL`` at the horizon, with ``A_c =
  (P*, T*)`` from :func:`~hai_analysis.reporting.commander_equilibrium`;
* a generic :class:`~hai_analysis.simulate.HybridSystem`:
  ``|x(T)| <= DECAY_FRACTION |x(0)|`` over the non-timer states.

A run that ends early (non-finite state, too many jumps, ...) is unstable.
Both criteria depend on the horizon: a slowly converging loop near the
boundary needs a long horizon, so the empirical boundary is a lower estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .._errors import ParameterError
from ..reporting import CONVERGENCE_TOL

__all__ = ["BoundaryResult", "empirical_boundary", "commander_converges", "norm_decays",
           "COMMANDER_TOL", "DECAY_FRACTION", "BOUNDARY_GRID_POINTS", "SAMPLERS"]

#: Commander block: converged when ``max(|P-P*|, |T-T*|)`` at the horizon is at most this.
COMMANDER_TOL = CONVERGENCE_TOL
#: Generic system: converged when the state norm at the horizon is at most this fraction of its initial value.
DECAY_FRACTION = 0.1
#: Points of the grid on which the verdict is evaluated before bisection.
BOUNDARY_GRID_POINTS = 9
#: Which minimum inter-sample times a :class:`ClosedLoop` boundary varies.
SAMPLERS = {"both": ("tau_p", "tau_c"), "plant": ("tau_p",), "commander": ("tau_c",)}
#: Prefix of timer states, left out of the generic norm.
TIMER_PREFIX = "eta"

Criterion = Callable[[Any, np.ndarray], tuple[bool, float]]


def commander_converges(loop, params, tol: float = COMMANDER_TOL) -> tuple[Criterion, float, str]:
    """The commander-block criterion: ``(criterion, threshold, metric name)``.

    ``criterion(traj, z0) -> (converged, metric)`` with metric
    ``max(|P - P*|, |T - T*|)`` at the end and ``A_c`` from
    :func:`~hai_analysis.reporting.commander_equilibrium` at ``params``.
    """
    from ..reporting import commander_equilibrium

    P_star, T_star, _ = commander_equilibrium(loop, dict(params or {}))

    def criterion(traj, z0) -> tuple[bool, float]:
        d = float(max(abs(traj.state("P")[-1] - P_star), abs(traj.state("T")[-1] - T_star)))
        return bool(traj.success and np.isfinite(d) and d <= tol), d

    return criterion, tol, "max(|P-P*|, |T-T*|) at horizon"


def norm_decays(system, states: Sequence[str] | None = None, fraction: float = DECAY_FRACTION
                ) -> tuple[Criterion, float, str]:
    """The generic criterion: ``|x(T)| / |x(0)| <= fraction`` over ``states`` (default: all but timers)."""
    names = list(states) if states is not None else [n for n in system.state_names if not n.startswith(TIMER_PREFIX)]
    idx = [system.state_names.index(n) for n in names]

    def criterion(traj, z0) -> tuple[bool, float]:
        n0 = float(np.linalg.norm(np.asarray(z0)[idx]))
        ratio = float(np.linalg.norm(traj.x[-1, idx]) / n0) if n0 > 0 else float("nan")
        return bool(traj.success and np.isfinite(ratio) and ratio <= fraction), ratio

    return criterion, fraction, "|x(T)| / |x(0)|"


@dataclass(frozen=True, eq=False)
class BoundaryResult:
    """An empirical stability boundary (see :func:`empirical_boundary`).

    Attributes
    ----------
    tau : float
        Largest tau verified stable below the first unstable one (``nan`` if
        ``tau_lo`` is already unstable; ``tau_hi`` if nothing failed).
    bracket : tuple of float
        ``(stable, unstable)`` at the end of bisection (``inf`` if unbracketed).
    taus, stable, worst_metric : numpy.ndarray
        Every evaluated tau (sorted), its verdict and the worst metric over
        initial states and patterns.
    threshold : float
        Metric threshold of the criterion; ``metric`` names the metric.
    non_monotone : numpy.ndarray
        Stable taus above the smallest unstable tau: where the monotonicity
        bisection assumes fails.  Empty when the verdicts are monotone.
    certified_tau : float or None
        A certified bound to compare with.
    sampler, patterns, horizon, status
        What was varied, the sampling patterns, the horizon and a sentence.
    """

    tau: float
    bracket: tuple[float, float]
    taus: np.ndarray
    stable: np.ndarray
    worst_metric: np.ndarray
    threshold: float
    metric: str
    non_monotone: np.ndarray
    certified_tau: float | None
    sampler: str
    patterns: tuple[str, ...]
    horizon: float
    status: str

    @property
    def conservatism_ratio(self) -> float:
        """``tau / certified_tau``: >= 1 for a sound certificate, 1 when tight (``nan`` without one)."""
        if self.certified_tau is None or not np.isfinite(self.tau):
            return float("nan")
        return float(self.tau / self.certified_tau)

    @property
    def monotone(self) -> bool:
        """Whether every evaluated verdict agrees with a single boundary."""
        return self.non_monotone.size == 0

    def to_pandas(self):
        """The evaluated points: ``tau, stable, worst_metric, non_monotone``."""
        import pandas as pd

        return pd.DataFrame({"tau": self.taus, "stable": self.stable, "worst_metric": self.worst_metric,
                             "non_monotone": np.isin(self.taus, self.non_monotone)})

    def plot(self, ax=None) -> dict[str, Any]:
        """Worst metric against tau with the threshold, the empirical boundary and the certified tau.

        Returns
        -------
        dict
            ``{"stable", "unstable", "non_monotone", "threshold", "boundary", "certified"}`` artists
            (``None`` where absent) and ``"axes"``.
        """
        from ._boundary_plot import plot_boundary

        return plot_boundary(self, ax=ax)


def _jump_orders(system, patterns, is_loop: bool) -> dict[str, tuple[int, ...]]:
    names = tuple(jc.name for jc in system.jumps)
    nominal = tuple(system.jump_order) if system.jump_order is not None else tuple(range(len(names)))
    if patterns is None:
        patterns = ("plant-first", "commander-first") if is_loop else (("nominal", "reversed") if len(names) > 1
                                                                      else ("nominal",))
    orders = {}
    for pat in patterns:
        if isinstance(pat, str) and pat.endswith("-first") and pat[:-len("-first")] in names:
            first = names.index(pat[:-len("-first")])
            orders[pat] = (first,) + tuple(k for k in nominal if k != first)
        elif pat == "nominal":
            orders[pat] = nominal
        elif pat == "reversed":
            orders[pat] = nominal[::-1]
        else:
            raise ParameterError(f"unknown sampling pattern {pat!r}; use 'nominal', 'reversed' or "
                                 f"'<component>-first' with a component of {', '.join(names)}")
    return orders


def _tau_names(system, sampler: str, is_loop: bool) -> tuple[str, ...]:
    if is_loop or sampler in ("plant", "commander"):
        if sampler not in SAMPLERS:
            raise ParameterError(f"sampler must be one of {', '.join(SAMPLERS)}; got {sampler!r}")
        names = SAMPLERS[sampler]
    else:
        if sampler != "both":
            raise ParameterError(f"sampler must be one of {', '.join(SAMPLERS)}; got {sampler!r}")
        names = tuple(n for n in system.param_names if n == "tau" or n.startswith("tau_"))
    missing = [n for n in names if n not in system.param_names] or ([] if names else ["tau"])
    if missing:
        raise ParameterError(f"{system.name} has no parameter {', '.join(missing)}; sampler={sampler!r} varies "
                             f"{', '.join(names) or 'tau'}; its parameters are {', '.join(system.param_names)}")
    return names


def empirical_boundary(system, initial_states, *, sampler: str = "both", tau_lo: float, tau_hi: float,
                       tol: float, patterns: Sequence[str] | None = None, horizon: float,
                       params: dict[str, float] | None = None, certified_tau: float | None = None,
                       criterion: tuple[Criterion, float, str] | None = None,
                       grid_points: int = BOUNDARY_GRID_POINTS, settings=None) -> BoundaryResult:
    """The largest tau at which every simulated trajectory converges (grid, then bisection).

    Parameters
    ----------
    system : ClosedLoop or HybridSystem
        The paper's loop (commander criterion) or any hybrid system (norm criterion).
    initial_states : sequence of array_like or of str
        Initial states; for a ``ClosedLoop`` also mission names (``"A"``, ...).
    sampler : {"both", "plant", "commander"}
        Which tau to vary: ``tau_p = tau_c = tau``, ``tau_p`` or ``tau_c`` (the
        other keeps its value in ``params``).  A generic system with
        ``"both"`` varies every parameter named ``tau`` or ``tau_*``.
    tau_lo, tau_hi : float
        Search interval, ``0 < tau_lo < tau_hi``.
    tol : float
        Width of the final bisection bracket (s).
    patterns : sequence of str, optional
        Jump orders: ``"<component>-first"`` (``"plant-first"``,
        ``"commander-first"``), ``"nominal"``, ``"reversed"``.  Default: both
        orders for two samplers, ``"nominal"`` for one.
    horizon : float
        Simulated time of every run (s).
    params : dict, optional
        Other parameter overrides (e.g. ``{"tau_p": 0.1}``).
    certified_tau : float, optional
        A certified bound, reported as :attr:`BoundaryResult.conservatism_ratio`.
    criterion : tuple, optional
        ``(criterion, threshold, name)`` as from :func:`commander_converges` or
        :func:`norm_decays`; chosen from the system type when omitted.
    grid_points : int
        Grid size before bisection (:data:`BOUNDARY_GRID_POINTS`).
    settings : SimulationSettings, optional
        Simulator settings.

    Returns
    -------
    BoundaryResult

    Examples
    --------
    >>> from hai_analysis.library import classical_etc_loop
    >>> sys = classical_etc_loop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], sigma=0.0)
    >>> res = empirical_boundary(sys, [[1, 0, 1, 0, 0]], tau_lo=0.05, tau_hi=1.0, tol=0.01,
    ...                          horizon=60.0, certified_tau=0.16186)   # doctest: +SKIP
    >>> round(res.tau, 2), round(res.conservatism_ratio, 1)               # doctest: +SKIP
    """
    from ..loop import ClosedLoop
    from ..simulate import Simulator

    is_loop = isinstance(system, ClosedLoop)
    hybrid = system.hybrid if is_loop else system
    if not (0 < tau_lo < tau_hi) or not np.isfinite(tau_hi) or not tol > 0:
        raise ParameterError(f"need 0 < tau_lo < tau_hi and tol > 0; got tau_lo={tau_lo}, tau_hi={tau_hi}, tol={tol}")
    if grid_points < 2:
        raise ParameterError(f"grid_points must be >= 2; got {grid_points}")
    tau_names = _tau_names(hybrid, sampler, is_loop)
    orders = _jump_orders(hybrid, patterns, is_loop)
    params = dict(params or {})
    base = hybrid.params(params)
    z0s = []
    for z in initial_states:
        if isinstance(z, str):
            if not is_loop:
                raise ParameterError(f"initial state {z!r}: mission names need a ClosedLoop")
            from ..library import mission_initial_state

            z = mission_initial_state(system, z, base)
        z0s.append(np.asarray(z, dtype=float))
    if not z0s:
        raise ParameterError("initial_states is empty; give at least one initial state")
    if criterion is None:
        criterion = commander_converges(system, params) if is_loop else norm_decays(hybrid)
    check, threshold, metric_name = criterion
    sims = {name: Simulator(hybrid.with_jump_order(order), settings) for name, order in orders.items()}
    evaluated: dict[float, tuple[bool, float]] = {}

    def verdict(tau: float) -> bool:
        p = hybrid.params({**params, **{n: tau for n in tau_names}})
        worst, ok = -np.inf, True
        for sim in sims.values():
            for z0 in z0s:
                good, metric = check(sim.run(z0, (0.0, horizon), params=p), z0)
                ok &= good
                worst = max(worst, metric if np.isfinite(metric) else np.inf)
        evaluated[float(tau)] = (ok, worst)
        return ok

    grid = np.linspace(tau_lo, tau_hi, grid_points)
    flags = [verdict(t) for t in grid]
    if not flags[0]:
        tau, bracket, status = float("nan"), (float("nan"), float(tau_lo)), "unstable already at tau_lo"
    elif all(flags):
        tau, bracket, status = float(tau_hi), (float(tau_hi), float("inf")), "no failure up to tau_hi (unbracketed)"
    else:
        first = flags.index(False)
        lo, hi = float(grid[first - 1]), float(grid[first])
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if verdict(mid) else (lo, mid)
        tau, bracket, status = lo, (lo, hi), "bracketed"
    taus = np.array(sorted(evaluated))
    stable = np.array([evaluated[t][0] for t in taus])
    worst = np.array([evaluated[t][1] for t in taus])
    unstable_taus = taus[~stable]
    non_mono = taus[stable & (taus > unstable_taus.min())] if unstable_taus.size else np.zeros(0)
    if non_mono.size:
        status += f"; NOT monotone: stable at {', '.join(f'{t:.4g}' for t in non_mono)} above an unstable tau"
    return BoundaryResult(tau, bracket, taus, stable, worst, float(threshold), metric_name, non_mono,
                          None if certified_tau is None else float(certified_tau), sampler, tuple(orders),
                          float(horizon), status)
