"""A linear five-state human–autonomy loop as a ready closed loop.

An autonomous vehicle advances along a task (a corridor, a survey line) to
a set-point ``R`` chosen by a human commander; the further the commander
trusts it, the further ahead the set-point.  Every block is linear (affine)
and built only from the public API (:mod:`hai_analysis.blocks`,
:func:`hai_analysis.loop.assemble`); all constants are named in
:class:`LinearHAIConfig`.

=========================  =======  ======================================================
block                      state    equations
=========================  =======  ======================================================
system (PD controller)     ``X``    ``x' = v``, ``v' = k_x (R - x) - k_v v``; ``Ya = x``
status interface (ZOH)     ``S``    ``S' = 0``, ``S+ = Ya``; ``Ys = S``
performance estimation     ``P``    ``P' = r_P (Ys / x_goal - P)``
trust (second order)       ``T``    ``T_0' = T_1``, ``T_1' = ω_T² (P - T_0) - 2 ζ_T ω_T T_1``;
                                    ``Yc = g T_0 + r_0``
intervention (ZOH)         ``R``    ``R' = 0``, ``R+ = Yc``
=========================  =======  ======================================================

Units: ``x`` [m] position along the task, ``v`` [m/s] velocity, ``S`` [m]
the last reported position, ``P`` [-] the commander's estimate of the
fraction of the task goal ``x_goal`` reached (1 at the goal), ``T_0`` [-]
trust (0 none, 1 full), ``T_1`` [1/s] *trust momentum* (the rate of change of
trust: trust has inertia, a critically damped second-order response to
performance), ``R`` [m] the commanded set-point.  The model has no
saturation; along the missions of :data:`LINEAR_HAI_MISSIONS` trust stays in
``[0.08, 0.95]`` and the position in ``[0, 8]`` m.

**Equilibrium** (closed form, :func:`linear_hai_equilibrium`).  ``x' = v' = 0``
gives ``v* = 0``, ``x* = R*``; the ZOH fixed points give ``S* = x*`` and
``R* = Yc*``; ``P' = 0`` gives ``P* = x*/x_goal``; the trust block gives
``T_1* = 0``, ``T_0* = P*``.  Hence ``x* = g x*/x_goal + r_0``:

    x* = r_0 / (1 - ℓ),   ℓ = g / x_goal   (the loop's DC gain),

unique whenever ``ℓ ≠ 1`` (and ``k_x, r_P, ω_T ≠ 0``).  Defaults
(``g = 1 m``, ``r_0 = 3.5 m``, ``x_goal = 10 m``): ``ℓ = 0.1``, ``x* = R* = S* = 3.889 m``,
``v* = 0``, ``P* = T_0* = 0.3889``, ``T_1* = 0``.  (With ``g = 3 m``, ``ℓ = 0.3``, the loop is as
stable but the two-block small-gain certificate fails: ``c_p c_c = 1.8`` at ``tau = 0.05 s``.)

**Stability with continuous feedback** (``S = Ya``, ``R = Yc``).  The
Jacobian in ``[x, v, P, T_0, T_1]`` is

    [[0,           1,    0,      0,        0          ],
     [-k_x,       -k_v,  0,      k_x g,    0          ],
     [r_P/x_goal,  0,   -r_P,    0,        0          ],
     [0,           0,    0,      0,        1          ],
     [0,           0,    ω_T²,  -ω_T²,    -2 ζ_T ω_T  ]]

a positive-feedback cascade of stable blocks with DC loop gain ``ℓ < 1``;
its characteristic polynomial is
``(s² + k_v s + k_x)(s + r_P)(s² + 2ζ_T ω_T s + ω_T²) - ℓ k_x r_P ω_T²``.
At the defaults its eigenvalues are ``-2.042 ± 0.193j``, ``-0.816 ± 0.301j``
and ``-0.283``: exponentially stable with margin (all real parts < -0.05).

**Periodic sampling** (``trigger="periodic"``, ``h_status = h_intervention = h``).
The monodromy matrix of the linear sampled loop has spectral radius below 1
for every ``h`` tried in ``(0, 30]`` s (at ``g = 3 m``; tending to ``sqrt(ℓ)`` for long periods): between samples every block settles, and the loop
reduces to ``x_{k+1} = ℓ x_{k-1} + const``.  Simulations converge for
``h`` up to 20 s and for unequal pairs (0.1 s, 10 s), (10 s, 0.1 s).  A loop
with a DC gain ``|ℓ| < 1`` and stable blocks has no finite periodic limit;
a certificate's ``tau*`` bound is therefore only a conservative number here.

**Triggers** (relative thresholds in the style of Tabuada 2007, with the
time regularisation of docs/model.md, flow and jump sets).  Plant sampler:
``V_p = σ_s² (Ya - y*)²``, ``W_p = e_m²``, with ``y* = x*`` written through the
parameters; commander sampler: ``V_c = σ_i² (Yc - Yc*)²``, ``W_u = e_u²``,
``Yc* = R* = x*``.  A sampler samples when its timer has reached its minimum
inter-sample time and ``|e| >= σ |output deviation|``.  The minimum
inter-sample times are the parameters ``h_status`` (plant sampler) and
``h_intervention`` (commander sampler), deliberately *not* ``tau_p``/``tau_c``:
the model checks that the toolkit follows the names a trigger rule gives.
``trigger="periodic"`` sets ``V = W = 0`` (a sample every ``h``).

Extra output: ``tracking_error = R - x`` [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping

import casadi as ca
import numpy as np

from .._errors import ParameterError
from ._config import replace_checked
from ..blocks import (
    CommanderInterface,
    CommanderTrust,
    Parameter,
    ParameterSet,
    PerformanceEstimation,
    StatusInterface,
    SystemDynamics,
    TriggerRule,
    zoh,
)
from ..loop import ClosedLoop, assemble

__all__ = [
    "LinearHAIConfig",
    "LinearHAIMission",
    "LINEAR_HAI_MISSIONS",
    "LINEAR_HAI_KAPPA_NAMES",
    "linear_hai_loop",
    "linear_hai_initial_state",
    "linear_hai_equilibrium",
]

#: The per-commander parameters (the paper's ``kappa``).
LINEAR_HAI_KAPPA_NAMES = ("performance_rate", "trust_frequency", "trust_damping", "intervention_gain",
                          "intervention_offset")

_TRIGGERS = ("relative", "periodic")


@dataclass(frozen=True)
class LinearHAIConfig:
    """Structural setting and default parameter values of the linear loop.

    Every scalar becomes a named parameter of the model (changeable per run,
    e.g. ``params={"h_status": 0.05}``); ``trigger`` changes the graph.

    Attributes
    ----------
    trigger : {"relative", "periodic"}
        ``"relative"``: the relative-threshold rules of the module docstring;
        ``"periodic"``: ``V = W = 0``, each sampler samples every ``h``.
    k_x : float
        Position gain of the vehicle's PD controller, ``v' = k_x (R - x) - k_v v`` [1/s²].
    k_v : float
        Velocity (damping) gain of the PD controller [1/s]; with ``k_x = 4``,
        ``k_v = 4`` the vehicle alone is critically damped (double pole at -2).
    x_goal : float
        Position of the task goal [m]; the performance estimate is the fraction
        of it reached, ``P -> Ys / x_goal``.
    performance_rate : float
        Rate ``r_P`` of the performance filter ``P' = r_P (Ys / x_goal - P)`` [1/s].
    trust_frequency : float
        Natural frequency ``ω_T`` of the second-order trust response [rad/s].
    trust_damping : float
        Damping ratio ``ζ_T`` of the trust response [-] (1: critically damped,
        trust does not overshoot performance).
    intervention_gain : float
        ``g`` in ``Yc = g T_0 + r_0``: set-point advance per unit trust [m].
    intervention_offset : float
        ``r_0`` in ``Yc = g T_0 + r_0``: the set-point commanded with zero trust [m].
    sigma_status : float
        Relative threshold ``σ_s`` of the plant sampler, ``V_p = σ_s² (Ya - y*)²`` [-].
        0.2 keeps the sampled loop close to the unsampled convergence rate
        (about 85 plant samples in 100 s from ``cold_start`` at ``h = 0.05 s``);
        0.5 samples about 30 times and converges markedly slower.
    sigma_intervention : float
        Relative threshold ``σ_i`` of the commander sampler, ``V_c = σ_i² (Yc - Yc*)²`` [-].
    h_status : float
        Minimum inter-sample time of the plant (status) sampler [s].
    h_intervention : float
        Minimum inter-sample time of the commander (intervention) sampler [s].

    Examples
    --------
    >>> LinearHAIConfig().with_overrides(trigger="periodic").trigger
    'periodic'
    """

    trigger: Literal["relative", "periodic"] = "relative"
    k_x: float = 4.0
    k_v: float = 4.0
    x_goal: float = 10.0
    performance_rate: float = 1.0
    trust_frequency: float = 0.5
    trust_damping: float = 1.0
    intervention_gain: float = 1.0
    intervention_offset: float = 3.5
    sigma_status: float = 0.2
    sigma_intervention: float = 0.2
    h_status: float = 0.1
    h_intervention: float = 0.5

    def __post_init__(self) -> None:
        if self.trigger not in _TRIGGERS:
            raise ParameterError(f"trigger must be one of {_TRIGGERS}; got {self.trigger!r}")
        if self.intervention_gain == self.x_goal:
            raise ParameterError("intervention_gain == x_goal makes the DC loop gain 1: no unique equilibrium")

    def with_overrides(self, **overrides) -> "LinearHAIConfig":
        """A copy with fields replaced (unknown names raise :class:`ParameterError`)."""
        return replace_checked(self, overrides)


@dataclass(frozen=True)
class LinearHAIMission:
    """Initial condition of one mission of the linear loop.

    Attributes
    ----------
    name : str
        Mission name.
    X0 : tuple of float
        Initial position [m] and velocity [m/s].
    P0 : float
        Initial performance estimate [-].
    T0 : tuple of float
        Initial trust [-] and trust momentum [1/s].
    description : str
        What the mission represents.
    """

    name: str
    X0: tuple[float, float]
    P0: float
    T0: tuple[float, float]
    description: str = ""


#: Named initial conditions (both samplers just sampled: ``S0 = Ya``, ``R0 = Yc``).
LINEAR_HAI_MISSIONS = {
    "cold_start": LinearHAIMission("cold_start", (0.0, 0.0), 0.0, (0.1, 0.0),
                                   "vehicle at the start, commander with little trust and no evidence yet"),
    "overtrust": LinearHAIMission("overtrust", (8.0, 0.0), 0.9, (0.95, 0.0),
                                  "vehicle far ahead, commander over-trusting: both must come back"),
    "disturbed": LinearHAIMission("disturbed", (5.0, 1.5), 0.5, (0.5, -0.1),
                                  "at the equilibrium position but pushed forward, trust already falling"),
}


def _parameter_set(cfg: LinearHAIConfig) -> ParameterSet:
    return ParameterSet([
        Parameter("k_x", cfg.k_x, "PD position gain of the vehicle [1/s^2]"),
        Parameter("k_v", cfg.k_v, "PD velocity (damping) gain of the vehicle [1/s]"),
        Parameter("x_goal", cfg.x_goal, "position of the task goal; P is the fraction of it reached [m]"),
        Parameter("performance_rate", cfg.performance_rate, "rate r_P of the performance filter [1/s]"),
        Parameter("trust_frequency", cfg.trust_frequency, "natural frequency omega_T of the trust response [rad/s]"),
        Parameter("trust_damping", cfg.trust_damping, "damping ratio zeta_T of the trust response [-]"),
        Parameter("intervention_gain", cfg.intervention_gain, "g in Yc = g T + r0, set-point per unit trust [m]"),
        Parameter("intervention_offset", cfg.intervention_offset, "r0 in Yc = g T + r0, set-point at zero trust [m]"),
        Parameter("sigma_status", cfg.sigma_status, "relative threshold of the plant (status) sampler [-]"),
        Parameter("sigma_intervention", cfg.sigma_intervention, "relative threshold of the commander sampler [-]"),
        Parameter("h_status", cfg.h_status, "minimum inter-sample time of the plant (status) sampler [s]"),
        Parameter("h_intervention", cfg.h_intervention, "minimum inter-sample time of the commander sampler [s]"),
    ])


def _equilibrium_position(x_goal, gain, offset):
    """``x* = r_0 / (1 - g / x_goal)`` (works on numbers and on CasADi symbols)."""
    return offset / (1.0 - gain / x_goal)


def linear_hai_loop(config: LinearHAIConfig | None = None) -> ClosedLoop:
    """Build the linear five-state human–autonomy loop.

    Parameters
    ----------
    config : LinearHAIConfig, optional
        Trigger setting and default parameter values; :class:`LinearHAIConfig`
        defaults when omitted.

    Returns
    -------
    ClosedLoop
        Model ``"linear_hai"`` with state ``z = [x, v, S, P, T, T_rate, R, eta_p,
        eta_c]``, trigger ``tau`` names ``h_status`` and ``h_intervention``, and the
        extra output ``tracking_error``.

    Examples
    --------
    >>> loop = linear_hai_loop()
    >>> loop.state_names
    ('x', 'v', 'S', 'P', 'T', 'T_rate', 'R', 'eta_p', 'eta_c')
    >>> loop.plant_trigger.tau, loop.commander_trigger.tau
    ('h_status', 'h_intervention')
    >>> eq = linear_hai_equilibrium(loop)
    >>> float(eq["X"][0]), float(eq["P"][0]), float(eq["R"][0])
    (5.0, 0.5, 5.0)
    """
    cfg = config or LinearHAIConfig()
    ps = _parameter_set(cfg)

    # --- system controller and dynamics -------------------------------------
    X, R = ca.SX.sym("X", 2), ca.SX.sym("R")
    position, velocity = X[0], X[1]
    dX = ca.vertcat(velocity, ps["k_x"] * (R - position) - ps["k_v"] * velocity)
    dynamics = SystemDynamics.define(X, R, dX, position, params=ps, state_names=["x", "v"], output_names=["Ya"])

    # --- system status interface (sampler 1) ----------------------------------
    S = ca.SX.sym("S")
    status = StatusInterface.define(zoh(1), S, S, params=ps, names=["S"], output_names=["Ys"])

    # --- performance, trust and intervention ------------------------------------
    P, Ys = ca.SX.sym("P"), ca.SX.sym("Ys")
    perf = PerformanceEstimation.define(P, Ys, ps["performance_rate"] * (Ys / ps["x_goal"] - P),
                                        params=ps, names=["P"])
    T, P_in = ca.SX.sym("T", 2), ca.SX.sym("P_in")
    omega, zeta = ps["trust_frequency"], ps["trust_damping"]
    dT = ca.vertcat(T[1], omega ** 2 * (P_in - T[0]) - 2.0 * zeta * omega * T[1])
    Yc = ps["intervention_gain"] * T[0] + ps["intervention_offset"]
    trust = CommanderTrust.define(T, P_in, Ys, dT, Yc, params=ps, kappa_names=LINEAR_HAI_KAPPA_NAMES,
                                  names=["T", "T_rate"], output_names=["Yc"])
    commander = CommanderInterface(zoh(1), names=("R",))

    # --- trigger rules -------------------------------------------------------------
    y_star = _equilibrium_position(ps["x_goal"], ps["intervention_gain"], ps["intervention_offset"])
    if cfg.trigger == "periodic":   # V = W = 0: D_i = {eta_i >= h_i}, a sample every h_i
        plant_rule = TriggerRule(lambda s: ca.SX(0), lambda e: ca.SX(0), tau="h_status", name="plant")
        commander_rule = TriggerRule(lambda s: ca.SX(0), lambda e: ca.SX(0), tau="h_intervention",
                                     name="commander")
    else:
        plant_rule = TriggerRule(V=lambda s: s.params["sigma_status"] ** 2 * (s.Ya[0] - y_star) ** 2,
                                 W=lambda e: e[0] ** 2, tau="h_status", name="plant")
        commander_rule = TriggerRule(V=lambda s: s.params["sigma_intervention"] ** 2 * (s.Yc[0] - y_star) ** 2,
                                     W=lambda e: e[0] ** 2, tau="h_intervention", name="commander")

    return assemble(
        "linear_hai", commander=commander, dynamics=dynamics, status=status, performance=perf, trust=trust,
        plant_trigger=plant_rule, commander_trigger=commander_rule, params=ps,
        outputs={"tracking_error": lambda s: s.R[0] - s.X[0]})


def _named_values(loop: ClosedLoop, params) -> dict[str, float]:
    """``{name: value}`` of the loop's parameters (defaults, overrides or a full vector)."""
    if params is None or isinstance(params, Mapping):
        vec = loop.param_values(params)
    else:
        vec = np.asarray(params, dtype=float).ravel()
        if vec.size != len(loop.params):
            raise ParameterError(f"parameter vector has {vec.size} entries; the model has {len(loop.params)}")
    return dict(zip(loop.params.names, (float(v) for v in vec)))


