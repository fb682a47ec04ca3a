"""The compiled hybrid simulator: chunked flows, located events, ordered jumps.

One step of the main loop:

1. apply every jump that is due (guard ``>= 0``) in ``system.jump_order``,
   re-evaluating the guards after each jump (jumps have priority over flows);
2. integrate a chunk of ``chunk_steps`` grid points with one call of the
   compiled integrator and evaluate the event function ``psi`` on the whole
   chunk with one mapped call;
3. at the first grid point with ``psi >= 0`` (a guard became ``>= 0`` or a
   flow margin ``< 0``), locate the crossing in the last grid interval by a
   safeguarded Illinois (regula falsi) iteration that re-integrates from the
   last grid point, to a bracket of width ``event_tol``; the right end
   (``psi >= 0``) is the event point.  If no guard holds there, the state
   left ``C`` outside ``D``: stop with ``LEFT_FLOW_SET``.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from .._errors import ParameterError, SimulationError
from ._compiled import CompiledSystem, compiled_for
from ._settings import SimulationSettings
from ._system import HybridSystem
from ._trajectory import HybridTrajectory, TerminationCause

__all__ = ["Simulator", "simulate"]

#: Event location keeps a bracket no narrower than this many ulps of ``t``.
_TIME_ULPS = 8
#: Illinois iteration: bisect when two steps did not halve the bracket.
_BRACKET_SHRINK = 0.5
#: Where the flow leaves C, D is looked for this many event_tol further on.
_EXIT_PROBE = 4
#: Illinois rounds that did not halve the bracket before bisection takes over.
_MAX_SLOW_ROUNDS = 3
#: Bound on location iterations (bisection alone needs ~log2(max_step/event_tol)).
_MAX_LOCATE_ITERATIONS = 200


class _Stop(Exception):
    """Internal: ends the main loop with a termination cause."""

    def __init__(self, cause: TerminationCause, detail: str = "") -> None:
        super().__init__(cause.name)
        self.cause, self.detail = cause, detail


class _Arc:
    """Growing record of the hybrid arc and of the sample log."""

    def __init__(self, t0: float, x0: np.ndarray) -> None:
        self.t: list[np.ndarray] = [np.array([t0])]
        self.j: list[np.ndarray] = [np.array([0])]
        self.x: list[np.ndarray] = [x0[None, :]]
        self.jumps: list[tuple[int, float, int, np.ndarray, np.ndarray]] = []

    def flow(self, t: np.ndarray, x: np.ndarray, j: int) -> None:
        if t.size:
            self.t.append(t)
            self.j.append(np.full(t.size, j))
            self.x.append(x)

    def jump(self, k: int, t: float, j: int, x_before: np.ndarray, x_after: np.ndarray) -> None:
        self.jumps.append((k, t, j, x_before, x_after))
        self.flow(np.array([t]), x_after[None, :], j + 1)


class Simulator:
    """A hybrid system compiled for simulation under given settings.

    Compilation happens once per ``(system, settings)`` and is cached, so
    building a second Simulator for the same system object is cheap.

    Parameters
    ----------
    system : HybridSystem
        The hybrid system ``(C, f, D, g)``.
    settings : SimulationSettings, optional
        Numerical settings; default ``SimulationSettings()``.

    Examples
    --------
    >>> sim = Simulator(ball)                                   # doctest: +SKIP
    >>> [sim.run([1.0, 0.0], (0, 3), params={"e": e}).n_jumps
    ...  for e in (0.5, 0.8)]                                   # doctest: +SKIP
    """

    def __init__(self, system: HybridSystem, settings: SimulationSettings | None = None) -> None:
        if not isinstance(system, HybridSystem):
            raise ParameterError(f"system must be a HybridSystem; got {type(system).__name__}")
        self.system = system
        self.settings = settings if settings is not None else SimulationSettings()
        if not isinstance(self.settings, SimulationSettings):
            raise ParameterError(f"settings must be SimulationSettings; got {type(self.settings).__name__}")
        self._c: CompiledSystem = compiled_for(system, self.settings)
        order = system.jump_order if system.jump_order is not None else range(len(system.jumps))
        self._order = tuple(order)

    # ---------------------------------------------------------------- inputs
    def _inputs(
        self, x0: Sequence[float], t_span: float | Sequence[float], params: Mapping[str, float] | Sequence[float] | None
    ) -> tuple[np.ndarray, float, float, np.ndarray]:
        sys_ = self.system
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.size != sys_.n_x or not np.all(np.isfinite(x)):
            raise ParameterError(
                f"x0 must be {sys_.n_x} finite numbers ({', '.join(sys_.state_names)}); got {np.asarray(x0)!r}"
            )
        span = np.atleast_1d(np.asarray(t_span, dtype=float))
        t0, tf = (0.0, float(span[0])) if span.size == 1 else (float(span[0]), float(span[-1]))
        if span.size > 2 or not (np.isfinite(t0) and np.isfinite(tf)) or tf < t0:
            raise ParameterError(f"t_span must be tf or (t0, tf) with finite t0 <= tf; got {t_span!r}")
        if params is None or isinstance(params, Mapping):
            p = sys_.params(dict(params or {}))
        else:
            p = np.asarray(params, dtype=float).reshape(-1)
            if p.size != sys_.n_p:
                raise ParameterError(
                    f"params must have {sys_.n_p} values ({', '.join(sys_.param_names)}) or be a "
                    f"{{name: value}} dict of overrides; got {p.size} values"
                )
        return x, t0, tf, p

    # ------------------------------------------------------------ primitives
    def _point(self, ta: float, tau: float, xa: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        """Flow from ``(ta, xa)`` for ``tau``; returns the state and ``psi`` there."""
        try:
            xf = np.asarray(self._c.point(x0=xa, p=np.r_[ta, tau, p])["xf"], dtype=float).reshape(-1)
        except RuntimeError as err:
            raise _Stop(TerminationCause.STEP_FAILURE, _short(err)) from None
        if not np.all(np.isfinite(xf)):
            return xf, np.nan
        return xf, float(self._c.sets(ta + tau, xf, p)[2])

    def _chunk(self, t: float, h: float, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Stop | None]:
        """Grid times, states (rows) and psi of one chunk; a failure truncates it."""
        grid_t = t + h * self._c.grid
        try:
            xs = np.asarray(self._c.chunk(x0=x, p=np.r_[t, h, p])["xf"], dtype=float).reshape(x.size, -1).T
        except RuntimeError as err:
            return self._stepwise(t, h, x, p, err)
        finite = np.all(np.isfinite(xs), axis=1)
        psi = np.asarray(self._c.psi_map(grid_t[None, :], np.where(finite, xs.T, 0.0), p), dtype=float).reshape(-1)
        bad = ~finite | np.isnan(psi)
        if not bad.any():
            return grid_t, xs, psi, None
        n_ok = int(np.argmax(bad))
        what = "state" if not finite[n_ok] else "guard or flow margin (undefined there?)"
        stop = _Stop(TerminationCause.NON_FINITE_STATE, f"non-finite {what} at t = {grid_t[n_ok]:.17g}")
        return grid_t[:n_ok], xs[:n_ok], psi[:n_ok], stop

    def _stepwise(self, t: float, h: float, x: np.ndarray, p: np.ndarray, err: Exception) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Stop | None]:
        """Failure path: redo a failed chunk one grid interval at a time to keep the good part."""
        grid_t = t + h * self._c.grid
        ts, xs, psis, stop = [], [], [], _Stop(TerminationCause.STEP_FAILURE, _short(err))
        ta, xa = t, x
        for tb in grid_t:
            try:
                xb, psi_b = self._point(ta, tb - ta, xa, p)
            except _Stop as failure:
                stop = failure
                break
            if not np.all(np.isfinite(xb)) or np.isnan(psi_b):
                stop = _Stop(TerminationCause.NON_FINITE_STATE, f"non-finite state or guard after t = {ta:.17g}")
                break
            ts.append(tb), xs.append(xb), psis.append(psi_b)
            if psi_b >= 0:
                break
            ta, xa = tb, xb
        else:
            stop = None  # every grid point was reached one interval at a time
        xs_arr = np.array(xs).reshape(len(xs), x.size)
        return np.array(ts), xs_arr, np.array(psis), stop

    def _locate(
        self, ta: float, xa: np.ndarray, psi_a: float, tb: float, xb: np.ndarray, psi_b: float, p: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """Shrink ``[ta, tb]`` (psi < 0 at ta, >= 0 at tb) to ``event_tol``; return the right end."""
        tol = max(self.settings.event_tol, _TIME_ULPS * np.spacing(max(abs(ta), abs(tb), 1.0)))
        lo, f_lo, hi, f_hi, x_hi = 0.0, psi_a, tb - ta, psi_b, xb
        last_side, widths, slow = 0, [np.inf, np.inf], 0
        for _ in range(_MAX_LOCATE_ITERATIONS):
            width = hi - lo
            if width <= tol:
                break
            m = lo + width / 2
            slow += width > _BRACKET_SHRINK * widths[-2]
            # kinks of min/max guards defeat regula falsi: after a few slow
            # rounds, plain bisection (at most log2(max_step / event_tol) calls)
            if slow < _MAX_SLOW_ROUNDS and f_hi != f_lo and np.isfinite(f_hi - f_lo) and width <= _BRACKET_SHRINK * widths[-2]:
                # Illinois step, kept tol/2 inside the bracket (a zero at an end
                # then closes the bracket in one more evaluation)
                m = hi - f_hi * width / (f_hi - f_lo)
            m = min(max(m, lo + tol / 2), hi - tol / 2)
            widths = [widths[-1], width]
            x_m, f_m = self._point(ta, m, xa, p)
            if not np.isfinite(f_m) or f_m >= 0:  # non-finite counts as "past the event"
                hi, f_hi, x_hi = m, (f_m if np.isfinite(f_m) else f_hi), x_m
                if last_side == 1:
                    f_lo /= 2
                last_side = 1
            else:
                lo, f_lo = m, f_m
                if last_side == -1:
                    f_hi /= 2
                last_side = -1
        return ta + hi, x_hi

    # -------------------------------------------------------------- the loop
    def _jump_all_due(self, arc: _Arc, t: float, x: np.ndarray, j: int, p: np.ndarray) -> tuple[np.ndarray, int]:
        """Apply due jumps in ``jump_order`` until no guard holds (or max_jumps)."""
        c, max_jumps = self._c, self.settings.max_jumps
        jumped = True
        while jumped:  # passes over jump_order until a whole pass finds no guard >= 0
            jumped = False
            for k in self._order:
                if float(c.guards[k](t, x, p)) < 0:
                    continue
                if j >= max_jumps:
                    raise _Stop(TerminationCause.MAX_JUMPS, f"{max_jumps} jumps taken by t = {t:.17g}")
                x_new = np.asarray(c.jump_maps[k](t, x, p), dtype=float).reshape(-1)
                arc.jump(k, t, j, x, x_new)
                x, j, jumped = x_new, j + 1, True
                if not np.all(np.isfinite(x)):
                    raise _Stop(TerminationCause.NON_FINITE_STATE, f"jump map '{self.system.jumps[k].name}' returned {x}")
        return x, j

    def _in_jump_set(self, t: float, x: np.ndarray, p: np.ndarray) -> bool:
        return any(float(g(t, x, p)) >= 0 for g in self._c.guards)

    def _outside_flow_set(self, t: float, x: np.ndarray, p: np.ndarray) -> bool:
        return self._c.n_margins > 0 and bool(np.any(np.asarray(self._c.sets(t, x, p)[1], dtype=float) < 0))

    def _integrate(self, arc: _Arc, t: float, tf: float, x: np.ndarray, p: np.ndarray) -> None:
        settings, j = self.settings, 0
        span = settings.max_step * settings.chunk_steps
        while True:
            x, j = self._jump_all_due(arc, t, x, j, p)
            if self._outside_flow_set(t, x, p):
                raise _Stop(TerminationCause.LEFT_FLOW_SET, f"x = {x} at t = {t:.17g} is in neither C nor D")
            if tf - t <= _TIME_ULPS * np.spacing(max(abs(tf), 1.0)):
                return
            h = min(span, tf - t)
            grid_t, xs, psi, stop = self._chunk(t, h, x, p)
            if h == tf - t and grid_t.size == self._c.grid.size:
                grid_t[-1] = tf
            hits = np.flatnonzero(psi >= 0)
            if hits.size == 0:
                arc.flow(grid_t, xs, j)
                if stop is not None:
                    raise stop
                if grid_t.size:
                    t, x = float(grid_t[-1]), xs[-1]
                continue
            i = int(hits[0])
            arc.flow(grid_t[:i], xs[:i], j)
            ta, xa = (float(grid_t[i - 1]), xs[i - 1]) if i else (t, x)
            psi_a = float(psi[i - 1]) if i else float(self._c.sets(t, x, p)[2])
            t, x = self._locate(ta, xa, min(psi_a, 0.0), float(grid_t[i]), xs[i], float(psi[i]), p)
            if not np.all(np.isfinite(x)):
                raise _Stop(TerminationCause.NON_FINITE_STATE, f"non-finite state after t = {ta:.17g}")
            if not self._in_jump_set(t, x, p):
                # outside C but not (yet) in D: tolerate a sliver of width
                # _EXIT_PROBE * event_tol left by rounding where the boundaries of C and D meet
                t_probe = t + _EXIT_PROBE * self.settings.event_tol
                x_probe, _ = self._point(ta, t_probe - ta, xa, p)
                if not (np.all(np.isfinite(x_probe)) and self._in_jump_set(t_probe, x_probe, p)):
                    arc.flow(np.array([t]), x[None, :], j)
                    raise _Stop(TerminationCause.LEFT_FLOW_SET, f"the flow left C at t = {t:.17g} (x = {x}) outside D")
                t, x = t_probe, x_probe
            arc.flow(np.array([t]), x[None, :], j)

    def run(
        self,
        x0: Sequence[float],
        t_span: float | Sequence[float],
        *,
        params: Mapping[str, float] | Sequence[float] | None = None,
        throw: bool = False,
    ) -> HybridTrajectory:
        """Simulate from ``x0`` over ``t_span`` with the compiled system.

        Parameters
        ----------
        x0 : array_like, shape (n_x,)
            Initial state.
        t_span : float or (float, float)
            ``(t0, tf)``, or ``tf`` with ``t0 = 0``.
        params : dict or array_like, optional
            ``{name: value}`` overrides or a full parameter vector.
        throw : bool, default False
            Raise :class:`~hai_analysis.SimulationError` on any end other
            than ``END_OF_HORIZON``.

        Returns
        -------
        HybridTrajectory
            See :func:`simulate`, which this method implements.
        """
        x, t0, tf, p = self._inputs(x0, t_span, params)
        arc = _Arc(t0, x)
        cause, detail = TerminationCause.END_OF_HORIZON, ""
        try:
            self._integrate(arc, t0, tf, x, p)
        except _Stop as stop:
            cause, detail = stop.cause, stop.detail
        traj = self._trajectory(arc, p, cause, detail)
        if throw and cause is not TerminationCause.END_OF_HORIZON:
            raise SimulationError(f"simulation of '{self.system.name}' ended early ({cause.name}): {traj.message}")
        return traj

    def _trajectory(self, arc: _Arc, p: np.ndarray, cause: TerminationCause, detail: str) -> HybridTrajectory:
        sys_ = self.system
        t, j, x = np.concatenate(arc.t), np.concatenate(arc.j), np.concatenate(arc.x, axis=0)
        y = np.zeros((t.size, len(sys_.output_names)))
        if sys_.outputs is not None and t.size and y.shape[1]:
            y = np.asarray(sys_.outputs.map(t.size)(t[None, :], x.T, p), dtype=float).reshape(-1, t.size).T
        log = arc.jumps
        n_x = sys_.n_x
        message = f"{cause.message} (t = {t[-1]:.17g}, j = {j[-1]})" + (f": {detail}" if detail else "")
        return HybridTrajectory(
            t=t, j=j, x=x, y=y,
            state_names=sys_.state_names, output_names=sys_.output_names,
            param_names=sys_.param_names, params=p,
            component_names=tuple(jc.name for jc in sys_.jumps),
            sample_component=np.array([e[0] for e in log], dtype=int),
            sample_t=np.array([e[1] for e in log], dtype=float),
            sample_j=np.array([e[2] for e in log], dtype=int),
            sample_x_before=np.array([e[3] for e in log]).reshape(len(log), n_x),
            sample_x_after=np.array([e[4] for e in log]).reshape(len(log), n_x),
            termination=cause, message=message, system_name=sys_.name,
        )  # fmt: skip


def _short(err: Exception) -> str:
    """Last line of a CasADi error (the solver's own return flag)."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[-1] if lines else type(err).__name__


def simulate(
    system: HybridSystem,
    x0: Sequence[float],
    t_span: float | Sequence[float],
    *,
    params: Mapping[str, float] | Sequence[float] | None = None,
    settings: SimulationSettings | None = None,
    throw: bool = False,
) -> HybridTrajectory:
    """Simulate a hybrid system from ``x0`` over ``t_span``.

    Parameters
    ----------
    system : HybridSystem
        The hybrid system ``(C, f, D, g)``.
    x0 : array_like, shape (n_x,)
        Initial state; if it is in ``D`` the solution jumps at once.
    t_span : float or (float, float)
        ``(t0, tf)``, or ``tf`` with ``t0 = 0``.
    params : dict or array_like, optional
        ``{name: value}`` overrides of ``system.param_values``, or a full vector.
    settings : SimulationSettings, optional
        Numerical settings; default ``SimulationSettings()``.
    throw : bool, default False
        Raise :class:`~hai_analysis.SimulationError` unless the end of the
        time span was reached.

    Returns
    -------
    HybridTrajectory
        The arc, the sample log and the :class:`TerminationCause`.

    Examples
    --------
    A sampler that holds ``u = x`` every ``T = 0.25`` while ``x' = -u``:

    >>> import casadi as ca, numpy as np
    >>> from hai_analysis.simulate import HybridSystem, JumpComponent, simulate
    >>> t = ca.SX.sym("t"); q = ca.SX.sym("q", 3); p = ca.SX.sym("p")
    >>> x, u, tau = q[0], q[1], q[2]
    >>> fun = lambda name, e: ca.Function(name, [t, q, p], [e])
    >>> loop = HybridSystem("held", ("x", "u", "tau"), fun("f", ca.vertcat(-u, 0, 1)),
    ...     (JumpComponent("sampler", fun("d", tau - p), fun("g", ca.vertcat(x, x, 0))),),
    ...     param_names=("T",), param_values=np.array([0.25]))
    >>> traj = simulate(loop, [1.0, 1.0, 0.0], (0.0, 1.1))
    >>> traj.sample_count("sampler"), traj.termination.name
    (4, 'END_OF_HORIZON')
    >>> bool(np.isclose(traj.state("x")[-1], 0.75**4 * (1 - 0.1)))
    True
    """
    return Simulator(system, settings).run(x0, t_span, params=params, throw=throw)
