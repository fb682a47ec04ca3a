"""Figures of a sweep: samples saved against tau, and the converging fraction of the population.

Both functions take the :meth:`SweepResult.summary` table, draw on the given
axes (or a new figure), style inside :func:`matplotlib.pyplot.rc_context`
(no global state is changed) and return the artists.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._sweep_runs import TAU_COLUMNS

__all__ = ["plot_samples_saved", "plot_convergence", "SWEEP_STYLE"]

#: Style of the sweep figures (applied with ``rc_context`` only).
SWEEP_STYLE = {"axes.grid": False, "figure.constrained_layout.use": True, "figure.figsize": (7.5, 3.6),
               "font.size": 9, "axes.titlesize": 10}
#: At most this many tau tick labels on an axis.
MAX_TICKS = 10
#: Mantissas of the labelled ticks of a log tau axis.
LOG_TICK_SUBS = (1.0, 2.0, 5.0)
#: Colour map of the heat map (fraction saved in ``[min, 1]``).
SAVED_CMAP = "viridis"


#: The summary's tau columns: the plant's (y of a grid, the only one of a one-sampler model) and the commander's (x).
TAU_Y, TAU_X = TAU_COLUMNS


def _diagonal(summary) -> bool:
    """One tau axis: every sampler ran at the same tau, or the model has one sampler (``tau_commander`` is nan)."""
    x = summary[TAU_X]
    return bool(x.isna().all() or np.allclose(summary[TAU_Y], x))


def _tick_positions(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, MAX_TICKS)).round().astype(int))


def plot_samples_saved(summary, ax=None) -> dict[str, Any]:
    """Heat map of the mean fraction of samples saved against periodic sampling at ``min(tau)``.

    Parameters
    ----------
    summary : pandas.DataFrame
        :meth:`SweepResult.summary`.
    ax : matplotlib.axes.Axes or sequence of Axes, optional
        For a sweep with one tau for every sampler (or a one-sampler model)
        one Axes (missions x tau); for a ``tau_plant x tau_commander`` grid one
        Axes per mission (``tau_commander`` across, ``tau_plant`` up).  New
        ones when omitted.

    Returns
    -------
    dict
        ``{"meshes": [...], "colorbar": Colorbar, "axes": [...]}``.
    """
    import matplotlib.pyplot as plt

    missions = list(dict.fromkeys(summary["mission"]))
    with plt.rc_context(SWEEP_STYLE):
        diagonal = _diagonal(summary)
        n_panels = 1 if diagonal else len(missions)
        if ax is None:
            fig, axes = plt.subplots(1, n_panels, squeeze=False, figsize=(max(4.0, 3.2 * n_panels) + 1.5, 3.4))
            axes = list(axes[0])
        else:
            axes = list(np.atleast_1d(ax))
            fig = axes[0].figure
        vmin = float(np.nanmin(summary["saved_fraction"])) if len(summary) else 0.0
        norm = plt.Normalize(min(vmin, 0.0), 1.0)
        meshes = []
        if diagonal:
            taus = np.unique(summary[TAU_Y])
            grid = summary.pivot_table(index="mission", columns=TAU_Y, values="saved_fraction").reindex(missions)
            meshes.append(axes[0].pcolormesh(np.arange(taus.size + 1), np.arange(len(missions) + 1),
                                             grid.to_numpy(), cmap=SAVED_CMAP, norm=norm))
            ticks = _tick_positions(taus.size)
            axes[0].set_xticks(ticks + 0.5, [f"{taus[i]:.3g}" for i in ticks])
            axes[0].set_yticks(np.arange(len(missions)) + 0.5, missions)
            axes[0].set_xlabel("tau (every sampler) [s]")
            axes[0].set_ylabel("mission")
            axes[0].set_title("samples saved vs periodic at min(tau), mean over commanders")
        else:
            for a, m in zip(axes, missions):
                sub = summary[summary["mission"] == m]
                grid = sub.pivot_table(index=TAU_Y, columns=TAU_X, values="saved_fraction")
                meshes.append(a.pcolormesh(np.arange(grid.shape[1] + 1), np.arange(grid.shape[0] + 1),
                                           grid.to_numpy(), cmap=SAVED_CMAP, norm=norm))
                for axis, values in (("x", grid.columns), ("y", grid.index)):
                    ticks = _tick_positions(len(values))
                    getattr(a, f"set_{axis}ticks")(ticks + 0.5, [f"{values[i]:.3g}" for i in ticks])
                a.set_xlabel(f"{TAU_X} [s]")
                a.set_ylabel(f"{TAU_Y} [s]")
                a.set_title(f"mission {m}: samples saved")
        cbar = fig.colorbar(meshes[0], ax=axes, label="fraction of samples saved")
    return {"meshes": meshes, "colorbar": cbar, "axes": axes}


def plot_convergence(summary, ax=None, metric: str | None = None) -> dict[str, Any]:
    """Fraction of the commander population whose simulation converges, against tau.

    A dashed ``certified`` curve per mission is added when the summary has
    certified fractions (:meth:`SweepResult.with_certificate_margins`), the
    hook for certificates; without them only the simulated curves are drawn.

    Parameters
    ----------
    summary : pandas.DataFrame
        :meth:`SweepResult.summary`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (a new figure when omitted).
    metric : str, optional
        Name of the convergence metric, for the title
        (:attr:`SweepResult.convergence`).

    Returns
    -------
    dict
        ``{"simulated": [Line2D...], "certified": [Line2D...], "axes": Axes}``.
        For a ``tau_plant x tau_commander`` grid, x is ``tau_commander`` and
        there is one curve per mission and ``tau_plant``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    with plt.rc_context({**SWEEP_STYLE, "axes.grid": True}):
        if ax is None:
            _, ax = plt.subplots()
        diagonal = _diagonal(summary)
        groups = ["mission"] if diagonal else ["mission", TAU_Y]
        x_col = TAU_Y if diagonal else TAU_X
        simulated, certified = [], []
        for key, sub in summary.groupby(groups, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            label = f"mission {key[0]}" + ("" if diagonal else f", {TAU_Y} = {key[1]:.3g}")
            sub = sub.sort_values(x_col)
            (line,) = ax.plot(sub[x_col], sub["converged_fraction"], marker="o", markersize=3, label=label)
            simulated.append(line)
            if sub["certified_fraction"].notna().any():
                (cl,) = ax.plot(sub[x_col], sub["certified_fraction"], linestyle="--", color=line.get_color(),
                                label=f"{label} (certified)")
                certified.append(cl)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=LOG_TICK_SUBS))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("tau (every sampler) [s]" if diagonal else f"{TAU_X} [s]")
        ax.set_ylabel("fraction of commanders converging")
        ax.set_title("converged at the horizon" + (f" ({metric} within its threshold)" if metric else ""))
        ax.legend(loc="best")
    return {"simulated": simulated, "certified": certified, "axes": ax}
