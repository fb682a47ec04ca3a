"""Summary and figures of one simulated run (what ``hai-analysis simulate`` writes).

The summary is JSON-ready: sample instants and counts per sampler against
periodic sampling at ``min(tau_p, tau_c)``, the final state by name, the
termination cause, the dwell-time check and the model's own facts from its
``summary_extras`` hook (for the paper's example: the residual band and the
convergence verdict of ``q_c`` relative to the named equilibrium ``A_c``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._atomic import atomic_write
from ..loop import ClosedLoop, loop_dwell_time
from ._paper_measures import CONVERGENCE_TOL
from ._paper_measures import RESIDUAL_TRANSIENT_END as RESIDUAL_FROM
from ..simulate import HybridTrajectory

__all__ = ["run_summary", "run_figures", "atomic_write_text", "RESIDUAL_FROM", "CONVERGENCE_TOL"]

#: Figure resolution (dots per inch).
FIGURE_DPI = 120


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (creating the folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, lambda fh: fh.write(text), binary=False)


def run_summary(loop: ClosedLoop, traj: HybridTrajectory, params: np.ndarray, *,
                model: str, settings: Mapping[str, Any] | None = None, extras=None) -> dict:
    """JSON-ready summary of one run.

    Parameters
    ----------
    loop : ClosedLoop
    traj : HybridTrajectory
    params : numpy.ndarray
        Parameter vector of the run.
    model : str
        Model name (echoed).
    settings : mapping, optional
        Structural settings used (echoed).
    extras : callable, optional
        A model's ``summary_extras(loop, traj, params) -> dict`` hook (see
        :class:`~hai_analysis.library.BuiltinModel`); its result is stored
        under ``model_facts``.

    Returns
    -------
    dict
    """
    names = loop.params.names
    taus = loop.taus(params)
    samplers = {}
    for name in traj.component_names:
        times = traj.sample_times(name)
        samplers[name] = {"count": int(times.size), "instants": times.tolist(), "tau": taus.get(name)}
    dwell = loop_dwell_time(loop, traj, params)
    out: dict[str, Any] = {
        "model": model,
        "settings": dict(settings or {}),
        "parameters": dict(zip(names, map(float, params))),
        "horizon": [float(traj.t[0]), float(traj.t[-1])],
        "termination": traj.termination.name,
        "message": traj.message,
        "flow_solver": traj.flow_solver,
        "samplers": samplers,
        "periodic_samples_at_min_tau": traj.periodic_sample_count(min(taus.values())),
        "final_state": dict(zip(traj.state_names, map(float, traj.x[-1]))),
        "dwell_time": {"holds": dwell.holds, "min_timer_at_jump": dwell.min_timer_at_jump,
                       "initial_margin": dwell.initial_margin, "pairwise_margin": dwell.worst_margin},
    }
    if extras is not None:
        out["model_facts"] = extras(loop, traj, params)
    return out


def run_figures(loop: ClosedLoop, traj: HybridTrajectory, out_dir: Path, *, model: str,
                survivors=None) -> list[Path]:
    """Write the figures of one run into ``out_dir``.

    ``states.png`` (P, T, R), ``samples.png`` (sample instants) and, for a
    loop with a ``residual`` output and centroid outputs (the swarm models),
    ``residual.png`` and ``path.png`` (centroid path, final agent positions
    and the ``survivors``, if given).  Files are written atomically.

    Returns
    -------
    list of pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        written.append(atomic_write(out_dir / name, lambda fh: fig.savefig(fh, format="png", dpi=FIGURE_DPI)))
        plt.close(fig)

    with plt.rc_context({"axes.grid": True, "figure.figsize": (7, 4)}):
        fig, ax = plt.subplots()
        wanted = [n for n in ("P", "T", "R") if n in traj.state_names]
        traj.plot(wanted or None, ax=ax)
        ax.set_xlabel("t [s]")
        ax.legend()
        ax.set_title(f"{model}: commander states")
        save(fig, "states.png")
        fig, ax = plt.subplots(figsize=(7, 2.5))
        traj.plot_samples(ax=ax)
        ax.set_xlabel("t [s]")
        ax.set_title("sample instants")
        fig.tight_layout()
        save(fig, "samples.png")
        if {"residual", "centroid_x", "centroid_y"} <= set(traj.output_names):
            fig, ax = plt.subplots()
            traj.plot(["residual"], ax=ax)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("residual Δ [km]")
            save(fig, "residual.png")
            fig, ax = plt.subplots(figsize=(6, 6))
            ax.plot(traj.output("centroid_x"), traj.output("centroid_y"), "k--", lw=1, label="centroid")
            X = traj.x[-1, loop.slices["X"]].reshape(-1, 2)
            ax.plot(X[:, 0], X[:, 1], "b^", ms=5, label="agents at end")
            if survivors is not None:
                sv = np.asarray(survivors, dtype=float)
                ax.plot(sv[:, 0], sv[:, 1], "r*", ms=10, label="survivors")
            ax.set_aspect("equal")
            ax.set_xlabel("x [km]")
            ax.set_ylabel("y [km]")
            ax.legend()
            save(fig, "path.png")
    return written
