"""The result of an empirical boundary search (:class:`BoundaryResult`) and its figure, next to a certified tau."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["BoundaryResult", "plot_boundary", "BOUNDARY_STYLE"]

#: Style of the boundary figure (applied with ``rc_context`` only).
BOUNDARY_STYLE = {"axes.grid": True, "figure.figsize": (7.0, 3.8), "font.size": 9, "axes.titlesize": 10}


@dataclass(frozen=True, eq=False)
class BoundaryResult:
    """An empirical stability boundary (see :func:`~hai_analysis.validate.empirical_boundary`).

    Attributes
    ----------
    tau : float
        Largest tau verified stable below the first unstable one (``nan`` if
        ``tau_lo`` is already unstable; ``tau_hi`` if nothing failed).
    bracket : tuple of float
        ``(stable, unstable)`` at the end of bisection (``inf`` if unbracketed).
    taus, stable, worst_metric : numpy.ndarray
        Every evaluated tau (sorted), its verdict and the worst metric over
        initial states and patterns.
    threshold : float
        Metric threshold of the criterion; ``metric`` names the metric.
    non_monotone : numpy.ndarray
        Stable taus above the smallest unstable tau: where the monotonicity
        bisection assumes fails.  Empty when the verdicts are monotone.
    certified_tau : float or None
        A certified bound to compare with.
    sampler, patterns, horizon, status
        What was varied, the sampling patterns, the horizon and a sentence.
    tau_params : tuple of str
        The parameters set to each evaluated tau.
    """

    tau: float
    bracket: tuple[float, float]
    taus: np.ndarray
    stable: np.ndarray
    worst_metric: np.ndarray
    threshold: float
    metric: str
    non_monotone: np.ndarray
    certified_tau: float | None
    sampler: str
    patterns: tuple[str, ...]
    horizon: float
    status: str
    tau_params: tuple[str, ...] = ()

    @property
    def conservatism_ratio(self) -> float:
        """``tau / certified_tau``: >= 1 for a sound certificate, 1 when tight (``nan`` without one)."""
        if self.certified_tau is None or not np.isfinite(self.tau):
            return float("nan")
        return float(self.tau / self.certified_tau)

    @property
    def monotone(self) -> bool:
        """Whether every evaluated verdict agrees with a single boundary."""
        return self.non_monotone.size == 0

    def to_pandas(self):
        """The evaluated points: ``tau, stable, worst_metric, non_monotone``."""
        import pandas as pd

        return pd.DataFrame({"tau": self.taus, "stable": self.stable, "worst_metric": self.worst_metric,
                             "non_monotone": np.isin(self.taus, self.non_monotone)})

    def plot(self, ax=None) -> dict[str, Any]:
        """Worst metric against tau with the threshold, the empirical boundary and the certified tau.

        Returns
        -------
        dict
            ``{"stable", "unstable", "non_monotone", "threshold", "boundary", "certified"}`` artists
            (``None`` where absent) and ``"axes"``.
        """
        return plot_boundary(self, ax=ax)


def plot_boundary(result, ax=None) -> dict[str, Any]:
    """Worst metric against tau: stable and unstable verdicts, the threshold, tau_emp and tau*.

    Parameters
    ----------
    result : BoundaryResult
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    dict
        Artists ``stable``, ``unstable``, ``non_monotone``, ``threshold``,
        ``boundary``, ``certified`` (``None`` where absent) and ``axes``.
    """
    import matplotlib.pyplot as plt

    with plt.rc_context(BOUNDARY_STYLE):
        if ax is None:
            _, ax = plt.subplots()
        m = np.where(np.isfinite(result.worst_metric), result.worst_metric, np.nan)
        floor = np.nanmin(m[m > 0]) if np.any(m > 0) else 1.0
        m = np.clip(m, floor, None)
        out: dict[str, Any] = {"axes": ax, "non_monotone": None, "boundary": None, "certified": None}
        s = result.stable
        out["stable"] = ax.scatter(result.taus[s], m[s], marker="o", color="tab:green", label="all converge", zorder=3)
        out["unstable"] = ax.scatter(result.taus[~s], m[~s], marker="s", color="tab:red", label="some do not", zorder=3)
        if result.non_monotone.size:
            nm = np.isin(result.taus, result.non_monotone)
            out["non_monotone"] = ax.scatter(result.taus[nm], m[nm], marker="x", s=80, color="black",
                                             label="non-monotone", zorder=4)
        out["threshold"] = ax.axhline(result.threshold, color="gray", linestyle=":", label=f"threshold {result.threshold:g}")
        if np.isfinite(result.tau):
            out["boundary"] = ax.axvline(result.tau, color="tab:blue", label=f"empirical tau = {result.tau:.4g} s")
        if result.certified_tau is not None:
            out["certified"] = ax.axvline(result.certified_tau, color="tab:purple", linestyle="--",
                                          label=f"certified tau* = {result.certified_tau:.4g} s "
                                                f"(ratio {result.conservatism_ratio:.2f})")
        ax.set_yscale("log")
        ax.set_xlabel(f"tau [s] (sampler: {result.sampler})")
        ax.set_ylabel(f"worst {result.metric}")
        ax.set_title(f"empirical stability boundary, horizon {result.horizon:g} s, patterns: {', '.join(result.patterns)}")
        ax.legend(loc="best", fontsize=8)
    return out
