"""Manifolds and the certificate reduction of the paper's example.

The paper leaves ``X*`` unnamed.  Three candidates, all with the formation
radius held at the commander equilibrium ``R* = g T*``:

``"forced"``
    the forced steady-state motion of the proportional controller,
    ``X_i*(t) = c_lag(t) + R* [cos θ_i, sin θ_i]`` with, per axis,
    ``c_lag = A k_p (k_p sin ωt - ω cos ωt) / (k_p² + ω²)`` (the unique bounded
    solution of ``c_lag' = k_p (c - c_lag)``);
``"reference"``
    the reference itself, ``X_i* = c(t) + R* [cos θ_i, sin θ_i]``: not invariant
    for the proportional controller (the flow at ``x_p = 0`` is ``-c'(t)``);
``"reference"`` with ``controller="feedforward"``
    invariant: the controller with a model of the reference tracks it exactly.

On the invariant set ``S1 = 0`` (every survivor found: ``S1+ = S1 ⊙ Ya_1``
keeps zeros) the loop in offsets is time-invariant: the cohesion depends on
relative positions only, and those are constant on the manifold.  The
certificate's states are ``xi_p = [x_p, e_m,cohesion]`` and
``xi_c = [P - P*, T - T*, e_u]``; the survivor components of ``e_m`` are driven
by the path and read by nothing once ``S1 = 0`` (they stay out of ``A_p``, and
the reduction checks they do not enter).  The tracking residual
``|mean_i(X_i - Xref_i)|`` then tends to ``|c_lag(t) - c(t)|``, whose supremum
is the ultimate bound the certificate reports.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._errors import ParameterError
from ..certify import Reduction
from ..loop import ClosedLoop, OperatingPoint
from ._search_rescue_params import SearchRescueConfig

__all__ = ["MANIFOLDS", "manifold", "reduction", "cohesion_hessian_bound", "residual_ultimate_bound",
           "formation_min_distance"]

MANIFOLDS = ("forced", "reference")
#: max over u of |sech(u)^2 tanh(u)| = 2 / (3 sqrt(3)), for the bound on sigma''.
SECH2_TANH_MAX = 2.0 / (3.0 * np.sqrt(3.0))


def _p(loop: ClosedLoop, params, name):
    return float(params[loop.params.index(name)])


def manifold(loop: ClosedLoop, config: SearchRescueConfig, kind: str, params, equilibrium) -> OperatingPoint:
    """The :class:`OperatingPoint` for ``kind`` in :data:`MANIFOLDS` (see the module docstring)."""
    if kind not in MANIFOLDS:
        raise ParameterError(f"manifold must be one of {MANIFOLDS}; got {kind!r}")
    P_star, T_star, R_star = equilibrium
    na, ns = config.n_agents, config.n_survivors
    t, p = ca.SX.sym("t"), loop.params.symbol
    A, kp = loop.params["amplitude"], loop.params["k_p"]
    w = (loop.params["omega_1"], loop.params["omega_2"])
    theta = 2.0 * np.pi * np.arange(na) / na
    if kind == "forced" and config.controller == "proportional":
        centre = [A * kp * (kp * ca.sin(wk * t) - wk * ca.cos(wk * t)) / (kp ** 2 + wk ** 2) for wk in w]
        label = "forced steady-state motion of the formation at radius R* (proportional controller)"
    else:
        centre = [A * ca.sin(wk * t) for wk in w]
        label = "the reference formation at radius R* (centre c(t))"
    X = ca.vertcat(*[centre[ax] + R_star * (np.cos(th) if ax == 0 else np.sin(th)) for th in theta for ax in (0, 1)])
    Xfun = ca.Function("X_star", [t, p], [X])
    cohesion = float(np.asarray(loop.dynamics.h_a(np.asarray(Xfun(0.0, params)).ravel(), params)).ravel()[-1])
    S_star = np.concatenate([np.zeros(ns), [cohesion]])
    return OperatingPoint(Xfun, S_star, [P_star], [T_star], [R_star], label=label)


def reduction(loop: ClosedLoop, oc, config: SearchRescueConfig, params, grad_cohesion: np.ndarray) -> Reduction:
    """States ``xi_p = [x_p, e_m_cohesion]``, ``xi_c = [x_c, e_u]`` on the invariant set ``S1 = 0``."""
    if config.error_reading != "held":
        raise ParameterError("the certificate reduction needs error_reading='held' (the sample resets e_m)")
    s = oc.slices
    ns = config.n_survivors
    xp = list(range(s["x_p"].start, s["x_p"].stop))
    em_c = s["e_m"].start + ns                       # cohesion component of e_m
    xc = list(range(s["x_c"].start, s["x_c"].stop))
    eu = list(range(s["e_u"].start, s["e_u"].stop))
    plant, commander = tuple(xp + [em_c]), tuple(xc + eu)
    n_q, sel = len(oc.names), plant + commander
    emb = np.zeros((n_q, len(sel)))
    for col, k in enumerate(sel):
        emb[k, col] = 1.0
    # the held cohesion S2 equals the held sample: S2 - c* = e_m,c + (Ya2(X) - c*) ≈ e_m,c + grad c · x_p
    s2 = s["w_p"].start + ns
    emb[s2, len(xp)] = 1.0
    emb[s2, : len(xp)] = grad_cohesion
    ignored = tuple(range(s["e_m"].start, s["e_m"].start + ns))
    return Reduction(plant, commander, emb, ignored,
                     "S1 = 0 (every survivor found; invariant since S1+ = S1 ⊙ Ya_1) and S2 = held cohesion sample")


def formation_min_distance(config: SearchRescueConfig, R_star: float) -> float:
    """Smallest distance between two agents on the ring of radius ``R*``: ``2 R* sin(π / n_a)``."""
    return 2.0 * abs(R_star) * np.sin(np.pi / config.n_agents)


def cohesion_hessian_bound(loop: ClosedLoop, config: SearchRescueConfig, params, s_min: float) -> float:
    """Proved bound on ``||∇² cohesion(X)||`` where every pair of agents is at least ``s_min`` apart.

    ``cohesion = K Σ_{i≠j} σ(|X_i - X_j|) + const``, ``K = 1/(n(n-1))``.  For
    ``f(u) = σ(|u|)``, ``∇²f = σ'' ûû' + (σ'/|u|)(I - ûû')``, so
    ``||∇²f|| <= h = max(sup|σ''|, sup|σ'| / s_min)`` with ``σ' = -(k/2) sech²``,
    ``σ'' = k² sech² tanh`` (``k`` = ``sigma_slope``; ``|sech² tanh| <= 2/(3√3)``).
    The Hessian of the sum is ``K Σ L_ij ⊗ ∇²f(u_ij)`` with ``L_ij = (e_i - e_j)(e_i - e_j)'``
    positive semidefinite, hence bounded by ``h K ||Σ L_ij|| = h K 2n = 2h / (n - 1)``.
    """
    if not s_min > 0:
        raise ParameterError(f"the region lets agents coincide (s_min = {s_min:.3g}); choose a smaller region")
    k = _p(loop, params, "sigma_slope")
    h = max(k ** 2 * SECH2_TANH_MAX, 0.5 * k / s_min)
    return 2.0 * h / (config.n_agents - 1)


def residual_ultimate_bound(loop: ClosedLoop, config: SearchRescueConfig, params) -> dict:
    """Ultimate bound on the tracking residual once ``x_p -> 0`` relative to the manifold.

    Proportional controller: ``Δ -> |c_lag(t) - c(t)|``, per axis of amplitude
    ``A ω / sqrt(k_p² + ω²)``; the bound is the norm of the two amplitudes
    (attained when the phases align), with the Lyapunov/ISS bound
    ``sup|c'| / k_p`` per axis for comparison.  Feedforward controller: 0.
    """
    if config.controller == "feedforward":
        return {"bound": 0.0, "per_axis": [0.0, 0.0], "iss_bound": 0.0}
    A, kp = _p(loop, params, "amplitude"), _p(loop, params, "k_p")
    amps = [A * _p(loop, params, w) / np.sqrt(kp ** 2 + _p(loop, params, w) ** 2) for w in ("omega_1", "omega_2")]
    iss = [A * _p(loop, params, w) / kp for w in ("omega_1", "omega_2")]
    return {"bound": float(np.hypot(*amps)), "per_axis": [float(a) for a in amps], "iss_bound": float(np.hypot(*iss))}
