"""Numbers of the paper's numerical example (§IV-B), side by side with the paper's.

:func:`paper_report` reads a :class:`~hai_analysis.reporting.PaperRuns`
and measures what the paper reports: the tracking residual band and its
shrink with ``k_p`` (Fig. 5), the convergence of ``q_c`` to ``A_c``
(Figs. 3, 4, 6), and the sampling counts (Fig. 7).  Every verdict is
measured against a named tolerance; nothing is claimed that the arcs do
not show.

What ``A_p`` means here: with a moving reference and a proportional
controller the agents never reach the reference.  The residual settles
onto the *forced response* of ``e' = -k_p e - c'(t)``, of amplitude
``A ω / sqrt(k_p² + ω²)`` per axis; that band is what is measured, not
convergence to the reference.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from .._atomic import atomic_write
from ._paper_measures import (
    CONVERGENCE_TOL,
    DETECTION_THRESHOLD,
    PAPER_NUMBERS,
    RESIDUAL_TRANSIENT_END,
    SETTLE_RATE_TOL,
    SETTLE_WINDOW,
    SIMULTANEITY_TOL,
    STEADY_START,
    MissionResult,
    ResidualBand,
    _mission_result,
    _readings,
    _residual_band,
    _triggering,
)
from ._paper_runs import DEFAULT_KP, FIG5_RUN, REFERENCE_TAU, PaperRuns

__all__ = ["PaperReport", "paper_report", "JSON_INDENT"]

#: Indentation of the JSON written by :meth:`PaperReport.save_json`.
JSON_INDENT = 2


@dataclass(frozen=True)
class PaperReport:
    """What the example reproduces of the paper's §IV-B (build with :func:`paper_report`).

    Attributes
    ----------
    equilibrium : tuple of float
        ``(P*, T*, R*)`` (our naming of the paper's unnamed point).
    residual : tuple of ResidualBand
        One per gain of ``M^A_1`` (Fig. 5).
    shrink_factor, analytic_shrink_factor : float
        Ratio of the steady-band maxima for ``k_p = 4`` and ``40``; the analytic ratio.
    missions : tuple of MissionResult
        Every default-reading run.
    triggering : mapping
        Fig. 7 facts of ``M^C_1``.
    readings : mapping
        Results of the alternative readings.
    tolerances : mapping
        The named tolerances used for the verdicts.
    paper : mapping
        :data:`PAPER_NUMBERS`.
    """

    equilibrium: tuple[float, float, float]
    residual: tuple[ResidualBand, ...]
    shrink_factor: float
    analytic_shrink_factor: float
    missions: tuple[MissionResult, ...]
    triggering: Mapping[str, Any]
    readings: Mapping[str, Any]
    tolerances: Mapping[str, float]
    paper: Mapping[str, Any]

    def mission(self, mission: str, tau: float, k_p: float = 4.0) -> MissionResult:
        """The :class:`MissionResult` of one run."""
        for m in self.missions:
            if (m.mission, m.tau, m.k_p) == (mission.upper(), float(tau), float(k_p)):
                return m
        raise KeyError(f"no run ({mission}, {tau}, {k_p}) in the report")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (plain floats, ints, bools, lists; ``nan`` becomes ``None``)."""
        out = {f: getattr(self, f) for f in self.__dataclass_fields__}
        out["residual"] = [asdict(r) for r in self.residual]
        out["missions"] = [asdict(m) for m in self.missions]
        return _plain(out)

    def save_json(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dict` as strict JSON to ``path``, atomically.

        Examples
        --------
        >>> report.save_json("out/paper/report.json")  # doctest: +SKIP
        """
        data = self.to_dict()
        return atomic_write(path, lambda fh: json.dump(data, fh, indent=JSON_INDENT, allow_nan=False), binary=False)

    def __str__(self) -> str:
        P, T, R = self.equilibrium
        lines = [f"A_c (our reading): P* = T* = {P:.4f}, R* = {R:.4f} km", "",
                 f"{'quantity':<44}{'measured':>22}{'paper':>14}"]

        def row(name: str, measured: str, paper: str = "") -> None:
            lines.append(f"{name:<44}{measured:>22}{paper:>14}")

        lo, hi = self.paper["residual_band_kp4"]
        for band in self.residual:
            paper = f"{lo:g}..{hi:g}" if band.k_p == DEFAULT_KP else ""
            row(f"residual k_p={band.k_p:g}, [0.4,10] s", f"{band.fig5[0]:.3f}..{band.fig5[1]:.3f}", paper)
            row(f"residual k_p={band.k_p:g}, [0.4,40] s", f"{band.horizon[0]:.3f}..{band.horizon[1]:.3f}")
            row(f"  analytic steady max k_p={band.k_p:g}", f"{band.analytic_max:.3f}")
        row("shrink factor k_p 4 -> 40 (steady max)", f"{self.shrink_factor:.2f} ({self.analytic_shrink_factor:.2f})",
            f"{self.paper['shrink_factor_kp40']:g}")
        lines += ["", f"{'run':<9}{'k_p':>4}{'P_end':>8}{'|dP|':>9}{'|dT|':>9}{'rate':>9}{'t_set':>7}{'q_c->A_c':>9}"
                  f"{'|e_u|':>8}{'band':>8}{'in':>4}{'found':>7}{'plant':>7}{'cmd':>5}{'per.':>6}"]
        for m in self.missions:
            lines.append(f"M^{m.mission}_{m.tau:g}".ljust(9) + f"{m.k_p:>4g}"
                         + f"{m.P_end:8.4f}{m.distance_P:9.1e}{m.distance_T:9.1e}{m.max_rate_final:9.1e}{m.settling_time:7.1f}"
                         f"{'yes' if m.converged and m.settled else 'no':>9}{m.e_u_end:8.4f}{m.dead_band:8.4f}"
                         f"{'y' if m.inside_dead_band else 'n':>4}"
                         f"{m.survivors_found:>4}/{m.n_survivors:<2}{m.plant_samples:>7}{m.commander_samples:>5}"
                         f"{m.periodic_samples:>6}")
        tr = self.triggering
        if tr:
            lines += ["", f"M^C_1 commander samples without a plant sample: {tr['commander_only_samples']} of "
                          f"{tr['commander_samples']} (paper: not always together)",
                      f"M^C_1 plant samples after {tr['after_s']:g} s: {tr['plant_samples_after']} "
                      f"(paper: keeps re-triggering)",
                      f"M^C_1 commander {tr['commander_samples']} vs periodic {tr['periodic_samples']} "
                      f"(paper: fewer)"]
        for name, r in self.readings.items():
            lines.append(f"reading {name}: {r['summary']}")
        return "\n".join(lines)


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if np.isfinite(v) else None  # strict JSON has no nan/inf
    return v


def paper_report(runs: PaperRuns) -> PaperReport:
    """Measure what the paper's §IV-B reports on the simulated runs.

    Parameters
    ----------
    runs : PaperRuns
        From :func:`~hai_analysis.reporting.run_paper_missions`; the Fig. 5
        and Fig. 7 parts need ``("A", 1, 4)``, ``("A", 1, 40)`` and
        ``("C", 1, 4)`` and are left out when those runs are missing.

    Returns
    -------
    PaperReport

    Examples
    --------
    >>> report = paper_report(run_paper_missions())  # doctest: +SKIP
    >>> print(report)                                 # doctest: +SKIP
    """
    kp_base = DEFAULT_KP
    fig5_keys = [("A", REFERENCE_TAU, kp_base), FIG5_RUN]
    residual = tuple(_residual_band(runs, k) for k in fig5_keys if k in runs)
    if len(residual) == 2:
        shrink = residual[0].steady[1] / residual[1].steady[1]
        analytic = residual[0].analytic_max / residual[1].analytic_max
    else:
        shrink = analytic = float("nan")
    missions = tuple(_mission_result(runs, k, tr, runs.equilibrium) for k, tr in runs.trajectories.items()
                     if k != FIG5_RUN)
    fig7_key = ("C", REFERENCE_TAU, kp_base)
    triggering = _triggering(runs[fig7_key]) if fig7_key in runs else {}
    tolerances = {"convergence_tol": CONVERGENCE_TOL, "settle_window_s": SETTLE_WINDOW,
                  "settle_rate_tol": SETTLE_RATE_TOL, "detection_threshold": DETECTION_THRESHOLD,
                  "residual_transient_end_s": RESIDUAL_TRANSIENT_END, "steady_start_s": STEADY_START,
                  "simultaneity_tol_s": SIMULTANEITY_TOL}
    return PaperReport(runs.equilibrium, residual, float(shrink), float(analytic), missions,
                       MappingProxyType(triggering), MappingProxyType(_readings(runs)),
                       MappingProxyType(tolerances), PAPER_NUMBERS)