def linear_hai_equilibrium(loop: ClosedLoop, params=None) -> dict[str, np.ndarray]:
    """The unique equilibrium of the linear loop in closed form.

    ``x* = r_0 / (1 - g / x_goal)``, ``v* = 0``, ``S* = R* = x*``,
    ``P* = T_0* = x* / x_goal``, ``T_1* = 0`` (module docstring).

    Parameters
    ----------
    loop : ClosedLoop
        A loop built by :func:`linear_hai_loop`.
    params : mapping or array_like, optional
        Parameter overrides or a full parameter vector.

    Returns
    -------
    dict
        ``X``, ``S``, ``P``, ``T``, ``R`` (arrays) and ``z``, the full state
        with both timers zero.

    Raises
    ------
    ParameterError
        If ``intervention_gain == x_goal`` (no unique equilibrium).

    Examples
    --------
    >>> loop = linear_hai_loop()
    >>> eq = linear_hai_equilibrium(loop, {"intervention_offset": 7.0})
    >>> float(eq["X"][0]), float(eq["T"][0])
    (10.0, 1.0)
    """
    p = _named_values(loop, params)
    if p["intervention_gain"] == p["x_goal"]:
        raise ParameterError("intervention_gain == x_goal: the DC loop gain is 1 and there is no unique equilibrium")
    x_star = _equilibrium_position(p["x_goal"], p["intervention_gain"], p["intervention_offset"])
    perf = x_star / p["x_goal"]
    eq = dict(X=np.array([x_star, 0.0]), S=np.array([x_star]), P=np.array([perf]),
              T=np.array([perf, 0.0]), R=np.array([x_star]))
    eq["z"] = np.concatenate([eq["X"], eq["S"], eq["P"], eq["T"], eq["R"], [0.0, 0.0]])
    return eq


def linear_hai_initial_state(loop: ClosedLoop, mission: str | LinearHAIMission, params=None) -> np.ndarray:
    """Initial state of a named mission, both samplers just sampled.

    Parameters
    ----------
    loop : ClosedLoop
        A loop built by :func:`linear_hai_loop`.
    mission : str or LinearHAIMission
        A key of :data:`LINEAR_HAI_MISSIONS` or a mission.
    params : mapping or array_like, optional
        Parameter overrides (the initial set-point is ``R0 = Yc(T0)``).

    Returns
    -------
    numpy.ndarray
        ``z0`` with ``S0 = x0``, ``R0 = g T0 + r_0`` and zero timers.

    Examples
    --------
    >>> loop = linear_hai_loop()
    >>> linear_hai_initial_state(loop, "cold_start").round(3).tolist()
    [0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 3.8, 0.0, 0.0]
    """
    if isinstance(mission, str):
        if mission not in LINEAR_HAI_MISSIONS:
            raise ParameterError(f"unknown mission {mission!r}; choose one of {', '.join(LINEAR_HAI_MISSIONS)}")
        mission = LINEAR_HAI_MISSIONS[mission]
    return loop.initial_state(mission.X0, mission.P0, mission.T0, params=params)
