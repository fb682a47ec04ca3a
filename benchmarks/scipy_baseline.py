"""A straightforward scipy baseline of the paper's search-and-rescue loop.

This is the comparison point of issue 9: the closed loop of the paper's
example (§IV) written directly from its equations in numpy, integrated by
:func:`scipy.integrate.solve_ivp` (``DOP853``) with scipy's own event
location for the two triggers, restarted after every sample.  It does not
call any CasADi Function of the toolkit: only the *data* of the example
(parameter values, survivor positions, Table I) is read from
:class:`hai_analysis.library.SearchRescueConfig`, so that both sides
simulate the same mission.

Model (docs/paper_example.md, docs/paper_example.md, ``library/_search_rescue.py``),
state ``z = [X, S1, S2, held, P, T, R, eta_p, eta_c]`` in the toolkit's order
(``X`` agent-major ``x, y`` pairs, ``held`` the last plant sample of ``Ya``,
the ``"held"`` error reading):

* agents ``X_i' = k_p (c(t) + R d_i - X_i)``, ``c(t) = A [sin(w1 t), sin(w2 t)]``,
  ``d_i = [cos θ_i, sin θ_i]``, ``θ_i = 2π (i-1)/n_a``;
* ``σ(d) = 0.5 (1 - tanh(s (d - r)))``; detection ``Ya1_j = 1 - tanh(Σ_i σ(|Xs_j - X_i|))``,
  cohesion ``Ya2 = (Σ_{i,j} σ(|X_i - X_j|) - n_a) / (n_a (n_a - 1))``;
* ``S' = 0``, ``held' = 0``; ``Ys = [a - mean(S1), S2]``;
  ``P' = w_f Ys1 + w_c Ys2 - r_P P``; ``T' = r_T (P - T)``; ``R' = 0``; ``eta' = 1``;
* plant trigger: ``e_m = held - Ya``, ``V_p = |Ya1|² + v |e_m1|²``, ``W_p = w |e_m1|²``
  (survivor components), guard ``min(eta_p - tau_p, W_p - V_p)``; jump ``S1 <- S1 ⊙ Ya1``,
  ``S2 <- Ya2``, ``held <- Ya``, ``eta_p <- 0``;
* commander trigger: ``Yc = g T``, ``e_u = R - Yc``, ``V_c = (Yc - Yc0)² + v e_u²``,
  ``W_u = w e_u²``, guard ``min(eta_c - tau_c, W_u - V_c)``; jump ``R <- Yc``,
  ``eta_c <- 0``.

A sampler is due when its guard is ``>= 0`` (the toolkit's closed jump set
``D_i = {eta_i >= tau_i} ∩ {V_i <= W_i}``).  When both are due at one
instant the plant jumps first, then the guards are evaluated again (the
toolkit's default jump order).  Samples are taken on ``[0, horizon)``: one that falls due
exactly at the horizon ends the run without a jump, as in the toolkit.

Run one mission from the command line::

    .venv/bin/python benchmarks/scipy_baseline.py --mission A --tau 1
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping

import numpy as np
from scipy.integrate import solve_ivp

from hai_analysis.library import HORIZON, MISSIONS, SearchRescueConfig

__all__ = ["BaselineModel", "BaselineArc", "simulate_mission", "RTOL", "ATOL", "METHOD", "SIMULTANEITY_TOL"]

#: Integration method of the baseline (explicit Runge-Kutta 8(5,3) with dense output).
METHOD = "DOP853"
#: Relative tolerance: the toolkit's default (``SimulationSettings.rtol``).
RTOL = 1e-12
#: Absolute tolerance: the toolkit's default (``SimulationSettings.atol``).
ATOL = 1e-14
#: At an event, a second sampler whose guard is within this of zero is due at the same
#: instant (the toolkit locates events to ``event_tol = 1e-12`` s and takes the right end).
SIMULTANEITY_TOL = 1e-12
#: Index of the plant sampler and of the commander sampler (the toolkit's jump-component order).
PLANT, COMMANDER = 0, 1
#: Jump order when both samplers are due: plant first (the toolkit's default).
JUMP_ORDER = (PLANT, COMMANDER)


@dataclass(frozen=True)
class BaselineModel:
    """Numeric data of the example: sizes, parameter values, survivor positions.

    Build with :meth:`from_config`; every field is a plain number or array.

    Attributes
    ----------
    n_agents, n_survivors : int
        ``n_a`` and ``n_s``.
    survivors : numpy.ndarray, shape (n_s, 2)
        Survivor positions (km).
    direction : numpy.ndarray, shape (n_a, 2)
        Ring directions ``[cos θ_i, sin θ_i]``.
    values : dict of str to float
        The model's named parameters (``k_p``, ``tau_p``, ``trust_rate``, ...).
    """

    n_agents: int
    n_survivors: int
    survivors: np.ndarray
    direction: np.ndarray
    values: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_config(cls, config: SearchRescueConfig | None = None,
                    overrides: Mapping[str, float] | None = None) -> "BaselineModel":
        """The example's data from a :class:`SearchRescueConfig` and named parameter overrides.

        Parameters
        ----------
        config : SearchRescueConfig, optional
            Sizes, readings, default values and survivor layout (paper defaults when omitted).
        overrides : mapping, optional
            Parameter values by the toolkit's names (e.g. ``{"tau_p": 0.1, "trust_rate": 0.7}``).

        Returns
        -------
        BaselineModel

        Examples
        --------
        >>> BaselineModel.from_config(overrides={"tau_p": 0.1}).values["tau_p"]
        0.1
        """
        cfg = config or SearchRescueConfig()
        if cfg.controller != "proportional" or cfg.trigger != "paper" or cfg.error_reading != "held":
            raise ValueError("the baseline implements the default structure: proportional controller, "
                             "the paper's triggers, held error reading")
        w1, w2 = cfg.frequencies
        values = {
            "k_p": cfg.k_p, "amplitude": cfg.amplitude, "omega_1": w1, "omega_2": w2,
            "sigma_slope": cfg.sigma_slope, "sigma_range": cfg.sigma_range, "found_offset": cfg.found_offset,
            "weight_found": cfg.weight_found, "weight_cohesion": cfg.weight_cohesion,
            "performance_rate": cfg.performance_rate, "trust_rate": cfg.trust_rate,
            "intervention_gain": cfg.intervention_gain, "commander_target": cfg.commander_target,
            "v_error_weight": cfg.v_error_weight, "w_error_weight": cfg.w_error_weight,
            "tau_p": cfg.tau_p, "tau_c": cfg.tau_c,
        }
        unknown = set(overrides or {}) - set(values)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; known: {', '.join(values)}")
        values.update({k: float(v) for k, v in (overrides or {}).items()})
        theta = 2.0 * np.pi * np.arange(cfg.n_agents) / cfg.n_agents
        return cls(cfg.n_agents, cfg.n_survivors, np.asarray(cfg.survivors, dtype=float),
                   np.stack([np.cos(theta), np.sin(theta)], axis=1), values)

    # ------------------------------------------------------------------ layout
    @property
    def n_z(self) -> int:
        """State dimension ``2 n_a + 2 (n_s + 1) + 5``."""
        return 2 * self.n_agents + 2 * (self.n_survivors + 1) + 5

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Slices of ``X, S, held, P, T, R, eta_p, eta_c`` in ``z`` (the toolkit's order)."""
        nx, ns = 2 * self.n_agents, self.n_survivors + 1
        out, start = {}, 0
        for name, size in (("X", nx), ("S", ns), ("held", ns), ("P", 1), ("T", 1), ("R", 1),
                           ("eta_p", 1), ("eta_c", 1)):
            out[name] = slice(start, start + size)
            start += size
        return out

    # ----------------------------------------------------------------- signals
    def sigma(self, d: np.ndarray) -> np.ndarray:
        """Smooth indicator ``σ(d) = 0.5 (1 - tanh(s (d - r)))``."""
        v = self.values
        return 0.5 * (1.0 - np.tanh(v["sigma_slope"] * (d - v["sigma_range"])))

    def detection(self, pos: np.ndarray) -> np.ndarray:
        """``Ya1_j = 1 - tanh(Σ_i σ(|Xs_j - X_i|))`` for agent positions ``pos`` (n_a x 2)."""
        diff = self.survivors[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.einsum("jik,jik->ji", diff, diff))
        return 1.0 - np.tanh(self.sigma(dist).sum(axis=1))

    def cohesion(self, pos: np.ndarray) -> float:
        """``Ya2 = (Σ_{i,j} σ(|X_i - X_j|) - n_a) / (n_a (n_a - 1))`` (the diagonal gives ``σ(0)``)."""
        na = self.n_agents
        diff = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        return float((self.sigma(dist).sum() - na) / (na * (na - 1)))

    def outputs(self, z: np.ndarray) -> np.ndarray:
        """``Ya = [Ya1, Ya2]`` at state ``z``."""
        pos = z[self.slices["X"]].reshape(self.n_agents, 2)
        return np.append(self.detection(pos), self.cohesion(pos))

    def initial_state(self, mission: str) -> np.ndarray:
        """Table I mission: agents at one point, ``S1 = 1``, ``S2 = held = Ya(X0)``, ``R = g T0``, timers 0."""
        m = MISSIONS[mission.upper()]
        sl, z = self.slices, np.zeros(self.n_z)
        z[sl["X"]] = m.X0
        ya = self.outputs(z)
        z[sl["S"]] = np.append(np.ones(self.n_survivors), ya[-1])
        z[sl["held"]] = ya
        z[sl["P"]], z[sl["T"]] = m.P0, m.T0
        z[sl["R"]] = self.values["intervention_gain"] * m.T0
        return z

    # ---------------------------------------------------------- flow and jumps
    def make_rhs(self):
        """The flow ``f(t, z)`` as a closure over the parameter values (what solve_ivp calls)."""
        v, sl, na = self.values, self.slices, self.n_agents
        k_p, amp, w1, w2 = v["k_p"], v["amplitude"], v["omega_1"], v["omega_2"]
        a, wf, wc, r_p, r_t = (v["found_offset"], v["weight_found"], v["weight_cohesion"],
                               v["performance_rate"], v["trust_rate"])
        nx, i_s1, i_s2 = 2 * na, slice(sl["S"].start, sl["S"].stop - 1), sl["S"].stop - 1
        i_p, i_t, i_r = sl["P"].start, sl["T"].start, sl["R"].start
        i_eta = slice(sl["eta_p"].start, sl["eta_c"].stop)
        ring, inv_ns, n_z = self.direction, 1.0 / self.n_survivors, self.n_z

        def rhs(t: float, z: np.ndarray) -> np.ndarray:
            dz = np.zeros(n_z)
            centre = np.array((amp * math.sin(w1 * t), amp * math.sin(w2 * t)))
            dX = dz[:nx].reshape(na, 2)                  # a view: writes go into dz
            np.subtract(centre + z[i_r] * ring, z[:nx].reshape(na, 2), out=dX)
            dX *= k_p
            ys1 = a - z[i_s1].sum() * inv_ns
            dz[i_p] = wf * ys1 + wc * z[i_s2] - r_p * z[i_p]
            dz[i_t] = r_t * (z[i_p] - z[i_t])
            dz[i_eta] = 1.0
            return dz

        return rhs

    def plant_guard(self, t: float, z: np.ndarray) -> float:
        """``min(eta_p - tau_p, W_p - V_p)``: ``>= 0`` when the plant sampler is due."""
        v, sl, ns = self.values, self.slices, self.n_survivors
        ya1 = self.detection(z[sl["X"]].reshape(self.n_agents, 2))
        e2 = float(np.sum((z[sl["held"]][:ns] - ya1) ** 2))
        gap = v["w_error_weight"] * e2 - (float(ya1 @ ya1) + v["v_error_weight"] * e2)
        return min(z[sl["eta_p"].start] - v["tau_p"], gap)

    def commander_guard(self, t: float, z: np.ndarray) -> float:
        """``min(eta_c - tau_c, W_u - V_c)``: ``>= 0`` when the commander sampler is due."""
        v, sl = self.values, self.slices
        yc = v["intervention_gain"] * z[sl["T"].start]
        e_u = z[sl["R"].start] - yc
        gap = v["w_error_weight"] * e_u ** 2 - ((yc - v["commander_target"]) ** 2 + v["v_error_weight"] * e_u ** 2)
        return min(z[sl["eta_c"].start] - v["tau_c"], gap)

    def jump(self, k: int, z: np.ndarray) -> np.ndarray:
        """Jump map of sampler ``k`` (:data:`PLANT` or :data:`COMMANDER`)."""
        sl, ns, out = self.slices, self.n_survivors, z.copy()
        if k == PLANT:
            ya = self.outputs(z)
            s = out[sl["S"]]
            s[:ns] *= ya[:ns]
            s[ns] = ya[ns]
            out[sl["held"]] = ya
            out[sl["eta_p"]] = 0.0
        else:
            out[sl["R"]] = self.values["intervention_gain"] * z[sl["T"].start]
            out[sl["eta_c"]] = 0.0
        return out


