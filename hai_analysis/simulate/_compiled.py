"""CasADi objects compiled once per (system, settings).

The flow is integrated in normalised time ``s in [0, 1]``:

    dz/ds = H * f(t0 + s * H, z, p),     parameters  P = [t0, H, p],

so that one compiled integrator serves every interval ``[t0, t0 + H]``.  Two
variants are built: a *chunk* integrator with the output grid
``s = 1/N, 2/N, ..., 1`` (``N = chunk_steps``) and a *point* integrator with
the single output ``s = 1`` used by event location.  The event function

    psi(t, x, p) = max(d_1, ..., d_m, -c_1, ..., -c_r)

is ``>= 0`` exactly when some guard says "jump" or some flow margin says
"outside C"; its mapped version evaluates a whole chunk in one call.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError
from ._settings import SimulationSettings
from ._system import HybridSystem

__all__ = ["CompiledSystem", "compiled_for"]

#: psi when the system has neither guards nor a flow margin: never an event.
_NO_EVENT = -np.inf

# (id(system) -> {settings -> CompiledSystem}); entries are dropped by a
# weakref finalizer when the system is garbage collected.  CompiledSystem
# holds no reference to the system itself, so the cache keeps nothing alive.
_CACHE: dict[int, dict[SimulationSettings, "CompiledSystem"]] = {}


def _symbols(kind: Any, system: HybridSystem) -> tuple[Any, Any, Any, Any]:
    return kind.sym("t"), kind.sym("x", system.n_x), kind.sym("p", system.n_p), kind.sym("s")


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


@dataclass(frozen=True)
class CompiledSystem:
    """Compiled CasADi Functions of one system under one set of settings.

    Attributes
    ----------
    chunk : casadi.Function
        Integrator ``(x0, P) -> xf`` with ``xf`` of shape ``(n_x, N)``.
    point : casadi.Function
        Integrator ``(x0, P) -> xf`` with the single output ``s = 1``.
    psi_map : casadi.Function
        ``(t[1xN], x[n_x x N], p) -> psi[1xN]``.
    sets : casadi.Function
        ``(t, x, p) -> (d[m], c[r], psi)``.
    guards, jump_maps : tuple of casadi.Function
        One per jump component, in listed order.
    grid : numpy.ndarray
        The normalised output grid ``1/N, ..., 1``.
    """

    chunk: ca.Function
    point: ca.Function
    psi_map: ca.Function
    sets: ca.Function
    guards: tuple[ca.Function, ...]
    jump_maps: tuple[ca.Function, ...]
    grid: np.ndarray
    n_margins: int

    @classmethod
    def build(cls, system: HybridSystem, settings: SimulationSettings) -> "CompiledSystem":
        """Compile ``system`` for ``settings`` (SX when the model allows it, else MX)."""
        try:
            return cls._build(ca.SX, system, settings)
        except (RuntimeError, NotImplementedError, TypeError):
            # Functions that cannot be evaluated symbolically in SX (e.g. an
            # MX Function with embedded calls) are wrapped in an MX graph.
            try:
                return cls._build(ca.MX, system, settings)
            except RuntimeError as err:
                raise ModelDefinitionError(
                    f"could not compile the flow of '{system.name}' into an integrator: {err}. "
                    "Check that flow, guards and flow_margin are pure (t, x, p) CasADi Functions."
                ) from err

    @classmethod
    def _build(cls, kind: Any, system: HybridSystem, settings: SimulationSettings) -> "CompiledSystem":
        n = settings.chunk_steps
        grid = np.arange(1, n + 1, dtype=float) / n
        grid[-1] = 1.0
        z, big_p, s = kind.sym("z", system.n_x), kind.sym("P", 2 + system.n_p), kind.sym("s")
        t0, h, p = big_p[0], big_p[1], big_p[2:]
        ode = h * system.flow(t0 + s * h, z, p)
        dae = {"x": z, "p": big_p, "t": s, "ode": ode}
        plugin = settings.integrator
        chunk = ca.integrator(f"{system.name}_chunk", plugin, dae, 0.0, list(grid), _integrator_options(settings, n))
        point = ca.integrator(f"{system.name}_point", plugin, dae, 0.0, [1.0], _integrator_options(settings, 1))

        t, x, p, _ = _symbols(kind, system)
        d = ca.vertcat(*[jc.guard(t, x, p) for jc in system.jumps]) if system.jumps else kind(0, 1)
        c = system.flow_margin(t, x, p) if system.flow_margin is not None else kind(0, 1)
        c = ca.reshape(c, -1, 1)
        terms = ca.vertcat(d, -c)
        psi = ca.mmax(terms) if terms.numel() else kind(_NO_EVENT)
        sets = ca.Function(f"{system.name}_sets", [t, x, p], [d, c, psi], ["t", "x", "p"], ["d", "c", "psi"])
        psi_fun = ca.Function(f"{system.name}_psi", [t, x, p], [psi])
        psi_map = psi_fun.map(n)
        return cls(
            chunk=chunk,
            point=point,
            psi_map=psi_map,
            sets=sets,
            guards=tuple(jc.guard for jc in system.jumps),
            jump_maps=tuple(jc.jump_map for jc in system.jumps),
            grid=grid,
            n_margins=int(c.numel()),
        )


def compiled_for(system: HybridSystem, settings: SimulationSettings) -> CompiledSystem:
    """The :class:`CompiledSystem` of ``(system, settings)``, compiled on first use."""
    key = id(system)
    per_system = _CACHE.get(key)
    if per_system is None:
        per_system = _CACHE[key] = {}
        weakref.finalize(system, _CACHE.pop, key, None)
    compiled = per_system.get(settings)
    if compiled is None:
        compiled = per_system[settings] = CompiledSystem.build(system, settings)
    return compiled
