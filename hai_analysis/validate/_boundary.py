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
in :attr:`BoundaryResult.non_monotone`, never hidden.  The runs of the whole
grid, and then of each bisection point, are simulated together on the batched
engine (:meth:`~hai_analysis.simulate.Simulator.run_batch`, batches of at most
:data:`BOUNDARY_BATCH`, one call per jump order), which gives each run the arc
it gives alone.

Criteria ``(criterion, threshold, metric name)``, ``criterion(traj, z0) ->
(converged, metric)``: :func:`model_convergence` for a built-in model (its
registry hook, else the generic one), :func:`equilibrium_convergence` for a
:class:`~hai_analysis.loop.ClosedLoop` (distance to its operating point) and
:func:`norm_decays` for a :class:`~hai_analysis.simulate.HybridSystem`.  A
criterion may carry ``criterion.series(traj)``, its metric at every point of
``traj.t`` (sweeps use it for the settle time).  A run that ends early is
unstable.  Every criterion depends on the horizon, so the empirical boundary
is a lower estimate.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._errors import ParameterError
from ._boundary_plot import BoundaryResult

__all__ = ["BoundaryResult", "empirical_boundary", "equilibrium_convergence", "model_convergence", "norm_decays",
           "EQUILIBRIUM_TOL", "EQUILIBRIUM_PARTS", "DECAY_FRACTION", "BOUNDARY_GRID_POINTS", "ALL_SAMPLERS"]

#: Generic loop: converged when ``max |z - z*|`` over :data:`EQUILIBRIUM_PARTS` at the horizon is at most this.
EQUILIBRIUM_TOL = 1e-2
#: Parts of ``z`` compared with the operating point (timers and interface memories are left out).
EQUILIBRIUM_PARTS = ("X", "S", "P", "T", "R")
#: Generic system: converged when the state norm at the horizon is at most this fraction of its initial value.
DECAY_FRACTION = 0.1
#: Points of the grid on which the verdict is evaluated before bisection.
BOUNDARY_GRID_POINTS = 9
#: Most runs simulated together (one batched call per jump order; their arcs are held in memory at a time).
BOUNDARY_BATCH = 64
#: Values of ``sampler`` that vary every sampler's tau together.
ALL_SAMPLERS = ("both", "all")
#: Prefix of timer states of a generic HybridSystem, left out of its norm.
TIMER_PREFIX = "eta"

Criterion = Callable[[Any, np.ndarray], tuple[bool, float]]


def equilibrium_convergence(loop, params=None, tol: float = EQUILIBRIUM_TOL, z_guess=None
                            ) -> tuple[Criterion, float, str]:
    """The generic criterion of a loop: distance to its operating point at the horizon.

    Parameters
    ----------
    loop : ClosedLoop
    params : mapping or array_like, optional
        Parameter overrides or vector at which the operating point is found.
    tol : float
        Threshold on the distance (:data:`EQUILIBRIUM_TOL`, in the states' own units).
    z_guess : array_like, optional
        Start of the Newton search (zeros when omitted).

    Returns
    -------
    tuple
        ``(criterion, tol, metric name)``: metric ``max |z - z*|`` over the
        parts :data:`EQUILIBRIUM_PARTS` of the final state, ``z*`` from
        :func:`~hai_analysis.loop.find_operating_point` (timers and interface
        memories are left out: the operating point does not fix them);
        ``criterion.series(traj)`` is that distance at every point.

    Raises
    ------
    ModelDefinitionError
        No operating point near the guess (a plant driven by a time-varying
        input has none: give the model a ``convergence`` hook instead).
    """
    from ..loop import find_operating_point

    guess = np.zeros(loop.n_z) if z_guess is None else np.asarray(z_guess, dtype=float)
    op = find_operating_point(loop, guess, params=params)
    idx = np.concatenate([np.arange(loop.n_z)[loop.slices[k]] for k in EQUILIBRIUM_PARTS])
    target = np.concatenate([np.atleast_1d(np.asarray(getattr(op, k), dtype=float)).ravel()
                             for k in EQUILIBRIUM_PARTS])

    def series(traj) -> np.ndarray:
        return np.max(np.abs(traj.x[:, idx] - target), axis=1, initial=0.0)

    def criterion(traj, z0) -> tuple[bool, float]:
        d = float(series(traj)[-1])
        return bool(traj.success and np.isfinite(d) and d <= tol), d

    criterion.series = series
    return criterion, float(tol), "max |z - z*| over X, S, P, T, R at horizon"


