"""The paper's numerical example (§IV) run end to end: missions, equilibrium, reading variants.

:func:`run_paper_missions` simulates the three missions of Table I for each
``tau = tau_p = tau_c`` (paper Figs. 2–4, 6, 7), the extra ``k_p = 40`` run
of ``M^A_1`` (Fig. 5), and the two alternative readings of the paper's
formulas that the report compares with the default ones.  The result is a
frozen :class:`PaperRuns`; :func:`~hai_analysis.reporting.paper_report`
turns it into numbers and :func:`~hai_analysis.reporting.make_figures`
into the paper's figures.

:func:`commander_equilibrium` names the point ``(P*, T*)`` of the
commander block's attractor ``A_c``, which the paper draws in its figures
but never defines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Iterable, Mapping

import numpy as np
from scipy.optimize import brentq

from .._errors import ParameterError
from ..library import HORIZON, TAUS, SearchRescueConfig, mission_initial_state, search_and_rescue
from ..loop import ClosedLoop
from ..simulate import HybridTrajectory, SimulationSettings, simulate

__all__ = ["PaperRuns", "ReadingRun", "RunKey", "commander_equilibrium", "run_paper_missions",
           "FIG5_RUN", "REFERENCE_TAU", "DEFAULT_KP", "READING_VARIANTS"]

#: A run is identified by ``(mission, tau, k_p)`` with ``tau = tau_p = tau_c``.
RunKey = tuple[str, float, float]

#: The controller gain of the paper's main runs (1/s).
DEFAULT_KP = 4.0
#: The ``tau`` of the paper's single-tau figures (Figs. 2, 5, 7): ``M_1``.
REFERENCE_TAU = 1.0
#: The extra run of Fig. 5: ``M^A_1`` with ``k_p = 40``.
FIG5_RUN: RunKey = ("A", REFERENCE_TAU, 40.0)

#: Alternative readings compared by the report: name -> (config overrides, mission, what it shows).
READING_VARIANTS: Mapping[str, tuple[Mapping[str, str], str, str]] = MappingProxyType({
    "typeset_reference": (
        MappingProxyType({"reference_reading": "typeset"}), "A",
        "reference 6 sin(t/2π), 6 sin(0.1t/2π) as typeset: residual band of M^A_1"),
    "state_error": (
        MappingProxyType({"error_reading": "state"}), "C",
        "status error e_m = S - Ya as typeset: sample counts of M^C_1"),
})

#: Search interval of the trust fixed point starts at [0, this] and doubles until it brackets a root.
_EQ_BRACKET_START = 1.0
#: Doublings allowed when bracketing the trust fixed point.
_EQ_BRACKET_DOUBLINGS = 20
#: Absolute tolerance of the fixed-point solve.
_EQ_XTOL = 1e-13
#: A block equation counts as satisfied at the equilibrium below this residual.
_EQ_CHECK_TOL = 1e-9


def _formation(radius: float, n_agents: int) -> np.ndarray:
    """Agent positions ``[x1, y1, x2, y2, ...]`` of the rigid ring of ``radius`` centred at 0."""
    theta = 2.0 * np.pi * np.arange(n_agents) / n_agents
    return np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1).ravel()


def _root_of_affine(fun, lo: float = 0.0, hi: float = 1.0) -> float:
    """Root of a function that is affine in its argument (two evaluations)."""
    f0, f1 = fun(lo), fun(hi)
    if f1 == f0:
        raise ParameterError("the performance or trust equation does not depend on its own state; "
                             "the commander block has no isolated equilibrium")
    return lo - f0 * (hi - lo) / (f1 - f0)


def commander_equilibrium(loop: ClosedLoop, params: Mapping[str, float] | None = None) -> tuple[float, float, float]:
    """The equilibrium ``(P*, T*, R*)`` of the commander block once every survivor is found.

    The paper draws ``P*`` and ``T*`` in its Figs. 3, 4 and 6 but never
    names them; this is our reading.  When every survivor is found
    (``S1 = 0``) and the formation has settled into the rigid ring of
    radius ``R*`` (the reference radius the commander holds), the sampled
    status is ``S = [0, ..., 0, cohesion(R*)]`` and the commander block
    ``P' = f_p(Ys, P)``, ``T' = f_c(P, T)``, ``Yc = h_c(Ys, T)`` is at rest
    when ``f_p = 0``, ``f_c = 0`` and ``R* = Yc``.  For the paper's blocks
    this is the scalar fixed point

        ``T* = P* = (w_f (a - 0) + w_c cohesion(g T*)) / r_P``,  ``R* = g T*``

    (``a = 1`` under the default found-fraction reading).  It is solved
    with :func:`scipy.optimize.brentq` on the loop's own compiled Functions
    ``h_a`` (cohesion of the ring), ``h_s``, ``f_p``, ``f_c`` and ``h_c``, so
    no formula of the model is written again here.  The point does not
    depend on the mission; each run's own end-of-horizon value
    ``P_end = w·Ys(S_end)/r_P`` (which differs when a survivor is missed)
    is given by the report.

    Parameters
    ----------
    loop : ClosedLoop
        A loop built by :func:`~hai_analysis.library.search_and_rescue`.
    params : mapping, optional
        Parameter overrides (the point depends on ``weight_*``,
        ``performance_rate``, ``intervention_gain``, ``sigma_*`` and
        ``found_offset``, not on ``tau`` or ``k_p``).

    Returns
    -------
    tuple of float
        ``(P*, T*, R*)``.

    Raises
    ------
    ParameterError
        If no fixed point is bracketed or the blocks have no isolated equilibrium.

    Examples
    --------
    >>> from hai_analysis.library import search_and_rescue
    >>> P, T, R = commander_equilibrium(search_and_rescue())
    >>> round(P, 3), round(T, 3), round(R, 3)  # doctest: +SKIP
    """
    p = loop.param_values(params)
    n_x = loop.slices["X"].stop - loop.slices["X"].start
    n_s = loop.slices["S"].stop - loop.slices["S"].start
    dyn, st, pe, tr = loop.dynamics, loop.status, loop.performance, loop.trust
    n_ec = tr.f_c.size1_in(1)
    no_env = np.zeros(n_ec)

    def blocks(T: float) -> tuple[np.ndarray, float, float]:
        Ys_guess = np.asarray(st.h_s(np.zeros(n_s), p)).ravel()
        R = float(tr.h_c(Ys_guess, T, p))  # h_c reads T only for the paper's blocks
        Ya = np.asarray(dyn.h_a(_formation(R, n_x // 2), p)).ravel()
        S = np.concatenate([np.zeros(n_s - 1), Ya[n_s - 1:]])
        Ys = np.asarray(st.h_s(S, p)).ravel()
        P = _root_of_affine(lambda P_: float(pe.f_p(Ys, P_, p)))
        T_new = _root_of_affine(lambda T_: float(tr.f_c(P, no_env, T_, p)))
        return Ys, P, T_new

    def gap(T: float) -> float:
        return blocks(T)[2] - T

    lo, hi = 0.0, _EQ_BRACKET_START
    g_lo = gap(lo)
    for _ in range(_EQ_BRACKET_DOUBLINGS):
        if np.sign(gap(hi)) != np.sign(g_lo) or gap(hi) == 0.0:
            break
        lo, g_lo, hi = hi, gap(hi), 2.0 * hi
    else:
        raise ParameterError(f"no commander equilibrium found in T ∈ [0, {hi:g}]; check the trust and "
                             "performance parameters (performance_rate > 0, trust_rate > 0)")
    T_star = float(brentq(gap, lo, hi, xtol=_EQ_XTOL))
    Ys, P_star, _ = blocks(T_star)
    R_star = float(tr.h_c(Ys, T_star, p))
    check = max(abs(float(pe.f_p(Ys, P_star, p))), abs(float(tr.f_c(P_star, no_env, T_star, p))))
    if check > _EQ_CHECK_TOL:
        raise ParameterError(f"the commander equilibrium solve left a residual {check:.2e}")
    return float(P_star), T_star, R_star


@dataclass(frozen=True)
class ReadingRun:
    """One run of the example under an alternative reading of the paper's formulas.

    Attributes
    ----------
    name : str
        Key in :data:`READING_VARIANTS`.
    description : str
        What the run is compared for.
    config : SearchRescueConfig
        The configuration with the alternative reading.
    key : tuple
        ``(mission, tau, k_p)``.
    equilibrium : tuple of float
        ``(P*, T*, R*)`` of this configuration.
    trajectory : HybridTrajectory
        The simulated arc.
    """

    name: str
    description: str
    config: SearchRescueConfig
    key: RunKey
    equilibrium: tuple[float, float, float]
    trajectory: HybridTrajectory


@dataclass(frozen=True)
class PaperRuns:
    """Trajectories of the paper's numerical example, keyed by ``(mission, tau, k_p)``.

    Attributes
    ----------
    config : SearchRescueConfig
        Configuration of the default-reading runs.
    loop : ClosedLoop
        The loop they were simulated on.
    equilibrium : tuple of float
        ``(P*, T*, R*)`` from :func:`commander_equilibrium`.
    horizon : float
        Simulated time span ``[0, horizon]`` (s).
    trajectories : mapping
        ``(mission, tau, k_p) -> HybridTrajectory``.
    readings : mapping
        ``name -> ReadingRun`` for the alternative readings (may be empty).
    settings : SimulationSettings
        Numerical settings used.
    """

    config: SearchRescueConfig
    loop: ClosedLoop
    equilibrium: tuple[float, float, float]
    horizon: float
    trajectories: Mapping[RunKey, HybridTrajectory]
    readings: Mapping[str, ReadingRun] = field(default_factory=lambda: MappingProxyType({}))
    settings: SimulationSettings = field(default_factory=SimulationSettings)

    def __post_init__(self) -> None:
        object.__setattr__(self, "trajectories", MappingProxyType(dict(self.trajectories)))
        object.__setattr__(self, "readings", MappingProxyType(dict(self.readings)))

    def __getitem__(self, key: RunKey) -> HybridTrajectory:
        mission, tau, k_p = key
        norm = (str(mission).upper(), float(tau), float(k_p))
        if norm not in self.trajectories:
            known = ", ".join(f"{m}/{t:g}/{k:g}" for m, t, k in self.trajectories)
            raise ParameterError(f"no run {norm}; simulated (mission/tau/k_p): {known}")
        return self.trajectories[norm]

    def __contains__(self, key: object) -> bool:
        try:
            self[key]  # type: ignore[index]
        except (ParameterError, TypeError, ValueError):
            return False
        return True

    @property
    def keys(self) -> tuple[RunKey, ...]:
        """The simulated ``(mission, tau, k_p)`` keys, in simulation order."""
        return tuple(self.trajectories)


def _simulate_mission(loop: ClosedLoop, mission: str, tau: float, k_p: float, horizon: float,
                      settings: SimulationSettings) -> HybridTrajectory:
    params = {"tau_p": tau, "tau_c": tau, "k_p": k_p}
    z0 = mission_initial_state(loop, mission, params=params)
    return simulate(loop.hybrid, z0, (0.0, horizon), params=params, settings=settings, throw=True)


def run_paper_missions(
    config: SearchRescueConfig | None = None,
    *,
    missions: Iterable[str] = "ABC",
    taus: Iterable[float] = TAUS,
    kp_values: Iterable[float] = (DEFAULT_KP,),
    extra: Iterable[RunKey] = (FIG5_RUN,),
    readings: Iterable[str] | None = tuple(READING_VARIANTS),
    horizon: float = HORIZON,
    settings: SimulationSettings | None = None,
) -> PaperRuns:
    """Simulate the paper's missions (Table I) and the reading variants.

    Parameters
    ----------
    config : SearchRescueConfig, optional
        Model configuration; the documented defaults when omitted.
    missions : iterable of {"A", "B", "C"}
        Missions of Table I.
    taus : iterable of float
        Values of ``tau = tau_p = tau_c`` (s); default the paper's ``(0.1, 1, 20)``.
    kp_values : iterable of float
        Controller gains simulated for every mission and ``tau``.
    extra : iterable of (mission, tau, k_p)
        Further single runs; default the ``k_p = 40`` run of ``M^A_1`` (Fig. 5).
    readings : iterable of str, optional
        Names from :data:`READING_VARIANTS` to simulate too (``tau = 1``,
        ``k_p`` the first of ``kp_values``); ``None`` or ``()`` for none.
    horizon : float
        Time span ``[0, horizon]`` (s), default 40.
    settings : SimulationSettings, optional
        Numerical settings of the simulator.

    Returns
    -------
    PaperRuns

    Raises
    ------
    ParameterError
        For an unknown mission or reading.
    SimulationError
        If a run does not reach the end of the horizon.

    Examples
    --------
    >>> runs = run_paper_missions(missions="A", taus=(1.0,), readings=())  # doctest: +SKIP
    >>> runs["A", 1, 4].state("P")[-1]                                       # doctest: +SKIP
    """
    cfg = config or SearchRescueConfig()
    settings = settings or SimulationSettings()
    loop = search_and_rescue(cfg)
    kps = tuple(float(k) for k in kp_values)
    keys: list[RunKey] = [(str(m).upper(), float(t), k) for m in missions for t in taus for k in kps]
    keys += [(str(m).upper(), float(t), float(k)) for m, t, k in extra]
    trajectories: dict[RunKey, HybridTrajectory] = {}
    for key in dict.fromkeys(keys):
        trajectories[key] = _simulate_mission(loop, *key, horizon, settings)
    variants: dict[str, ReadingRun] = {}
    for name in readings or ():
        if name not in READING_VARIANTS:
            raise ParameterError(f"unknown reading variant {name!r}; known: {', '.join(READING_VARIANTS)}")
        overrides, mission, description = READING_VARIANTS[name]
        vcfg = cfg.with_overrides(**overrides)
        vloop = search_and_rescue(vcfg)
        key = (mission, REFERENCE_TAU, kps[0] if kps else DEFAULT_KP)
        variants[name] = ReadingRun(name, description, vcfg, key, commander_equilibrium(vloop),
                                    _simulate_mission(vloop, *key, horizon, settings))
    return PaperRuns(cfg, loop, commander_equilibrium(loop), float(horizon), trajectories, variants, settings)
