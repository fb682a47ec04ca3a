"""Parameters of the paper's search-and-rescue example (paper §IV).

Every constant of the example is named here, once, with its meaning; the
model in :mod:`._search_rescue` never writes a number inline.

Two places where the paper's formulas and its reported numbers disagree
(docs/paper_example.md), each selectable:

``reference_reading``
    The paper typesets the Lissajous reference as ``6 sin(t / 2π)``,
    ``6 sin(0.1 t / 2π)``.  With that reading the steady residual of the
    proportional controller is ``6 ω / sqrt(k_p² + ω²) ≈ 0.24`` for
    ``k_p = 4``, far from the reported band ``0 .. 1.47``.  Reading
    ``t / 2π`` as a frequency in hertz, i.e. ``6 sin(2π · t/2π) = 6 sin(t)``
    and ``6 sin(0.1 t)``, gives ``6 / sqrt(17) = 1.455`` in ``x`` and
    ``0.6 / sqrt(16.01) = 0.150`` in ``y``: a band ``0 .. 1.46``, and at
    ``k_p = 40`` an amplitude ``6 / sqrt(1601) = 0.150``, the reported factor
    of 10.  **Default: ``"frequency"``** (``ω1 = 1``, ``ω2 = 0.1`` rad/s);
    ``"typeset"`` gives ``ω1 = 1/2π``, ``ω2 = 0.1/2π``.
``status_reading``
    ``Ys_1 = -(1/n_s) Σ S1`` as typeset, or the proportion of found
    survivors ``1 - mean(S1)`` as the text says.  Only the latter keeps
    ``Yc = 1.5 T`` in the stated range ``[0, 1.5]`` and near the trigger's
    target 1.41.  **Default: ``"found_fraction"``**; ``"typeset"`` available.
``error_reading``
    How the status interface error ``e_m`` is formed for the jump map
    ``S1+ = S1 ⊙ Ya_1`` (see :mod:`hai_analysis.blocks._interfaces`):
    ``"held"`` (default; held sample minus current output, reset to zero
    by a sample) or ``"state"`` (the paper's literal ``S - Ya``).

Survivor positions are not listed in the paper.  They are drawn with
``numpy.random.default_rng(survivor_seed)``: survivor ``j`` sits at the
formation centre ``c(t_j)`` at a uniformly drawn time ``t_j`` in
``[0, survivor_window * horizon]``, displaced by ``survivor_spread`` times a uniform radius in
a uniform direction, so the search path meets most of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .._errors import ParameterError
from .._input import MAX_HORIZON
from ._swarm_terms import ASSEMBLIES

__all__ = ["SearchRescueConfig", "MISSIONS", "Mission", "TAUS", "KP_VALUES", "HORIZON", "CONVERGENCE_TOL",
           "RESIDUAL_TRANSIENT_END"]

#: The paper's minimum inter-sample times (s), ``tau = tau_p = tau_c``.
TAUS = (0.1, 1.0, 20.0)
#: Controller gains compared in the paper's Fig. 5.
KP_VALUES = (4.0, 40.0)
#: Simulation horizon of the paper's figures (s).
HORIZON = 40.0
#: ``q_c`` has converged when ``|P - P*|`` and ``|T - T*|`` at the end are below this.
CONVERGENCE_TOL = 0.01
#: End of the residual's initial transient (paper §IV-B: "from 0 to 0.4 s it converges") (s).
RESIDUAL_TRANSIENT_END = 0.4

TWO_PI = 2.0 * np.pi
#: Allowed sizes ``[lo, hi]``: the graph has n_agents^2 cohesion terms; building it pair by pair takes about
#: 7 s at 200 agents (20 s at 300), in matrix form (``assembly``, the default above 64 agents) 0.5 s at 200
#: (1.5 s at 300, 8.5 s at 1000), and about 3.5 s at 1000 survivors (measured).
SIZE_RANGES = {"n_agents": (2, 1000), "n_survivors": (1, 1000)}
#: Most agents for ``assembly="pairwise"`` (the pair-by-pair graph grows as n_a^2 Python steps).
PAIRWISE_LIMIT = 200
#: Allowed ranges of the settings that place the survivors (km, fraction of the horizon, s).
FLOAT_RANGES = {"survivor_spread": (0.0, 1e3), "survivor_window": (0.0, 1.0), "horizon": (0.0, MAX_HORIZON)}


@dataclass(frozen=True)
class Mission:
    """Initial conditions of one mission of the paper's Table I."""

    name: str
    P0: float
    T0: float
    X0: float  # every agent coordinate starts here


