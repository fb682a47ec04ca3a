"""Reporting: the paper's numerical example (§IV) as runs, a report and figures.

Pipeline: :func:`run_paper_missions` -> :class:`PaperRuns` ->
:func:`paper_report` -> :class:`PaperReport`, and
:func:`make_figures` for the paper's Figs. 2–7.
"""

from ._paper_figures import FIGURE_FILES, make_figures
from ._paper_measures import (
    CONVERGENCE_TOL,
    DETECTION_THRESHOLD,
    PAPER_NUMBERS,
    SETTLE_RATE_TOL,
    SETTLE_WINDOW,
    MissionResult,
    ResidualBand,
)
from ._paper_report import PaperReport, paper_report
from ._paper_runs import (
    DEFAULT_KP,
    FIG5_RUN,
    READING_VARIANTS,
    REFERENCE_TAU,
    PaperRuns,
    ReadingRun,
    RunKey,
    commander_equilibrium,
    run_paper_missions,
)
from ._run_summary import atomic_write_text, run_figures, run_summary

__all__ = [
    "FIGURE_FILES",
    "make_figures",
    "CONVERGENCE_TOL",
    "DETECTION_THRESHOLD",
    "PAPER_NUMBERS",
    "SETTLE_RATE_TOL",
    "SETTLE_WINDOW",
    "MissionResult",
    "PaperReport",
    "ResidualBand",
    "paper_report",
    "DEFAULT_KP",
    "FIG5_RUN",
    "READING_VARIANTS",
    "REFERENCE_TAU",
    "PaperRuns",
    "ReadingRun",
    "RunKey",
    "commander_equilibrium",
    "run_paper_missions", "atomic_write_text", "run_figures", "run_summary",
]
