"""The paper's example as a registered built-in model, with its hooks.

Model-specific knowledge reaches the upper layers only through these hooks
(see :class:`~hai_analysis.library.BuiltinModel`):

* ``convergence``: ``q_c`` has converged when ``max(|P - P*|, |T - T*|)`` at
  the horizon is at most :data:`CONVERGENCE_TOL`, with ``A_c = (P*, T*)``
  the commander equilibrium with every survivor found;
* ``summary_extras``: the residual band after the transient, ``A_c`` and the
  verdict of ``q_c``, and the honest statement of what ``X*`` is;
* ``certification``: the certification problem (manifold, symmetry
  reduction, proved cohesion bound), :mod:`._search_rescue_problem`.
"""

from __future__ import annotations

import numpy as np

from ._builtin_model import BuiltinModel
from ._search_rescue import mission_initial_state, search_and_rescue
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_params import CONVERGENCE_TOL, MISSIONS, RESIDUAL_TRANSIENT_END, SearchRescueConfig

__all__ = ["SEARCH_AND_RESCUE", "commander_convergence", "paper_summary"]


def commander_convergence(loop, params, tol: float = CONVERGENCE_TOL):
    """``(criterion, tol, metric)``: ``max(|P - P*|, |T - T*|) <= tol`` at the horizon."""
    P_star, T_star, _ = commander_equilibrium(loop, dict(params or {}))

    def series(traj) -> np.ndarray:
        return np.maximum(np.abs(traj.state("P") - P_star), np.abs(traj.state("T") - T_star))

    def criterion(traj, z0) -> tuple[bool, float]:
        d = float(series(traj)[-1])
        return bool(traj.success and np.isfinite(d) and d <= tol), d

    criterion.series = series          # the distance along the arc, for settle times in sweeps
    return criterion, tol, "max(|P-P*|, |T-T*|) at horizon"


def paper_summary(loop, traj, params) -> dict:
    """The example's part of a run summary (residual band, ``A_c``, verdict of ``q_c``)."""
    names = loop.params.names
    res, t = traj.output("residual"), traj.t
    after = t >= RESIDUAL_TRANSIENT_END
    P_star, T_star, R_star = commander_equilibrium(loop, dict(zip(names, params)))
    dP, dT = abs(traj.state("P")[-1] - P_star), abs(traj.state("T")[-1] - T_star)
    return {
        "residual_band_after_0.4s": [float(res[after].min()), float(res[after].max())] if after.any() else None,
        "A_c": {"P_star": P_star, "T_star": T_star, "R_star": R_star,
                "meaning": "commander equilibrium with every survivor found (our reading; the paper leaves it unnamed)"},
        "q_c_distance_to_A_c": {"P": float(dP), "T": float(dT), "e_u": float(abs(traj.output("e_u_0")[-1]))},
        "q_c_converged": bool(max(dP, dT) <= CONVERGENCE_TOL),
        "convergence_tolerance": CONVERGENCE_TOL,
        "X_star": "not the reference: A_p holds only relative to the forced steady-state motion; "
                  "the residual band is that motion's tracking error",
    }


def paper_summary_text(summary) -> str:
    """``simulate``'s line about the example's run facts: the residual band and whether ``q_c`` reached ``A_c``."""
    pe = summary["model_facts"]
    band = pe["residual_band_after_0.4s"]
    head = (f"residual after {RESIDUAL_TRANSIENT_END:g} s in [{band[0]:.3f}, {band[1]:.3f}] km; " if band
            else f"no residual after {RESIDUAL_TRANSIENT_END:g} s (the run ended before); ")
    return (head + f"q_c {'converged' if pe['q_c_converged'] else 'did not converge'} to A_c "
            f"(P*={pe['A_c']['P_star']:.4f}, T*={pe['A_c']['T_star']:.4f})")


def path_marks(config) -> dict:
    """The example's figure options: its survivors marked on the path figure."""
    return {"survivors": config.survivors}


def certification(config, params, options, *, mode="design", taus=None, region_radius=None):
    """The registry's certification hook: :func:`._search_rescue_problem.search_and_rescue_problem`."""
    from ._search_rescue_problem import search_and_rescue_problem

    opts = dict(options)
    radius = region_radius if region_radius is not None else opts.get("region_radius")   # None: by size
    return search_and_rescue_problem(config, manifold_kind=opts.get("manifold", "forced"), mode=mode, params=params,
                                     taus=taus, region_radius=radius, hooks=bool(opts.get("hooks", True)),
                                     radial=opts.get("radial", "mean"))


SEARCH_AND_RESCUE = BuiltinModel(
    "search_and_rescue", "the paper's swarm search-and-rescue example (10 agents, 10 survivors)",
    SearchRescueConfig, search_and_rescue, mission_initial_state, tuple(MISSIONS),
    convergence=commander_convergence, summary_extras=paper_summary, certification=certification,
    certify_options=("manifold", "hooks", "region_radius", "radial"),
    legacy_options={"radial": "unit"}, data_settings=("survivors",), summary_text=paper_summary_text,
    figure_options=path_marks,
    certifiable="two-sampler small-gain certificate relative to the forced steady-state motion (or the reference "
                "with controller=feedforward), local on |x_p| <= 0.1 km (without hooks: dense blocks on the box "
                "|q_k| <= 0.001); the reference itself is not certified")
