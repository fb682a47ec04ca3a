"""Figure of an empirical stability boundary, next to a certified tau."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_boundary", "BOUNDARY_STYLE"]

#: Style of the boundary figure (applied with ``rc_context`` only).
BOUNDARY_STYLE = {"axes.grid": True, "figure.figsize": (7.0, 3.8), "font.size": 9, "axes.titlesize": 10}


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