@dataclass(frozen=True)
class BaselineArc:
    """Result of :func:`simulate_mission`.

    Attributes
    ----------
    t, z : numpy.ndarray
        Integrator steps of every flow interval (``z`` rows), as solve_ivp returns them.
    sample_t, sample_component : numpy.ndarray
        Time and sampler (0 plant, 1 commander) of each jump, in order.
    sample_z_before, sample_z_after : numpy.ndarray
        States just before and after each jump.
    n_rhs : int
        Right-hand-side evaluations over the mission.
    """

    t: np.ndarray
    z: np.ndarray
    sample_t: np.ndarray
    sample_component: np.ndarray
    sample_z_before: np.ndarray
    sample_z_after: np.ndarray
    n_rhs: int


def simulate_mission(model: BaselineModel, mission: str = "A", horizon: float = HORIZON, *,
                     rtol: float = RTOL, atol: float = ATOL, max_step: float = np.inf) -> BaselineArc:
    """Simulate one mission: solve_ivp between samples, scipy events for the triggers.

    Parameters
    ----------
    model : BaselineModel
        The example's data (``tau_p``, ``tau_c`` and the commander's traits among its values).
    mission : {"A", "B", "C"}
        Table I mission.
    horizon : float
        End time (s); the mission starts at 0.
    rtol, atol : float
        Tolerances of DOP853 (default: the toolkit's).
    max_step : float
        Largest integrator step (default unbounded, scipy's default).

    Returns
    -------
    BaselineArc

    Examples
    --------
    >>> arc = simulate_mission(BaselineModel.from_config(), "A", 5.0)
    >>> int(arc.sample_component[0]), round(float(arc.sample_t[0]), 6)
    (0, 1.0)
    """
    rhs, guards = model.make_rhs(), (model.plant_guard, model.commander_guard)
    events = []
    for g in guards:
        def event(t, z, g=g):
            return g(t, z)
        event.terminal, event.direction = True, 1.0
        events.append(event)

    t, z = 0.0, model.initial_state(mission)
    ts, zs, samples, n_rhs = [np.array([t])], [z[None, :]], [], 0

    def jump_all_due(t: float, z: np.ndarray, forced: set[int]) -> np.ndarray:
        jumped = True
        while jumped:
            jumped = False
            for k in JUMP_ORDER:
                if k in forced or guards[k](t, z) >= -SIMULTANEITY_TOL:
                    forced.discard(k)
                    z_new = model.jump(k, z)
                    samples.append((k, t, z, z_new))
                    z, jumped = z_new, True
        return z

    z = jump_all_due(t, z, set())
    while horizon - t > 0.0:
        sol = solve_ivp(rhs, (t, horizon), z, method=METHOD, rtol=rtol, atol=atol, events=events,
                        max_step=max_step)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
        n_rhs += sol.nfev
        ts.append(sol.t[1:])
        zs.append(sol.y[:, 1:].T)
        t, z = float(sol.t[-1]), sol.y[:, -1].copy()
        if sol.status != 1 or horizon - t <= SIMULTANEITY_TOL:
            break                       # reached the horizon (a sample due at t = horizon is not taken)
        forced = {k for k, te in enumerate(sol.t_events) if te.size and abs(te[-1] - t) <= SIMULTANEITY_TOL}
        z = jump_all_due(t, z, forced)
        ts.append(np.array([t]))
        zs.append(z[None, :])
    n = model.n_z
    return BaselineArc(
        t=np.concatenate(ts), z=np.concatenate(zs, axis=0),
        sample_t=np.array([s[1] for s in samples], dtype=float),
        sample_component=np.array([s[0] for s in samples], dtype=int),
        sample_z_before=np.array([s[2] for s in samples]).reshape(-1, n),
        sample_z_after=np.array([s[3] for s in samples]).reshape(-1, n),
        n_rhs=n_rhs,
    )


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="A", choices=sorted(MISSIONS))
    parser.add_argument("--tau", type=float, default=1.0)
    parser.add_argument("--horizon", type=float, default=HORIZON)
    args = parser.parse_args()
    model = BaselineModel.from_config(overrides={"tau_p": args.tau, "tau_c": args.tau})
    start = time.perf_counter()
    arc = simulate_mission(model, args.mission, args.horizon)
    wall = time.perf_counter() - start
    counts = np.bincount(arc.sample_component, minlength=2)
    print(f"M^{args.mission} tau={args.tau:g}: {counts[PLANT]} plant / {counts[COMMANDER]} commander samples, "
          f"{arc.n_rhs} rhs calls, {wall:.3f} s")


if __name__ == "__main__":
    _main()
