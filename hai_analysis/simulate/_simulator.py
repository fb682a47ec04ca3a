"""The compiled hybrid simulator: chunked flows, located events, ordered jumps.

One step of the main loop (:meth:`Simulator._begin`, ``_chunk``, ``_absorb``):

1. apply every jump that is due (guard ``>= 0``) in ``system.jump_order``,
   re-evaluating all guards (one compiled call) after each jump (jumps have
   priority over flows);
2. integrate a chunk of ``chunk_steps`` grid points with one call of the
   compiled integrator and screen it for the first grid point with
   ``psi >= 0`` (:mod:`._screen`: blocks of points in mapped calls, only
   the guards and margins whose timers have expired);
3. at the first grid point with ``psi >= 0`` (a guard became ``>= 0`` or a
   flow margin ``< 0``), locate the crossing in the last grid interval
   (:mod:`._events`: on the Hermite interpolant with one exact integration
   and a Newton check by default, by re-integrating Illinois iteration with
   ``event_location="reintegrate"``); the located point is the event point.
   If no guard holds there, the state left ``C`` outside ``D``: stop with
   ``LEFT_FLOW_SET``.

Where the flow is affine in the state and independent of time, steps 2 and
3 take their states from matrix exponentials instead of the integrator
(``SimulationSettings.flow_solver``, :mod:`._exact`); everything else is
the same.  Every compiled Function is called through a :class:`._fastcall.FastCall`
(zero-copy buffers, one set per thread).  :mod:`._batch` advances many
missions through the same three steps with batched chunk calls.
"""

from __future__ import annotations

import threading
from typing import Mapping, Sequence

import numpy as np

from .._errors import ParameterError, SimulationError
from ._batch import ParamSpec, run_batch
from ._compiled import CompiledSystem, compiled_for
from ._exact import EXACT_AUTO_MAX_DIMENSION, ExactFlow
from ._events import TIME_ULPS, EventCalls, locate_dense, locate_reintegrate
from ._fastcall import FastCall, fast_calls
from ._mission import Arc as _Arc, Mission as _Mission, Stop as _Stop
from ._outputs import output_evaluator
from ._screen import Screener
from ._settings import SimulationSettings
from ._system import HybridSystem
from ._trajectory import HybridTrajectory, TerminationCause

__all__ = ["Simulator", "simulate", "simulate_batch"]