def model_convergence(spec, loop, params: Mapping[str, float] | None = None) -> tuple[Criterion, float, str]:
    """What "the loop converged" means for a built-in model.

    Parameters
    ----------
    spec : BuiltinModel
        The registry entry (:data:`hai_analysis.library.MODELS`).
    loop : ClosedLoop
        The loop built from it.
    params : mapping, optional
        Parameter overrides (the hook's and the operating point's).

    Returns
    -------
    tuple
        ``spec.convergence(loop, params)`` when the model has the hook, else
        :func:`equilibrium_convergence` searched from the first mission's
        initial state.

    Examples
    --------
    >>> from hai_analysis.library import MODELS, tabuada_loop
    >>> check, tol, metric = model_convergence(MODELS["tabuada2007"], tabuada_loop())
    >>> tol
    0.01
    """
    params = dict(params or {})
    if spec.convergence is not None:
        return spec.convergence(loop, params)
    guess = spec.initial_state(loop, spec.missions[0], loop.param_values(params)) if spec.missions else None
    return equilibrium_convergence(loop, params, z_guess=guess)


def norm_decays(system, states: Sequence[str] | None = None, fraction: float = DECAY_FRACTION
                ) -> tuple[Criterion, float, str]:
    """The criterion of a generic hybrid system: ``|x(T)| / |x(0)| <= fraction``.

    Parameters
    ----------
    system : HybridSystem
    states : sequence of str, optional
        States in the norm (default: all but the timers ``eta*``).
    fraction : float
        Threshold (:data:`DECAY_FRACTION`).

    Returns
    -------
    tuple
        ``(criterion, fraction, "|x(T)| / |x(0)|")``.
    """
    names = list(states) if states is not None else [n for n in system.state_names if not n.startswith(TIMER_PREFIX)]
    idx = [system.state_names.index(n) for n in names]

    def criterion(traj, z0) -> tuple[bool, float]:
        n0 = float(np.linalg.norm(np.asarray(z0)[idx]))
        ratio = float(np.linalg.norm(traj.x[-1, idx]) / n0) if n0 > 0 else float("nan")
        return bool(traj.success and np.isfinite(ratio) and ratio <= fraction), ratio

    return criterion, fraction, "|x(T)| / |x(0)|"


def _jump_orders(system, patterns, is_loop: bool) -> dict[str, tuple[int, ...]]:
    names = tuple(jc.name for jc in system.jumps)
    nominal = tuple(system.jump_order) if system.jump_order is not None else tuple(range(len(names)))
    if patterns is None:   # a loop's jump components are named after its samplers
        patterns = (tuple(f"{n}-first" for n in names) if is_loop else ("nominal", "reversed")) \
            if len(names) > 1 else ("nominal",)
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


def _tau_names(system, hybrid, sampler: str, is_loop: bool) -> tuple[str, ...]:
    """The tau parameters ``sampler`` varies: from the loop's sampler record, or ``tau``/``tau_*`` of a system."""
    if is_loop:
        available = system.samplers.names
        if sampler in ALL_SAMPLERS:
            return system.samplers.tau_names
        if sampler not in available:
            raise ParameterError(f"{system.name} has no sampler {sampler!r}; its samplers are {', '.join(available)}; "
                                 f"give sampler= one of {', '.join(ALL_SAMPLERS + available)}")
        return (system.samplers[sampler].tau,)
    if sampler not in ALL_SAMPLERS:
        raise ParameterError(f"sampler={sampler!r} needs a ClosedLoop (its samplers record their tau parameters); "
                             f"for a {type(system).__name__} give sampler='both', which varies every parameter "
                             "named tau or tau_*")
    names = tuple(n for n in hybrid.param_names if n == "tau" or n.startswith("tau_"))
    if not names:
        raise ParameterError(f"{hybrid.name} has no parameter named tau or tau_*; its parameters are "
                             f"{', '.join(hybrid.param_names)}")
    return names


