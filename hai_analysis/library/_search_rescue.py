"""The paper's swarm search-and-rescue example (§IV) as a ready closed loop.

Blocks, exactly as in the paper (constants named in
:class:`~hai_analysis.library.SearchRescueConfig`):

* agents ``X_i' = k_p (Xref_i - X_i)``, ``Xref_i = c(t) + R [cos θ_i, sin θ_i]``,
  ``θ_i = 2π (i-1)/n_a``, centre ``c(t) = E_a(t)`` (environmental input);
* output ``Ya = [(1 - tanh(Σ_i σ(|Xs_j - X_i|)))_j, Σ_j (-1 + Σ_i σ(|X_j - X_i|)) / (n_a (n_a-1))]``;
* status interface ``S' = 0``, ``S1+ = S1 ⊙ Ya_1``, ``S2+ = Ya_2``, ``S1(0) = 1``;
  ``Ys = [a - mean(S1), S2]`` (``a`` from the status reading);
* performance ``P' = [w_f, w_c] Ys - r_P P``; trust ``T' = r_T (P - T)``;
  intervention ``Yc = g T``, sampled by ZOH into the formation radius ``R``;
* triggers ``V_p = Σ_j Ya_1j² + 0.01 |e_m,1:n_s|²``, ``W_p = 10.01 |e_m,1:n_s|²``,
  ``V_c = (Yc - 1.41)² + 0.01 e_u²``, ``W_u = 10.01 e_u²``.

``Ya`` is built by :func:`._swarm_terms.swarm_outputs`, pair by pair (the original graph) or in
matrix form (``SearchRescueConfig.assembly``).

Extra outputs: the residual ``Δ = |mean_i (X_i - Xref_i)|`` and the
formation centroid.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..blocks import (
    CommanderInterface,
    CommanderTrust,
    Parameter,
    ParameterSet,
    PerformanceEstimation,
    StatusInterface,
    SystemDynamics,
    TriggerRule,
    custom_protocol,
    zoh,
)
from ..loop import ClosedLoop, assemble
from ._search_rescue_params import MISSIONS, Mission, SearchRescueConfig
from ._swarm_terms import swarm_outputs

__all__ = ["search_and_rescue", "mission_initial_state", "KAPPA_NAMES"]

#: The per-commander parameters (the paper's ``kappa``).
KAPPA_NAMES = ("weight_found", "weight_cohesion", "performance_rate", "trust_rate", "intervention_gain")


def _parameter_set(cfg: SearchRescueConfig) -> ParameterSet:
    w1, w2 = cfg.frequencies
    return ParameterSet([
        Parameter("k_p", cfg.k_p, "agent controller gain [1/s]"),
        Parameter("amplitude", cfg.amplitude, "Lissajous amplitude of the formation centre [km]"),
        Parameter("omega_1", w1, "angular frequency of the centre's x motion [rad/s]"),
        Parameter("omega_2", w2, "angular frequency of the centre's y motion [rad/s]"),
        Parameter("sigma_slope", cfg.sigma_slope, "slope of the smooth indicator σ [1/km]"),
        Parameter("sigma_range", cfg.sigma_range, "range of the smooth indicator σ [km]"),
        Parameter("found_offset", cfg.found_offset, "a in Ys_1 = a - mean(S1) (1: found fraction, 0: typeset)"),
        Parameter("weight_found", cfg.weight_found, "performance weight of found survivors"),
        Parameter("weight_cohesion", cfg.weight_cohesion, "performance weight of swarm cohesion"),
        Parameter("performance_rate", cfg.performance_rate, "rate of the -P term of P' [1/s]"),
        Parameter("trust_rate", cfg.trust_rate, "trust rate r_T in T' = r_T (P - T) [1/s]"),
        Parameter("intervention_gain", cfg.intervention_gain, "Yc = g T, formation radius per unit trust [km]"),
        Parameter("commander_target", cfg.commander_target, "centre of V_c [km]"),
        Parameter("v_error_weight", cfg.v_error_weight, "error weight in V_p and V_c"),
        Parameter("w_error_weight", cfg.w_error_weight, "error weight in W_p and W_u"),
        Parameter("tau_p", cfg.tau_p, "minimum inter-sample time of the plant sampler [s]"),
        Parameter("tau_c", cfg.tau_c, "minimum inter-sample time of the commander sampler [s]"),
    ])


def search_and_rescue(config: SearchRescueConfig | None = None, *, triggers=None) -> ClosedLoop:
    """Build the paper's search-and-rescue closed loop.

    Parameters
    ----------
    config : SearchRescueConfig, optional
        Structure, readings and default parameter values; the paper's
        defaults when omitted.  ``config.assembly`` selects how the graph of
        ``Ya`` (detection and cohesion, :mod:`._swarm_terms`) is built: pair by
        pair in Python, the original graph, which ``"auto"`` keeps up to
        :data:`~._swarm_terms.PAIRWISE_MAX_AGENTS` agents so that the
        paper-sized model and its stored certificates keep their
        fingerprints; or in matrix form (``"vectorised"``, ``"auto"`` above
        that size), the same values up to rounding with half the SX nodes:
        the loop at 1,000 agents builds in about 12 s instead of over 120 s.
    triggers : callable, optional
        ``triggers(params) -> (plant_rule, commander_rule)``: replace the
        trigger rules (e.g. a certificate's design-mode triggers); ``params``
        is the model's :class:`~hai_analysis.blocks.ParameterSet`.

    Returns
    -------
    ClosedLoop
        With outputs ``residual``, ``centroid_x``, ``centroid_y`` besides the
        standard ones.

    Examples
    --------
    >>> loop = search_and_rescue()
    >>> loop.n_z, len(loop.params)
    (47, 17)
    """
    cfg = config or SearchRescueConfig()
    ps = _parameter_set(cfg)
    na, ns = cfg.n_agents, cfg.n_survivors
    theta = 2.0 * np.pi * np.arange(na) / na
    direction = ca.DM(np.stack([np.cos(theta), np.sin(theta)], axis=1))  # na x 2
    survivors = np.asarray(cfg.survivors, dtype=float)

    def sigma(d):
        return 0.5 * (1.0 - ca.tanh(ps["sigma_slope"] * (d - ps["sigma_range"])))

    # --- system controller and dynamics ---------------------------------------
    feedforward = cfg.controller == "feedforward"
    t, X, R = ca.SX.sym("t"), ca.SX.sym("X", 2 * na), ca.SX.sym("R")
    E = ca.SX.sym("E_a", 4 if feedforward else 2)      # centre c(t) (and c'(t) for the feedforward controller)
    pos = ca.reshape(X, 2, na).T  # na x 2, row i = agent i
    centre = ps["amplitude"] * ca.vertcat(ca.sin(ps["omega_1"] * t), ca.sin(ps["omega_2"] * t))
    env = ca.vertcat(centre, ca.jacobian(centre, t)) if feedforward else centre
    ref = ca.repmat(E[:2].T, na, 1) + R * direction
    u = ps["k_p"] * (ref - pos) + (ca.repmat(E[2:].T, na, 1) if feedforward else 0)
    dX = ca.reshape(u.T, 2 * na, 1)
    Ya = swarm_outputs(pos, survivors, sigma, cfg.assembly)   # [detect_1..n_s, cohesion]
    agent_names = [f"X{i + 1}_{ax}" for i in range(na) for ax in ("x", "y")]
    dynamics = SystemDynamics.define(
        X, R, dX, Ya, E_a=E, env=env, t=t, params=ps, state_names=agent_names,
        output_names=[f"Ya1_{j + 1}" for j in range(ns)] + ["Ya2"])

    # --- system status interface (sampler 1) -----------------------------------
    y, S = ca.SX.sym("y", ns + 1), ca.SX.sym("S", ns + 1)
    status_protocol = custom_protocol(
        "likelihood_product", y, S, ca.SX.zeros(ns + 1), ca.vertcat(S[:ns] * y[:ns], y[ns]),
        error=cfg.error_reading)
    Ys = ca.vertcat(ps["found_offset"] - ca.sum1(S[:ns]) / ns, S[ns])
    status = StatusInterface.define(status_protocol, S, Ys, params=ps,
                                    names=[f"S1_{j + 1}" for j in range(ns)] + ["S2"], output_names=["Ys1", "Ys2"])

    # --- performance, trust and intervention -------------------------------------
    P, T, Ys_in = ca.SX.sym("P"), ca.SX.sym("T"), ca.SX.sym("Ys", 2)
    perf = PerformanceEstimation.define(
        P, Ys_in, ps["weight_found"] * Ys_in[0] + ps["weight_cohesion"] * Ys_in[1] - ps["performance_rate"] * P,
        params=ps, names=["P"])
    P_in = ca.SX.sym("P_in")
    trust = CommanderTrust.define(T, P_in, Ys_in, ps["trust_rate"] * (P_in - T), ps["intervention_gain"] * T,
                                  params=ps, kappa_names=KAPPA_NAMES, names=["T"], output_names=["Yc"])
    commander = CommanderInterface(zoh(1), names=("R",))

    # --- trigger rules --------------------------------------------------------------
    plant_rule = TriggerRule(
        V=lambda s: ca.sumsqr(s.Ya[:ns]) + s.params["v_error_weight"] * ca.sumsqr(s.e_m[:ns]),
        W=lambda e: ps["w_error_weight"] * ca.sumsqr(e[:ns]), tau="tau_p", name="plant")
    commander_rule = TriggerRule(
        V=lambda s: (s.Yc[0] - s.params["commander_target"]) ** 2 + s.params["v_error_weight"] * s.e_u[0] ** 2,
        W=lambda e: ps["w_error_weight"] * e[0] ** 2, tau="tau_c", name="commander")

    if cfg.trigger == "periodic":   # V = W = 0: D_i = {eta_i >= tau_i}, a sample every tau_i
        plant_rule = TriggerRule(lambda s: ca.SX(0), lambda e: ca.SX(0), tau="tau_p", name="plant")
        commander_rule = TriggerRule(lambda s: ca.SX(0), lambda e: ca.SX(0), tau="tau_c", name="commander")

    if triggers is not None:
        plant_rule, commander_rule = triggers(ps)

    def residual(s):
        agents = ca.reshape(s.X, 2, na).T
        refs = ca.repmat(s.E_a[:2].T, na, 1) + s.R * direction
        return ca.norm_2(ca.sum1(agents - refs).T / na)

    def centroid(axis):
        return lambda s: ca.sum1(ca.reshape(s.X, 2, na).T[:, axis]) / na

    return assemble(
        "search_and_rescue", commander=commander, dynamics=dynamics, status=status, performance=perf,
        trust=trust, plant_trigger=plant_rule, commander_trigger=commander_rule, params=ps,
        outputs={"residual": residual, "centroid_x": centroid(0), "centroid_y": centroid(1)})


def mission_initial_state(loop: ClosedLoop, mission: str | Mission, params=None) -> np.ndarray:
    """Initial state of a Table I mission: ``S1 = 1``, both samplers just sampled.

    Parameters
    ----------
    loop : ClosedLoop
        A loop built by :func:`search_and_rescue`.
    mission : {"A", "B", "C"} or Mission
        The mission.
    params : mapping or array, optional
        Parameter overrides (the initial radius is ``R0 = g T0``).
    """
    from .._errors import ParameterError

    if isinstance(mission, str):
        if mission.upper() not in MISSIONS:
            raise ParameterError(f"unknown mission {mission!r}; choose one of {', '.join(MISSIONS)}")
        mission = MISSIONS[mission.upper()]
    n_x = loop.slices["X"].stop - loop.slices["X"].start
    X0 = np.full(n_x, mission.X0)
    ns = loop.slices["S"].stop - loop.slices["S"].start - 1
    p = loop._p(params)
    Ya0 = np.asarray(loop.dynamics.h_a(X0, p)).ravel()
    S0 = np.concatenate([np.ones(ns), Ya0[ns:]])
    return loop.initial_state(X0, mission.P0, mission.T0, S0=S0, params=p)
