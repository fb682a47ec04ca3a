"""Summary and figures of one simulated run (what ``hai-analysis simulate`` writes).

The summary is JSON-ready: sample instants and counts per sampler against
periodic sampling at ``min(tau_p, tau_c)``, the final state by name, the
termination cause, the dwell-time check and, for the paper's example, the
residual band and the convergence verdict of ``q_c`` relative to the named
equilibrium ``A_c`` (:func:`~hai_analysis.reporting.commander_equilibrium`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._atomic import atomic_write
from ..loop import ClosedLoop, check_dwell_time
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
                model: str, settings: Mapping[str, Any] | None = None) -> dict:
    """JSON-ready summary of one run.

    Parameters
    ----------
    loop : ClosedLoop
    traj : HybridTrajectory
    params : numpy.ndarray
        Parameter vector of the run.
    model : str
        Model name (for the paper's example the residual and ``q_c`` verdict are added).
    settings : mapping, optional
        Structural settings used (echoed).

    Returns
    -------
    dict
    """
    names = loop.params.names
    tau_p, tau_c = float(params[names.index("tau_p")]), float(params[names.index("tau_c")])
    period = min(tau_p, tau_c)
    samplers = {}
    for name in traj.component_names:
        times = traj.sample_times(name)
        samplers[name] = {"count": int(times.size), "instants": times.tolist()}
    dwell = check_dwell_time(traj, tau_p, tau_c)
    out: dict[str, Any] = {
        "model": model,
        "settings": dict(settings or {}),
        "parameters": dict(zip(names, map(float, params))),
        "horizon": [float(traj.t[0]), float(traj.t[-1])],
        "termination": traj.termination.name,
        "message": traj.message,
        "samplers": samplers,
        "periodic_samples_at_min_tau": traj.periodic_sample_count(period),
        "final_state": dict(zip(traj.state_names, map(float, traj.x[-1]))),
        "dwell_time": {"holds": dwell.holds, "min_timer_at_jump": dwell.min_timer_at_jump,
                       "initial_margin": dwell.initial_margin, "pairwise_margin": dwell.worst_margin},
    }
    if model == "search_and_rescue":
        from ..library import commander_equilibrium

        res, t = traj.output("residual"), traj.t
        after = t >= RESIDUAL_FROM
        P_star, T_star, R_star = commander_equilibrium(loop, dict(zip(names, params)))
        dP, dT = abs(traj.state("P")[-1] - P_star), abs(traj.state("T")[-1] - T_star)
        out["paper_example"] = {
            "residual_band_after_0.4s": [float(res[after].min()), float(res[after].max())] if after.any() else None,
            "A_c": {"P_star": P_star, "T_star": T_star, "R_star": R_star,
                    "meaning": "commander equilibrium with every survivor found (our reading; the paper leaves it unnamed)"},
            "q_c_distance_to_A_c": {"P": float(dP), "T": float(dT), "e_u": float(abs(traj.output("e_u_0")[-1]))},
            "q_c_converged": bool(max(dP, dT) <= CONVERGENCE_TOL),
            "convergence_tolerance": CONVERGENCE_TOL,
            "X_star": "not the reference: A_p holds only relative to the forced steady-state motion; "
                      "the residual band is that motion's tracking error",
        }
    return out


def run_figures(loop: ClosedLoop, traj: HybridTrajectory, out_dir: Path, *, model: str,
                survivors=None) -> list[Path]:
    """Write the figures of one run into ``out_dir``.

    ``states.png`` (P, T, R), ``samples.png`` (sample instants) and, for the
    paper's example, ``residual.png`` and ``path.png`` (centroid path, final
    agent positions and the survivors).  Files are written atomically.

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
        if model == "search_and_rescue":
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
