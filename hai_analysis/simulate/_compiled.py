"""CasADi objects compiled once per (system, settings).

The flow is integrated in normalised time ``s in [0, 1]``:

    dz/ds = H * f(t0 + s * H, z, p),     parameters  P = [t0, H, p],

so that one compiled integrator serves every interval ``[t0, t0 + H]``
(``H < 0`` integrates backwards).  Two variants are built: a *chunk*
integrator with the output grid ``s = 1/N, 2/N, ..., 1`` (``N =
chunk_steps``) and a *point* integrator with the single output ``s = 1``
used by event location.  The event function

    psi(t, x, p) = max(d_1, ..., d_m, -c_1, ..., -c_r)

is ``>= 0`` exactly when some guard says "jump" or some flow margin says
"outside C"; its *screens* (the terms of the open timer groups, see
:mod:`._timers`) evaluate blocks of grid points in one mapped call, its
rate ``dpsi/dt = psi_t + psi_x f`` serves the Newton correction of event
location, and ``psi_hermite`` evaluates it on the cubic Hermite interpolant
of the state between two grid points (see :mod:`._events`).  Common
subexpressions of guards and margins (which often share their terms) are
merged with ``casadi.cse``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError
from ._exact import AffineFlow, affine_flow
from ._settings import EVENT_LOCATIONS, FLOW_SOLVERS, SimulationSettings
from ._system import HybridSystem
from ._timers import TimerGates, group_masks, subset_terms, timer_gates

__all__ = ["CompiledSystem", "compiled_for", "hermite"]

#: psi when the system has neither guards nor a flow margin: never an event.
_NO_EVENT = -np.inf
#: Grid points per call of the single-mission psi screen, which stops at the
#: first block holding an event (so the rest of the chunk is not evaluated).
PSI_BLOCK = 10

# (id(system) -> {settings -> CompiledSystem}); entries are dropped by a
# weakref finalizer when the system is garbage collected.  CompiledSystem
# holds no reference to the system itself, so the cache keeps nothing alive.
_CACHE: dict[int, dict[SimulationSettings, "CompiledSystem"]] = {}


def _symbols(kind: Any, system: HybridSystem) -> tuple[Any, Any, Any, Any]:
    return kind.sym("t"), kind.sym("x", system.n_x), kind.sym("p", system.n_p), kind.sym("s")


def _cse(expr: Any) -> Any:
    """``casadi.cse`` where available (SX graphs); the expression itself otherwise."""
    try:
        return ca.cse(expr)
    except (AttributeError, NotImplementedError, RuntimeError, TypeError):
        return expr


def _integrator_options(settings: SimulationSettings, n_grid: int) -> dict[str, Any]:
    if settings.integrator == "cvodes":
        return {
            "abstol": settings.atol,
            "reltol": settings.rtol,
            "max_num_steps": settings.max_num_steps,
            "linear_multistep_method": settings.multistep,
            "disable_internal_warnings": True,
            "show_eval_warnings": False,
        }
    return {"number_of_finite_elements": settings.rk_substeps * n_grid, "show_eval_warnings": False}


def hermite(theta: Any, h: Any, xa: Any, fa: Any, xb: Any, fb: Any) -> Any:
    """Cubic Hermite interpolant on ``[ta, ta + h]`` at ``ta + theta * h``.

    Works on CasADi symbols and on numpy arrays alike.
    """
    t2, t3 = theta * theta, theta * theta * theta
    return ((2 * t3 - 3 * t2 + 1) * xa + (t3 - 2 * t2 + theta) * h * fa
            + (3 * t2 - 2 * t3) * xb + (t3 - t2) * h * fb)  # fmt: skip


@dataclass(frozen=True)
class CompiledSystem:
    """Compiled CasADi Functions of one system under one set of settings.

    Attributes
    ----------
    chunk : casadi.Function
        Integrator ``(x0, P) -> xf`` with ``xf`` of shape ``(n_x, N)``.
    point : casadi.Function
        Integrator ``(x0, P) -> xf`` with the single output ``s = 1``.
    psi_point : casadi.Function
        ``(t, x, p) -> psi``.
    screens : dict
        ``{open-group mask: (t, x, p) -> max of the open groups' terms}``
        (see :mod:`._timers`; the single mask ``(True,)`` is ``psi`` itself
        for a system without gates).
    sets : casadi.Function
        ``(t, x, p) -> (d[m], c[r], psi)``.
    guard_vec : casadi.Function
        ``(t, x, p) -> d[m]``: every guard in one call.
    flow : casadi.Function
        ``(t, x, p) -> f``.
    psi_rate : casadi.Function
        ``(t, x, p) -> ([psi, dpsi/dt], f)``: psi, its rate along the flow, and the flow.
    psi_hermite : casadi.Function
        ``(theta, ta, h, xa, fa, xb, fb, p) -> psi`` on the Hermite interpolant.
    guards, jump_maps : tuple of casadi.Function
        One per jump component, in listed order.
    grid : numpy.ndarray
        The normalised output grid ``1/N, ..., 1``.
    n_margins : int
        Number of flow margins (``0``: ``C`` is the whole space).
    gates : TimerGates or None
        Where ``psi`` cannot be ``>= 0`` (see :mod:`._timers`).
    is_sx : bool
        Whether guards, margins and flow were expanded to SX graphs (which
        cannot fail to evaluate); ``False`` for the MX fallback.
    affine : AffineFlow or None
        The flow as ``A(p) x + b(p)`` when it is affine in the state and
        independent of time (the exact path of :mod:`._exact`), else ``None``.
    affine_reason : str
        Why the flow does not qualify for the exact path (``""`` when it does).
    """

    chunk: ca.Function
    point: ca.Function
    psi_point: ca.Function
    screens: dict
    sets: ca.Function
    guard_vec: ca.Function
    flow: ca.Function
    psi_rate: ca.Function
    psi_hermite: ca.Function
    guards: tuple[ca.Function, ...]
    jump_maps: tuple[ca.Function, ...]
    grid: np.ndarray
    n_margins: int
    gates: TimerGates | None
    is_sx: bool
    _batch_maps: dict = field(default_factory=dict, repr=False, compare=False)
    affine: AffineFlow | None = field(default=None, repr=False, compare=False)
    affine_reason: str = ""

    @classmethod
    def build(cls, system: HybridSystem, settings: SimulationSettings) -> "CompiledSystem":
        """Compile ``system`` for ``settings`` (SX when the model allows it, else MX)."""
        gates = timer_gates(system)
        affine, reason = affine_flow(system)
        try:
            compiled = cls._build(ca.SX, system, settings, gates)
        except (RuntimeError, NotImplementedError, TypeError):
            # Functions that cannot be evaluated symbolically in SX (e.g. an
            # MX Function with embedded calls) are wrapped in an MX graph.
            try:
                compiled = cls._build(ca.MX, system, settings, gates)
            except RuntimeError as err:
                raise ModelDefinitionError(
                    f"could not compile the flow of '{system.name}' into an integrator: {err}. "
                    "Check that flow, guards and flow_margin are pure (t, x, p) CasADi Functions."
                ) from err
        return replace(compiled, affine=affine, affine_reason=reason)

    @classmethod
    def _build(cls, kind: Any, system: HybridSystem, settings: SimulationSettings,
               gates: TimerGates | None) -> "CompiledSystem":
        n, name = settings.chunk_steps, system.name
        grid = np.arange(1, n + 1, dtype=float) / n
        grid[-1] = 1.0
        z, big_p, s = kind.sym("z", system.n_x), kind.sym("P", 2 + system.n_p), kind.sym("s")
        t0, h, p = big_p[0], big_p[1], big_p[2:]
        ode = h * system.flow(t0 + s * h, z, p)
        dae = {"x": z, "p": big_p, "t": s, "ode": ode}
        plugin = settings.integrator
        chunk = ca.integrator(f"{name}_chunk", plugin, dae, 0.0, list(grid), _integrator_options(settings, n))
        point = ca.integrator(f"{name}_point", plugin, dae, 0.0, [1.0], _integrator_options(settings, 1))

        t, x, p, _ = _symbols(kind, system)
        d = ca.vertcat(*[jc.guard(t, x, p) for jc in system.jumps]) if system.jumps else kind(0, 1)
        c = system.flow_margin(t, x, p) if system.flow_margin is not None else kind(0, 1)
        c = ca.reshape(c, -1, 1)
        terms = ca.vertcat(d, -c)
        psi = _cse(ca.mmax(terms)) if terms.numel() else kind(_NO_EVENT)
        term_list = [terms[k] for k in range(terms.numel())]
        screens = {}
        for mask in group_masks(gates):
            chosen = subset_terms(term_list, gates, mask)
            expr = _cse(ca.mmax(ca.vertcat(*chosen))) if chosen else kind(_NO_EVENT)
            screens[mask] = ca.Function(f"{name}_screen_{''.join('1' if m else '0' for m in mask)}", [t, x, p], [expr])
        f = system.flow(t, x, p)
        sets = ca.Function(f"{name}_sets", [t, x, p], [d, c, psi], ["t", "x", "p"], ["d", "c", "psi"])
        psi_fun = ca.Function(f"{name}_psi", [t, x, p], [psi])
        rate = ca.jtimes(psi, ca.vertcat(t, x), ca.vertcat(1, f)) if terms.numel() else kind(0)
        psi_rate = ca.Function(f"{name}_psi_rate", [t, x, p], [_cse(ca.vertcat(psi, rate)), f])

        theta, ta, hh = kind.sym("theta"), kind.sym("ta"), kind.sym("h")
        xa, fa, xb, fb = (kind.sym(v, system.n_x) for v in ("xa", "fa", "xb", "fb"))
        psi_h = psi_fun(ta + theta * hh, hermite(theta, hh, xa, fa, xb, fb), p)
        psi_hermite = ca.Function(f"{name}_psi_hermite", [theta, ta, hh, xa, fa, xb, fb, p], [psi_h])
        return cls(
            chunk=chunk,
            point=point,
            psi_point=psi_fun,
            screens=screens,
            sets=sets,
            guard_vec=ca.Function(f"{name}_guards", [t, x, p], [_cse(d)]),
            flow=ca.Function(f"{name}_flow", [t, x, p], [f]),
            psi_rate=psi_rate,
            psi_hermite=psi_hermite,
            guards=tuple(jc.guard for jc in system.jumps),
            jump_maps=tuple(jc.jump_map for jc in system.jumps),
            grid=grid,
            n_margins=int(c.numel()),
            gates=gates,
            is_sx=kind is ca.SX,
        )

    def screen_map(self, mask: tuple[bool, ...], size: int, threads: int = 1, shared_p: bool = True) -> ca.Function:
        """The screen of ``mask`` over ``size`` points, built once.

        ``(t[1 x size], x[n_x x size], p) -> [1 x size]`` with ``p`` of
        ``n_p`` values (``shared_p``) or ``n_p x size``.
        """
        key = ("screen", mask, size, threads, shared_p)
        fun = self._batch_maps.get(key)
        if fun is None:
            screen = self.screens[mask]
            if shared_p:
                fun = screen.map(f"{screen.name()}_{size}", "serial", size, [2], [])
            else:
                fun = screen.map(size, "thread" if threads > 1 else "serial", threads)
            self._batch_maps[key] = fun
        return fun

    def batch_map(self, size: int, threads: int) -> ca.Function:
        """The chunk integrator over ``size`` missions, built once per ``(size, threads)``.

        ``x0[n_x x size]``, ``P[(2+n_p) x size]`` -> ``xf[n_x x (N size)]``;
        ``threads > 1`` evaluates with CasADi's ``"thread"`` parallelisation.
        """
        key = ("chunk", size, threads)
        fun = self._batch_maps.get(key)
        if fun is None:
            fun = self._batch_maps[key] = self.chunk.map(size, "thread" if threads > 1 else "serial", threads)
        return fun


def compiled_for(system: HybridSystem, settings: SimulationSettings) -> CompiledSystem:
    """The :class:`CompiledSystem` of ``(system, settings)``, compiled on first use.

    Settings that do not change what is compiled (the event locator, the flow
    solver: both paths are compiled) share one entry.
    """
    settings = replace(settings, event_location=EVENT_LOCATIONS[0], flow_solver=FLOW_SOLVERS[0])
    key = id(system)
    per_system = _CACHE.get(key)
    if per_system is None:
        per_system = _CACHE[key] = {}
        weakref.finalize(system, _CACHE.pop, key, None)
    compiled = per_system.get(settings)
    if compiled is None:
        compiled = per_system[settings] = CompiledSystem.build(system, settings)
    return compiled