#: Where the flow leaves C, D is looked for this many event_tol further on.
_EXIT_PROBE = 4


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

    Attributes
    ----------
    flow_solver : {"exact", "integrated"}
        How this simulator computes the flow (``settings.flow_solver``
        resolved for this system); recorded in every arc it returns.

    Raises
    ------
    ParameterError
        With ``flow_solver="exact"`` for a system whose flow is not affine in
        the state or depends on time other than through sinusoids (the message
        says which).

    Examples
    --------
    >>> sim = Simulator(ball)                                   # doctest: +SKIP
    >>> [sim.run([1.0, 0.0], (0, 3), params={"e": e}).n_jumps
    ...  for e in (0.5, 0.8)]                                   # doctest: +SKIP
    >>> sim.run_batch([[1.0, 0.0]] * 2, (0, 3), params=[{"e": 0.5}, {"e": 0.8}])  # doctest: +SKIP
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
        self._local = threading.local()
        self._dense = self.settings.event_location == "dense"
        self._affine = self._flow_choice()
        self.flow_solver = "exact" if self._affine is not None else "integrated"

    def _flow_choice(self):
        """The affine flow when the exact path is used, else ``None`` (see ``SimulationSettings.flow_solver``)."""
        how, c = self.settings.flow_solver, self._c
        if how == "integrate":
            return None
        if how == "exact" and c.affine is None:
            raise ParameterError(
                f"flow_solver='exact' needs a flow that is affine in the state, with constant or sinusoidal forcing, "
                f"but the "
                f"flow of '{self.system.name}' {c.affine_reason}; use flow_solver='auto' (exact where it applies) "
                "or 'integrate'"
            )
        if how == "auto" and c.affine is not None and c.affine.dimension > EXACT_AUTO_MAX_DIMENSION:
            return None
        return c.affine

    @property
    def _exact(self) -> ExactFlow:
        """The exact flow of this thread (made on first use in each thread; exact path only)."""
        exact = getattr(self._local, "exact", None)
        if exact is None:
            exact = self._local.exact = ExactFlow(self._affine, self._c.grid)
        return exact

    @property
    def _f(self) -> dict[str, FastCall]:
        """The zero-copy calls of this thread (made on first use in each thread)."""
        calls = getattr(self._local, "calls", None)
        if calls is None:
            c = self._c
            funs = {"chunk": c.chunk, "point": c.point, "sets": c.sets,
                    "guards": c.guard_vec, "flow": c.flow, "psi_rate": c.psi_rate, "psi_hermite": c.psi_hermite}
            funs.update({f"jump{k}": g for k, g in enumerate(c.jump_maps)})
            # pure SX graphs cannot fail to evaluate: their return flag is not checked
            pure = frozenset(n for n in funs if c.is_sx and n not in ("chunk", "point") and not n.startswith("jump"))
            calls = self._local.calls = fast_calls(funs, pure)
        return calls

    @property
    def _screener(self) -> Screener:
        """The chunk screen of this thread (made on first use in each thread)."""
        screener = getattr(self._local, "screener", None)
        if screener is None:
            screener = self._local.screener = Screener(self._c)
        return screener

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

    def _mission(self, x: np.ndarray, t0: float, tf: float, p: np.ndarray) -> _Mission:
        f = self._f
        point = lambda ta, tau, xa: self._point(ta, tau, xa, p)  # noqa: E731
        flow = lambda t, x: f["flow"](t, x, p)[0].copy()  # noqa: E731

        def psi_rate(t: float, x: np.ndarray) -> tuple[float, float, np.ndarray]:
            res = f["psi_rate"](t, x, p)
            return float(res[0][0]), float(res[0][1]), res[1].copy()

        def psi_hermite(theta, ta, h, xa, fa, xb, fb) -> float:
            return float(f["psi_hermite"](theta, ta, h, xa, fa, xb, fb, p)[0][0])

        return _Mission(x, t0, tf, p, EventCalls(point, flow, psi_rate, psi_hermite))

    # ------------------------------------------------------------ primitives
    def _point(self, ta: float, tau: float, xa: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        """Flow from ``(ta, xa)`` for ``tau``; returns the state and ``psi`` there."""
        f = self._f
        if self._affine is not None:
            xf = self._exact.point(ta, tau, xa, p)
        else:
            pt = f["point"]
            pt.args[0][:] = xa
            pt.args[2][0], pt.args[2][1], pt.args[2][2:] = ta, tau, p
            try:
                pt.evaluate()
            except RuntimeError as err:
                raise _Stop(TerminationCause.STEP_FAILURE, _short(err)) from None
            xf = pt.res[0].copy()
        if not np.isfinite(xf).all():
            return xf, np.nan
        return xf, float(f["sets"](ta + tau, xf, p)[2][0])

    def _chunk(self, t: float, h: float, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Stop | None]:
        """Grid times, states (rows) and psi of one chunk; a failure truncates it."""
        if self._affine is not None:
            xs = self._exact.chunk(t, h, x, p)
            grid_t = t + h * self._c.grid
            return self._screen(grid_t, xs, lambda xs_ok: self._screener.chunk(grid_t, xs_ok, p))
        ch = self._f["chunk"]
        ch.args[0][:] = x
        ch.args[2][0], ch.args[2][1], ch.args[2][2:] = t, h, p
        try:
            ch.evaluate()
        except RuntimeError as err:
            return self._stepwise(t, h, x, p, err)
        xs = ch.res[0].reshape(-1, x.size).copy()
        grid_t = t + h * self._c.grid
        return self._screen(grid_t, xs, lambda xs_ok: self._screener.chunk(grid_t, xs_ok, p))

    def _screen(self, grid_t: np.ndarray, xs: np.ndarray, psi_of) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Stop | None]:
        """Screen values of a chunk (``psi_of(states with non-finite rows zeroed)``, see :mod:`._screen`).

        The chunk is cut at the first non-finite state or screen value.
        """
        finite = np.all(np.isfinite(xs), axis=1)
        psi = psi_of(np.where(finite[:, None], xs, 0.0))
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

    def _locate(self, m: _Mission, ta: float, xa: np.ndarray, psi_a: float, tb: float, xb: np.ndarray,
                psi_b: float) -> tuple[float, np.ndarray]:
        """The event point in ``[ta, tb]`` (psi < 0 at ta, >= 0 at tb) by the configured locator."""
        if self._dense:
            return locate_dense(m.events, self.settings.event_tol, ta, xa, psi_a, tb, xb, psi_b)
        return locate_reintegrate(m.events.point, self.settings.event_tol, ta, xa, psi_a, tb, xb, psi_b)

    # -------------------------------------------------------------- the loop
    def _guards(self, t: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._f["guards"](t, x, p)[0]

    def _jump_all_due(self, m: _Mission) -> None:
        """Apply due jumps in ``jump_order`` until no guard holds (or max_jumps)."""
        max_jumps, jumped, t, p = self.settings.max_jumps, True, m.t, m.p
        d = self._guards(t, m.x, p)
        while jumped:  # passes over jump_order until a whole pass finds no guard >= 0
            jumped = False
            for k in self._order:
                if d[k] < 0:
                    continue
                if m.j >= max_jumps:
                    raise _Stop(TerminationCause.MAX_JUMPS, f"{max_jumps} jumps taken by t = {t:.17g}")
                x_new = self._f[f"jump{k}"](t, m.x, p)[0].copy()
                m.arc.jump(k, t, m.j, m.x, x_new)
                m.x, m.j, jumped = x_new, m.j + 1, True
                if not np.all(np.isfinite(m.x)):
                    raise _Stop(TerminationCause.NON_FINITE_STATE, f"jump map '{self.system.jumps[k].name}' returned {m.x}")
                d = self._guards(t, m.x, p)

    def _in_jump_set(self, t: float, x: np.ndarray, p: np.ndarray) -> bool:
        return bool(np.any(self._guards(t, x, p) >= 0))

    def _outside_flow_set(self, t: float, x: np.ndarray, p: np.ndarray) -> bool:
        return self._c.n_margins > 0 and bool(np.any(self._f["sets"](t, x, p)[1] < 0))

    def _begin(self, m: _Mission) -> float | None:
        """Jumps due at ``m.t``, then the length of the next chunk (``None``: horizon reached)."""
        self._jump_all_due(m)
        if self._outside_flow_set(m.t, m.x, m.p):
            raise _Stop(TerminationCause.LEFT_FLOW_SET, f"x = {m.x} at t = {m.t:.17g} is in neither C nor D")
        if m.tf - m.t <= TIME_ULPS * np.spacing(max(abs(m.tf), 1.0)):
            return None
        return min(self.settings.max_step * self.settings.chunk_steps, m.tf - m.t)

    def _absorb(self, m: _Mission, h: float, chunk: tuple[np.ndarray, np.ndarray, np.ndarray, _Stop | None]) -> None:
        """Record a chunk up to its first event, locate that event and move ``m`` there."""
        grid_t, xs, psi, stop = chunk
        t, x, p = m.t, m.x, m.p
        if h == m.tf - t and grid_t.size == self._c.grid.size:
            grid_t[-1] = m.tf
        hits = np.flatnonzero(psi >= 0)
        if hits.size == 0:
            m.arc.flow(grid_t, xs, m.j)
            if stop is not None:
                raise stop
            if grid_t.size:
                m.t, m.x = float(grid_t[-1]), xs[-1]
            return
        i = int(hits[0])
        m.arc.flow(grid_t[:i], xs[:i], m.j)
        ta, xa = (float(grid_t[i - 1]), xs[i - 1]) if i else (t, x)
        psi_a = float(self._f["sets"](ta, xa, p)[2][0])  # the screen is exact only where psi >= 0
        t, x = self._locate(m, ta, xa, min(psi_a, 0.0), float(grid_t[i]), xs[i], float(psi[i]))
        if not np.all(np.isfinite(x)):
            raise _Stop(TerminationCause.NON_FINITE_STATE, f"non-finite state after t = {ta:.17g}")
        if not self._in_jump_set(t, x, p):
            # outside C but not (yet) in D: tolerate a sliver of width
            # _EXIT_PROBE * event_tol left by rounding where the boundaries of C and D meet
            t_probe = t + _EXIT_PROBE * self.settings.event_tol
            x_probe, _ = self._point(ta, t_probe - ta, xa, p)
            if not (np.all(np.isfinite(x_probe)) and self._in_jump_set(t_probe, x_probe, p)):
                m.arc.flow(np.array([t]), x[None, :], m.j)
                raise _Stop(TerminationCause.LEFT_FLOW_SET, f"the flow left C at t = {t:.17g} (x = {x}) outside D")
            t, x = t_probe, x_probe
        m.arc.flow(np.array([t]), x[None, :], m.j)
        m.t, m.x = t, x

    def _integrate(self, m: _Mission) -> None:
        """Advance one mission to its horizon (or until a :class:`_Stop`)."""
        while True:
            h = self._begin(m)
            if h is None:
                return
            self._absorb(m, h, self._chunk(m.t, h, m.x, m.p))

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
        m = self._mission(*self._inputs(x0, t_span, params))
        try:
            self._integrate(m)
        except _Stop as stop:
            m.cause, m.detail = stop.cause, stop.detail
        return self._finish(m, throw)

    def run_batch(
        self,
        x0s: Sequence[Sequence[float]],
        t_span: float | Sequence[float],
        *,
        params: Sequence[Mapping[str, float] | Sequence[float] | None] | None = None,
        threads: int | None = None,
        throw: bool = False,
    ) -> list[HybridTrajectory]:
        """Simulate many missions together; see :func:`simulate_batch`."""
        return run_batch(self, x0s, t_span, params=params, threads=threads, throw=throw)

    def _finish(self, m: _Mission, throw: bool) -> HybridTrajectory:
        traj = self._trajectory(m.arc, m.p, m.cause, m.detail)
        if throw and m.cause is not TerminationCause.END_OF_HORIZON:
            raise SimulationError(f"simulation of '{self.system.name}' ended early ({m.cause.name}): {traj.message}")
        return traj

    def _trajectory(self, arc: _Arc, p: np.ndarray, cause: TerminationCause, detail: str) -> HybridTrajectory:
        sys_ = self.system
        t, j, x = np.concatenate(arc.t), np.concatenate(arc.j), np.concatenate(arc.x, axis=0)
        log = arc.jumps
        n_x = sys_.n_x
        message = f"{cause.message} (t = {t[-1]:.17g}, j = {j[-1]})" + (f": {detail}" if detail else "")
        return HybridTrajectory(
            t=t, j=j, x=x, y=None, output_fn=output_evaluator(sys_),
            state_names=sys_.state_names, output_names=sys_.output_names,
            param_names=sys_.param_names, params=p,
            component_names=tuple(jc.name for jc in sys_.jumps),
            sample_component=np.array([e[0] for e in log], dtype=int),
            sample_t=np.array([e[1] for e in log], dtype=float),
            sample_j=np.array([e[2] for e in log], dtype=int),
            sample_x_before=np.array([e[3] for e in log]).reshape(len(log), n_x),
            sample_x_after=np.array([e[4] for e in log]).reshape(len(log), n_x),
            termination=cause, message=message, system_name=sys_.name, flow_solver=self.flow_solver,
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


def simulate_batch(
    system: HybridSystem,
    x0s: Sequence[Sequence[float]] | np.ndarray,
    t_span: float | Sequence[float],
    *,
    params: ParamSpec | Sequence[ParamSpec] | np.ndarray = None,
    settings: SimulationSettings | None = None,
    threads: int | None = None,
    throw: bool = False,
) -> list[HybridTrajectory]:
    """Simulate many missions of one hybrid system together.

    Each member gives the arc that :func:`~hai_analysis.simulate.simulate`
    gives for it alone (same event times and states), at a fraction of the
    cost: the chunks of all missions are integrated by one mapped, threaded
    call per round (see the module).

    Parameters
    ----------
    system : HybridSystem
        The hybrid system ``(C, f, D, g)``.
    x0s : array_like, shape (B, n_x)
        One initial state per mission.
    t_span : float or (float, float)
        ``(t0, tf)``, or ``tf`` with ``t0 = 0``, shared by every mission.
    params : dict, array_like or sequence of them, optional
        One entry per mission (``{name: value}`` overrides, a full vector,
        or ``None`` for the defaults), a 2-D array ``(B, n_p)``, or a single
        dict / 1-D vector shared by all.
    settings : SimulationSettings, optional
        Numerical settings; default ``SimulationSettings()``.
    threads : int, optional
        Threads of the mapped calls; default :data:`DEFAULT_THREADS`, at
        most the CPU count.
    throw : bool, default False
        Raise :class:`~hai_analysis.SimulationError` for the first mission
        (in input order) that did not reach the end of the time span.

    Returns
    -------
    list of HybridTrajectory
        In the order of ``x0s``.

    Examples
    --------
    >>> trajs = simulate_batch(ball, [[1.0, 0.0], [2.0, 0.0]], 3.0)   # doctest: +SKIP
    >>> [t.n_jumps for t in trajs]                                      # doctest: +SKIP
    """
    return run_batch(Simulator(system, settings), x0s, t_span, params=params, threads=threads, throw=throw)
