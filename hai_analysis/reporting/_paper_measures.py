"""Measurements of the paper's example: residual bands, convergence of ``q_c``, sampling facts.

The pieces :func:`~hai_analysis.reporting.paper_report` assembles; every
verdict is taken against a named tolerance defined here.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..library import CONVERGENCE_TOL  # noqa: F401 - re-exported
from ._paper_runs import PaperRuns, RunKey

__all__ = ["MissionResult", "ResidualBand", "PAPER_NUMBERS", "CONVERGENCE_TOL", "SETTLE_WINDOW",
           "SETTLE_RATE_TOL", "DETECTION_THRESHOLD", "RESIDUAL_TRANSIENT_END", "FIG5_WINDOW_END",
           "STEADY_START", "SIMULTANEITY_TOL"]

#: What the paper reports (§IV-B), for the side-by-side table.
PAPER_NUMBERS: Mapping[str, Any] = MappingProxyType({
    "residual_decay_until_s": 0.4,
    "residual_band_kp4": (0.0, 1.47),
    "shrink_factor_kp40": 10.0,
    "converging_taus": (0.1, 1.0),
    "non_converging_taus": (20.0,),
    "commander_fewer_than_periodic": True,
    "commander_not_always_with_plant": True,
    "plant_retriggers_after_s": 5.0,
})

#: Width of the final window in which ``q_c`` must be settled (s).
SETTLE_WINDOW = 5.0
#: ``q_c`` is settled when ``|dP/dt|`` and ``|dT/dt|`` stay below this over the final window (1/s),
#: and the run's own equilibrium ``P_end_own`` is within :data:`CONVERGENCE_TOL` of ``P*`` (so the
#: remaining drift cannot carry ``P`` out of the tolerance).
SETTLE_RATE_TOL = 5e-3
#: A survivor counts as found when its not-found likelihood ``S1_j`` is below this.
DETECTION_THRESHOLD = 0.5
#: End of the initial transient of the residual (paper: "from 0 to 0.4 s it converges").
RESIDUAL_TRANSIENT_END = PAPER_NUMBERS["residual_decay_until_s"]
#: End of the window of the paper's Fig. 5 (s).
FIG5_WINDOW_END = 10.0
#: Start of the steady window in which the residual bands of the two gains are compared (s).
STEADY_START = 2.0
#: Two samples of different samplers closer than this count as simultaneous (s).
SIMULTANEITY_TOL = 1e-6



@dataclass(frozen=True)
class ResidualBand:
    """Range of the tracking residual ``Δ(t)`` of one run over named windows.

    Attributes
    ----------
    k_p : float
        Controller gain.
    fig5 : tuple of float
        ``(min, max)`` over ``[0.4, 10]`` s.
    horizon : tuple of float
        ``(min, max)`` over ``[0.4, horizon]`` s.
    steady : tuple of float
        ``(min, max)`` over ``[2, horizon]`` s.
    analytic_amplitude : tuple of float
        Steady forced-response amplitudes ``A ω_i / sqrt(k_p² + ω_i²)`` in x and y.
    analytic_max : float
        Their Euclidean combination, the largest steady residual.
    """

    k_p: float
    fig5: tuple[float, float]
    horizon: tuple[float, float]
    steady: tuple[float, float]
    analytic_amplitude: tuple[float, float]
    analytic_max: float


@dataclass(frozen=True)
class MissionResult:
    """Convergence of ``q_c`` and sampling in one run ``(mission, tau, k_p)``.

    Attributes
    ----------
    mission, tau, k_p
        The run.
    P_end, T_end : float
        Final performance and trust.
    P_end_own : float
        The run's own end-of-horizon equilibrium ``w·Ys(S_end)/r_P``.
    distance_P, distance_T : float
        ``|P_end - P*|``, ``|T_end - T*|``.
    distance_to_A_c : float
        ``sqrt(dP² + dT² + e_u²)`` at the end (``η_c`` is always in ``[0, τ_c]``).
    settling_time : float
        First time after which ``|P - P*|`` and ``|T - T*|`` stay below
        :data:`CONVERGENCE_TOL` (``nan`` when they do not by the end).
    max_rate_final : float
        ``max |dP/dt|, |dT/dt|`` over the final window.
    converged : bool
        Both distances below :data:`CONVERGENCE_TOL`.
    settled : bool
        Rates below :data:`SETTLE_RATE_TOL` over the final window and
        ``|P_end_own - P*| < CONVERGENCE_TOL``.
    e_u_end, dead_band : float
        Final ``|e_u|`` and the commander trigger's dead band
        ``|Yc - target| / sqrt(w - v)``: no sample while ``|e_u|`` is below it.
    inside_dead_band : bool
        ``e_u_end < dead_band`` (``q_c`` ends near ``A_c``, not on it).
    survivors_found, n_survivors : int
        Survivors with ``S1_j < DETECTION_THRESHOLD`` at the end.
    plant_samples, commander_samples, periodic_samples : int
        Sample counts and those of a periodic sampler at ``min(tau_p, tau_c)``.
    """

    mission: str
    tau: float
    k_p: float
    P_end: float
    T_end: float
    P_end_own: float
    distance_P: float
    distance_T: float
    distance_to_A_c: float
    settling_time: float
    max_rate_final: float
    converged: bool
    settled: bool
    e_u_end: float
    dead_band: float
    inside_dead_band: bool
    survivors_found: int
    n_survivors: int
    plant_samples: int
    commander_samples: int
    periodic_samples: int


def _band(traj, t0: float, t1: float, name: str = "residual") -> tuple[float, float]:
    mask = (traj.t >= t0) & (traj.t <= t1)
    y = traj.output(name)[mask]
    return float(y.min()), float(y.max())


def _residual_band(runs: PaperRuns, key: RunKey) -> ResidualBand:
    traj = runs[key]
    pnames = traj.param_names
    p = dict(zip(pnames, traj.params))
    amp = tuple(float(p["amplitude"] * w / np.hypot(p["k_p"], w)) for w in (p["omega_1"], p["omega_2"]))
    return ResidualBand(
        k_p=float(key[2]),
        fig5=_band(traj, RESIDUAL_TRANSIENT_END, FIG5_WINDOW_END),
        horizon=_band(traj, RESIDUAL_TRANSIENT_END, runs.horizon),
        steady=_band(traj, STEADY_START, runs.horizon),
        analytic_amplitude=amp,
        analytic_max=float(np.hypot(*amp)),
    )


def _mission_result(runs: PaperRuns, key: RunKey, traj, equilibrium) -> MissionResult:
    loop = runs.loop
    P_star, T_star, _ = equilibrium
    p = np.asarray(traj.params)
    pv = dict(zip(traj.param_names, p))
    sl = loop.slices
    P, T = traj.state("P"), traj.state("T")
    window = traj.t >= traj.t[-1] - SETTLE_WINDOW
    flow = loop.functions["flow"]
    rates = np.array([np.asarray(flow(t, z, p)).ravel()[[sl["P"].start, sl["T"].start]]
                      for t, z in zip(traj.t[window], traj.x[window])])
    max_rate = float(np.abs(rates).max())
    Ys_end = np.array([traj.output("Ys1")[-1], traj.output("Ys2")[-1]])
    P_own = float(loop.performance.f_p(Ys_end, 0.0, p)) / pv["performance_rate"]
    dP, dT = abs(float(P[-1] - P_star)), abs(float(T[-1] - T_star))
    outside = np.flatnonzero(np.maximum(np.abs(P - P_star), np.abs(T - T_star)) >= CONVERGENCE_TOL)
    if outside.size == 0:
        settling = float(traj.t[0])
    elif outside[-1] == traj.t.size - 1:
        settling = float("nan")
    else:
        settling = float(traj.t[outside[-1] + 1])
    e_u = abs(float(traj.output("e_u_0")[-1]))
    dead_band = abs(float(traj.output("Yc")[-1]) - pv["commander_target"]) / np.sqrt(
        pv["w_error_weight"] - pv["v_error_weight"])
    S1 = traj.x[-1, sl["S"].start:sl["S"].stop - 1]
    tau_min = min(pv["tau_p"], pv["tau_c"])
    return MissionResult(
        mission=key[0], tau=float(key[1]), k_p=float(key[2]), P_end=float(P[-1]), T_end=float(T[-1]),
        P_end_own=P_own, distance_P=dP, distance_T=dT, distance_to_A_c=float(np.sqrt(dP**2 + dT**2 + e_u**2)),
        settling_time=settling,
        max_rate_final=max_rate, converged=bool(dP < CONVERGENCE_TOL and dT < CONVERGENCE_TOL),
        settled=bool(max_rate < SETTLE_RATE_TOL and abs(P_own - P_star) < CONVERGENCE_TOL), e_u_end=e_u, dead_band=float(dead_band),
        inside_dead_band=bool(e_u < dead_band), survivors_found=int((S1 < DETECTION_THRESHOLD).sum()),
        n_survivors=int(S1.size), plant_samples=traj.sample_count("plant"),
        commander_samples=traj.sample_count("commander"), periodic_samples=traj.periodic_sample_count(tau_min))


def _triggering(traj) -> dict[str, Any]:
    plant, cmd = traj.sample_times("plant"), traj.sample_times("commander")
    alone = [float(t) for t in cmd if plant.size == 0 or np.min(np.abs(plant - t)) > SIMULTANEITY_TOL]
    pv = dict(zip(traj.param_names, traj.params))
    after = PAPER_NUMBERS["plant_retriggers_after_s"]
    return {"commander_samples": int(cmd.size), "plant_samples": int(plant.size),
            "periodic_samples": traj.periodic_sample_count(min(pv["tau_p"], pv["tau_c"])),
            "commander_only_samples": len(alone), "commander_only_times": alone,
            "after_s": after, "plant_samples_after": int((plant > after).sum()),
            "commander_fewer_than_periodic": bool(cmd.size < traj.periodic_sample_count(min(pv["tau_p"], pv["tau_c"])))}


def _readings(runs: PaperRuns) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, rr in runs.readings.items():
        traj = rr.trajectory
        entry: dict[str, Any] = {"description": rr.description, "mission": rr.key[0], "tau": rr.key[1],
                                 "k_p": rr.key[2], "equilibrium": rr.equilibrium,
                                 "plant_samples": traj.sample_count("plant"),
                                 "commander_samples": traj.sample_count("commander")}
        band = _band(traj, RESIDUAL_TRANSIENT_END, runs.horizon)
        steady = _band(traj, STEADY_START, runs.horizon)
        entry["residual_band"], entry["residual_band_steady"] = band, steady
        default_key = rr.key if rr.key in runs else None
        if name == "typeset_reference":
            entry["summary"] = (f"M^A_1 residual over [{RESIDUAL_TRANSIENT_END:g}, {runs.horizon:g}] s "
                                f"{band[0]:.3f}..{band[1]:.3f} (max at the end of the transient), "
                                f"steady [{STEADY_START:g}, {runs.horizon:g}] s {steady[0]:.3f}..{steady[1]:.3f}; "
                                f"paper 0..{PAPER_NUMBERS['residual_band_kp4'][1]:g}: does not match")
        else:
            ref = runs[default_key] if default_key else None
            ref_txt = (f" (default 'held': {ref.sample_count('plant')}/{ref.sample_count('commander')})"
                       if ref is not None else "")
            entry["summary"] = (f"M^{rr.key[0]}_{rr.key[1]:g} samples plant/commander "
                                f"{entry['plant_samples']}/{entry['commander_samples']}{ref_txt}")
        out[name] = entry
    return out