def _initial_states(system, initial_states, initial_state, is_loop: bool, base) -> list[np.ndarray]:
    z0s = []
    for z in initial_states:
        if isinstance(z, str):
            if not is_loop or initial_state is None:
                raise ParameterError(f"initial state {z!r}: a mission name needs a ClosedLoop and initial_state= "
                                     "(e.g. hai_analysis.library.MODELS[name].initial_state)")
            z = initial_state(system, z, base)
        z0s.append(np.asarray(z, dtype=float))
    if not z0s:
        raise ParameterError("initial_states is empty; give at least one initial state")
    return z0s


def empirical_boundary(system, initial_states, *, sampler: str = "both", tau_lo: float, tau_hi: float,
                       tol: float, patterns: Sequence[str] | None = None, horizon: float,
                       params: dict[str, float] | None = None, certified_tau: float | None = None,
                       criterion: tuple[Criterion, float, str] | None = None,
                       initial_state: Callable | None = None,
                       grid_points: int = BOUNDARY_GRID_POINTS, settings=None, progress=None) -> BoundaryResult:
    """The largest tau at which every simulated trajectory converges (grid, then bisection).

    Parameters
    ----------
    system : ClosedLoop or HybridSystem
        A loop (samplers from :attr:`ClosedLoop.samplers`) or any hybrid system.
    initial_states : sequence of array_like or of str
        Initial states; for a ``ClosedLoop`` also mission names, turned into
        states by ``initial_state``.
    sampler : str
        Which tau to vary: ``"both"`` (or ``"all"``) every sampler's, or one
        sampler of the loop by name (``"plant"``, ``"commander"``; the others
        keep their value in ``params``).  A generic system takes ``"both"``
        only and varies every parameter named ``tau`` or ``tau_*``.
    tau_lo, tau_hi : float
        Search interval, ``0 < tau_lo < tau_hi``.
    tol : float
        Width of the final bisection bracket (s).
    patterns : sequence of str, optional
        Jump orders: ``"<component>-first"`` (``"plant-first"``,
        ``"commander-first"``), ``"nominal"``, ``"reversed"``.  Default: each
        sampler first in turn for two samplers, ``"nominal"`` for one.
    horizon : float
        Simulated time of every run (s).
    params : dict, optional
        Other parameter overrides (e.g. ``loop.tau_overrides({"plant": 0.1})``).
    certified_tau : float, optional
        A certified bound, reported as :attr:`BoundaryResult.conservatism_ratio`.
    criterion : tuple, optional
        ``(criterion, threshold, name)`` as from :func:`model_convergence`;
        default :func:`equilibrium_convergence` (from the first initial state)
        for a loop, :func:`norm_decays` for a hybrid system.
    initial_state : callable, optional
        ``initial_state(loop, mission, params) -> z0`` for mission names
        (:attr:`BuiltinModel.initial_state <hai_analysis.library.BuiltinModel>`).
    grid_points : int
        Grid size before bisection (:data:`BOUNDARY_GRID_POINTS`).
    settings : SimulationSettings, optional
        Simulator settings.
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per simulated run
        (:class:`hai_analysis._progress.Progress`).  Default: silent.

    Returns
    -------
    BoundaryResult

    Examples
    --------
    >>> from hai_analysis.library import MODELS, tabuada_loop
    >>> loop, spec = tabuada_loop(), MODELS["tabuada2007"]
    >>> res = empirical_boundary(loop, ["unit_x1"], tau_lo=0.1, tau_hi=1.0, tol=0.01, horizon=40.0,
    ...                          initial_state=spec.initial_state,
    ...                          criterion=model_convergence(spec, loop))  # doctest: +SKIP
    >>> round(res.tau, 2)                                                  # doctest: +SKIP
    0.59
    """
    from ..loop import ClosedLoop
    from ..simulate import Simulator
    from ._batched_runs import run_grouped
    from ._interrupt import check_interrupted

    is_loop = isinstance(system, ClosedLoop)
    hybrid = system.hybrid if is_loop else system
    if not (0 < tau_lo < tau_hi) or not np.isfinite(tau_hi) or not tol > 0:
        raise ParameterError(f"need 0 < tau_lo < tau_hi and tol > 0; got tau_lo={tau_lo}, tau_hi={tau_hi}, tol={tol}")
    if grid_points < 2:
        raise ParameterError(f"grid_points must be >= 2; got {grid_points}")
    tau_names = _tau_names(system, hybrid, sampler, is_loop)
    orders = _jump_orders(hybrid, patterns, is_loop)
    params = dict(params or {})
    z0s = _initial_states(system, initial_states, initial_state, is_loop, hybrid.params(params))
    if criterion is None:
        criterion = equilibrium_convergence(system, params, z_guess=z0s[0]) if is_loop else norm_decays(hybrid)
    check, threshold, metric_name = criterion
    sims = {name: Simulator(hybrid.with_jump_order(order), settings) for name, order in orders.items()}
    evaluated: dict[float, tuple[bool, float]] = {}
    runs_per_tau = len(sims) * len(z0s)
    if progress is not None:
        progress(0, expect=grid_points * runs_per_tau)

    def verdicts(tau_values) -> list[bool]:
        """The verdicts at ``tau_values``: all their runs (every order, every initial state), a batch per order."""
        ps = [hybrid.params({**params, **{n: tau for n in tau_names}}) for tau in tau_values]
        cases = [(k, sim, z0) for k in range(len(ps)) for sim in sims.values() for z0 in z0s]
        worst, ok = [-np.inf] * len(ps), [True] * len(ps)
        for start in range(0, len(cases), BOUNDARY_BATCH):   # the arcs of one batch are held at a time
            group = cases[start:start + BOUNDARY_BATCH]
            trajs = run_grouped([(sim, z0, ps[k]) for k, sim, z0 in group], (0.0, horizon))
            check_interrupted()        # an interrupt swallowed by the integrator is not an unstable run
            for (k, _sim, z0), traj in zip(group, trajs):
                good, metric = check(traj, z0)
                if progress is not None:
                    progress()
                ok[k] &= good
                worst[k] = max(worst[k], metric if np.isfinite(metric) else np.inf)
        for tau, k_ok, k_worst in zip(tau_values, ok, worst):
            evaluated[float(tau)] = (k_ok, k_worst)
        return ok

    def verdict(tau: float) -> bool:
        return verdicts([tau])[0]

    grid = np.linspace(tau_lo, tau_hi, grid_points)
    flags = verdicts(grid)                  # the whole grid in one batch per jump order
    if not flags[0]:
        tau, bracket, status = float("nan"), (float("nan"), float(tau_lo)), "unstable already at tau_lo"
    elif all(flags):
        tau, bracket, status = float(tau_hi), (float(tau_hi), float("inf")), "no failure up to tau_hi (unbracketed)"
    else:
        first = flags.index(False)
        lo, hi = float(grid[first - 1]), float(grid[first])
        steps, width = 0, hi - lo             # bisection steps announced ahead (halving; corrected below)
        while width > tol:
            steps, width = steps + 1, 0.5 * width
        if progress is not None:
            progress(0, expect=steps * runs_per_tau)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if verdict(mid) else (lo, mid)
            steps -= 1
        if progress is not None and steps:
            progress(0, expect=-steps * runs_per_tau)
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
                          float(horizon), status, tau_names)