#: Table I of the paper.
MISSIONS = {
    "A": Mission("A", 0.01, 0.01, 3.0),
    "B": Mission("B", 0.50, 0.50, 0.0),
    "C": Mission("C", 0.99, 0.99, -7.0),
}


@dataclass(frozen=True)
class SearchRescueConfig:
    """Structural settings and parameter values of the example.

    Scalar values become named CasADi parameters of the model (changeable
    per run, e.g. ``--set k_p=40``); ``n_agents``, ``n_survivors``, the
    survivor layout and the readings change the graph.

    Attributes
    ----------
    n_agents, n_survivors : int
        Swarm size ``n_a`` and number of survivors ``n_s`` (paper: 10, 10;
        allowed ranges :data:`SIZE_RANGES`: 2..1000 and 1..1000; ``assembly="pairwise"`` at most 200 agents).
    reference_reading, status_reading, error_reading : str
        See the module docstring.
    controller : {"proportional", "feedforward"}
        The paper's ``X_i' = k_p (Xref_i - X_i)``, or the variant with a
        model of the reference, ``X_i' = k_p (Xref_i - X_i) + c'(t)``, whose
        tracking error itself converges (the paper's suggested fix of the
        residual oscillation).
    trigger : {"paper", "periodic"}
        The paper's trigger functions ``V_i <= W_i``, or ``V_i = W_i = 0`` so that
        each sampler samples exactly every ``tau_i`` (periodic sampling, one of
        the behaviours a certificate with ``tau_i <= tau_i*`` covers).
    survivor_seed : int
        Seed of the survivor layout.
    survivor_spread : float
        Largest distance of a survivor from the path centre (km).
    survivor_window : float
        Survivors lie on the part of the path travelled in
        ``[0, survivor_window * horizon]``.
    horizon : float
        Horizon used to place survivors along the path (s).
    k_p : float
        Proportional gain of the agents' controller (1/s).
    amplitude : float
        Lissajous amplitude of the formation centre (km).
    sigma_slope, sigma_range : float
        Smooth indicator ``σ(d) = 0.5 (1 - tanh(sigma_slope (d - sigma_range)))``.
    weight_found, weight_cohesion : float
        Performance weights ``[0.9, 0.1]``.
    performance_rate : float
        Rate of the ``-P`` term of ``P'``.
    trust_rate : float
        ``T' = trust_rate (P - T)``.
    intervention_gain : float
        ``Yc = intervention_gain T``.
    commander_target : float
        Centre of ``V_c = (Yc - commander_target)^2 + ...`` (1.41).
    v_error_weight, w_error_weight : float
        Error weights in ``V`` (0.01) and ``W`` (10.01) of both samplers.
    tau_p, tau_c : float
        Minimum inter-sample times (s).
    survivors : tuple of (float, float), optional
        Survivor positions (km); drawn from the seed when omitted.
    assembly : {"auto", "pairwise", "vectorised"}
        How the graph of the detection and cohesion outputs is built
        (:mod:`hai_analysis.library._swarm_terms`): agent by agent and pair
        by pair in Python (the original graph), or in matrix form (same
        values up to rounding, a different fingerprint, much faster to build
        for large swarms).  ``"auto"`` (default): pairwise up to
        :data:`~hai_analysis.library._swarm_terms.PAIRWISE_MAX_AGENTS` agents,
        so that the paper-sized model and its stored certificates keep their
        fingerprints, vectorised above.
    """

    n_agents: int = 10
    n_survivors: int = 10
    reference_reading: Literal["frequency", "typeset"] = "frequency"
    status_reading: Literal["found_fraction", "typeset"] = "found_fraction"
    error_reading: Literal["held", "state"] = "held"
    controller: Literal["proportional", "feedforward"] = "proportional"
    trigger: Literal["paper", "periodic"] = "paper"
    survivor_seed: int = 1
    survivor_spread: float = 0.5
    survivor_window: float = 0.6
    horizon: float = HORIZON
    k_p: float = 4.0
    amplitude: float = 6.0
    sigma_slope: float = 3.0
    sigma_range: float = 1.0
    weight_found: float = 0.9
    weight_cohesion: float = 0.1
    performance_rate: float = 1.0
    trust_rate: float = 0.5
    intervention_gain: float = 1.5
    commander_target: float = 1.41
    v_error_weight: float = 0.01
    w_error_weight: float = 10.01
    tau_p: float = 1.0
    tau_c: float = 1.0
    survivors: tuple[tuple[float, float], ...] | None = field(default=None)
    assembly: Literal["auto", "pairwise", "vectorised"] = "auto"

    def __post_init__(self) -> None:
        for name, allowed in (("reference_reading", ("frequency", "typeset")),
                              ("status_reading", ("found_fraction", "typeset")),
                              ("error_reading", ("held", "state")),
                              ("controller", ("proportional", "feedforward")),
                              ("trigger", ("paper", "periodic")),
                              ("assembly", ASSEMBLIES)):
            if getattr(self, name) not in allowed:
                raise ParameterError(f"{name} must be one of {allowed}; got {getattr(self, name)!r}")
        for name, (lo, hi) in SIZE_RANGES.items():
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or not lo <= v <= hi:
                raise ParameterError(f"{name} must be an integer in [{lo}, {hi}]; got {v!r}. Fix: --set {name}=<an "
                                     f"integer in that range> (the upper limit bounds the model's size)")
        if self.assembly == "pairwise" and self.n_agents > PAIRWISE_LIMIT:
            raise ParameterError(f"assembly='pairwise' builds the swarm terms pair by pair and is limited to "
                                 f"{PAIRWISE_LIMIT} agents; got n_agents={self.n_agents}. Fix: assembly='auto' "
                                 "(matrix form above 64 agents)")
        if isinstance(self.survivor_seed, bool) or int(self.survivor_seed) != self.survivor_seed \
                or self.survivor_seed < 0:
            raise ParameterError(f"survivor_seed must be a non-negative integer; got {self.survivor_seed!r}. "
                                 "Fix: --set survivor_seed=1 (any integer >= 0)")
        for name, (lo, hi) in FLOAT_RANGES.items():
            v = getattr(self, name)
            if not lo <= v <= hi:       # also refuses NaN
                raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}]; got {v!r}. Fix: --set {name}=<a value in "
                                     "that range>")
        if self.survivors is None:
            object.__setattr__(self, "survivors", self._draw_survivors())
        elif len(self.survivors) != self.n_survivors:
            raise ParameterError(f"{len(self.survivors)} survivor positions given for n_survivors={self.n_survivors}")

    @property
    def frequencies(self) -> tuple[float, float]:
        """Angular frequencies ``(ω1, ω2)`` of the reference (rad/s) under the chosen reading."""
        base = (1.0, 0.1)
        return base if self.reference_reading == "frequency" else (base[0] / TWO_PI, base[1] / TWO_PI)

    @property
    def found_offset(self) -> float:
        """``a`` in ``Ys_1 = a - mean(S1)``: 1 for the found-fraction reading, 0 as typeset."""
        return 1.0 if self.status_reading == "found_fraction" else 0.0

    def centre(self, t) -> np.ndarray:
        """Formation centre ``c(t) = amplitude [sin(ω1 t), sin(ω2 t)]`` (rows for array ``t``)."""
        w1, w2 = self.frequencies
        t = np.asarray(t, dtype=float)
        return self.amplitude * np.stack([np.sin(w1 * t), np.sin(w2 * t)], axis=-1)

    def _draw_survivors(self) -> tuple[tuple[float, float], ...]:
        rng = np.random.default_rng(self.survivor_seed)
        times = np.sort(rng.uniform(0.0, self.survivor_window * self.horizon, self.n_survivors))
        radius = self.survivor_spread * rng.uniform(0.0, 1.0, self.n_survivors)
        angle = rng.uniform(0.0, TWO_PI, self.n_survivors)
        pos = self.centre(times) + np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)
        return tuple((float(a), float(b)) for a, b in pos)

    def with_overrides(self, **overrides) -> "SearchRescueConfig":
        """A copy with fields replaced (unknown names raise :class:`ParameterError`)."""
        unknown = set(overrides) - set(self.__dataclass_fields__)
        if unknown:
            raise ParameterError(f"unknown setting(s) {sorted(unknown)}; known: {', '.join(self.__dataclass_fields__)}")
        if {"survivor_seed", "n_survivors", "survivor_spread", "survivor_window", "horizon"} & set(overrides):
            overrides.setdefault("survivors", None)
        return replace(self, **overrides)
