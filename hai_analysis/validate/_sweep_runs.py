"""One task of a sweep: one mission for a chunk of commanders at every tau, on one compiled Simulator.

This module holds what runs on a worker (local process, thread or a remote
Dask worker): it imports only the model and simulation layers and returns a
:class:`pandas.DataFrame` with the columns of :data:`COLUMNS`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ._sweep_spec import SweepSpec

__all__ = ["COLUMNS", "KAPPA_PREFIX", "simulate_chunk", "chunk_plan", "settle_time"]

#: Columns of the run table, in order (``kappa_<name>`` columns follow ``commander``).
COLUMNS = (
    "mission", "tau_p", "tau_c", "commander",
    "P_star", "T_star", "P_end", "T_end", "distance_to_A_c", "converged", "settle_time",
    "plant_samples", "commander_samples", "periodic_samples",
    "plant_saved", "commander_saved", "saved_fraction",
    "termination", "t_end", "certificate_margin",
)
#: Prefix of the per-commander parameter columns.
KAPPA_PREFIX = "kappa_"
#: Number of samplers compared with periodic sampling (plant and commander).
N_SAMPLERS = 2
#: Sort key of the table: results do not depend on which task finished first.
RUN_KEY = ("mission", "tau_p", "tau_c", "commander")


def chunk_plan(spec: SweepSpec) -> list[tuple[str, int, tuple[int, ...]]]:
    """The tasks of a sweep: ``(mission, chunk index, commander ids)``, in a fixed order."""
    ids = list(range(spec.n_commanders))
    chunks = [tuple(ids[i:i + spec.chunk_size]) for i in range(0, len(ids), spec.chunk_size)]
    return [(m, k, c) for m in spec.missions for k, c in enumerate(chunks)]


def settle_time(t: np.ndarray, distance: np.ndarray, tol: float) -> float:
    """First time after which ``distance`` stays ``<= tol`` to the end (``nan`` if it ends above).

    Parameters
    ----------
    t, distance : numpy.ndarray
        Times of the arc's points and the distance to the target there.
    tol : float
        Tolerance.

    Returns
    -------
    float

    Examples
    --------
    >>> settle_time(np.array([0., 1., 2., 3.]), np.array([1., .5, .001, .002]), 0.01)
    2.0
    """
    if t.size == 0 or not np.isfinite(distance[-1]) or distance[-1] > tol:
        return float("nan")
    above = np.flatnonzero(~(distance <= tol))
    return float(t[0]) if above.size == 0 else float(t[above[-1] + 1])


def simulate_chunk(spec: SweepSpec, mission: str, commanders: Sequence[int]):
    """Simulate one mission for ``commanders`` at every ``(tau_p, tau_c)`` of ``spec``.

    The model is built and compiled once (one
    :class:`~hai_analysis.simulate.Simulator` for the whole task) and only
    the parameter vector changes between runs.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    mission : str
        Mission name.
    commanders : sequence of int
        Commander ids (their parameters come from :meth:`SweepSpec.commander_kappa`).

    Returns
    -------
    pandas.DataFrame
        One row per run, columns :data:`COLUMNS` plus ``kappa_<name>``;
        ``certificate_margin`` is ``nan`` (filled when a certificate is given).
    """
    import pandas as pd

    from .._errors import ParameterError
    from ..library import MODELS, resolve_model
    from ..reporting import CONVERGENCE_TOL, commander_equilibrium
    from ..simulate import SimulationSettings, Simulator

    _, _, loop, overrides = resolve_model(spec.model, spec.settings)
    initial_state = MODELS[spec.model].initial_state
    sim = Simulator(loop.hybrid, SimulationSettings(**spec.simulation))
    rows = []
    for c in commanders:
        kappa = spec.commander_kappa(c)
        base = {**overrides, **kappa}
        try:
            P_star, T_star, _ = commander_equilibrium(loop, base)
        except ParameterError:  # no equilibrium for these traits: nothing to converge to
            P_star = T_star = float("nan")
        for tau_p, tau_c in spec.tau_pairs:
            p = loop.param_values({**base, "tau_p": tau_p, "tau_c": tau_c})
            traj = sim.run(initial_state(loop, mission, p), (0.0, spec.horizon), params=p)
            dist = np.maximum(np.abs(traj.state("P") - P_star), np.abs(traj.state("T") - T_star))
            d_end = float(dist[-1])
            converged = bool(traj.success and np.isfinite(d_end) and d_end <= CONVERGENCE_TOL)
            n_plant, n_cmd = traj.sample_count("plant"), traj.sample_count("commander")
            periodic = traj.periodic_sample_count(min(tau_p, tau_c))
            rows.append({
                "mission": mission, "tau_p": tau_p, "tau_c": tau_c, "commander": int(c),
                **{KAPPA_PREFIX + k: v for k, v in kappa.items()},
                "P_star": P_star, "T_star": T_star,
                "P_end": float(traj.state("P")[-1]), "T_end": float(traj.state("T")[-1]),
                "distance_to_A_c": d_end, "converged": converged,
                "settle_time": settle_time(traj.t, dist, CONVERGENCE_TOL) if converged else float("nan"),
                "plant_samples": n_plant, "commander_samples": n_cmd, "periodic_samples": periodic,
                "plant_saved": periodic - n_plant, "commander_saved": periodic - n_cmd,
                "saved_fraction": 1.0 - (n_plant + n_cmd) / (N_SAMPLERS * periodic) if periodic else float("nan"),
                "termination": traj.termination.name, "t_end": float(traj.t[-1]),
                "certificate_margin": float("nan"),
            })
    return typed_frame(pd.DataFrame(rows), tuple(spec.kappa))


def typed_frame(df, kappa_names: tuple[str, ...]):
    """Columns in schema order with fixed dtypes (so every part and every run mode agree)."""
    kappa_cols = [KAPPA_PREFIX + k for k in kappa_names]
    order = list(COLUMNS[:4]) + kappa_cols + list(COLUMNS[4:])
    ints = ("commander", "plant_samples", "commander_samples", "periodic_samples", "plant_saved", "commander_saved")
    df = df.reindex(columns=order)
    for col in order:
        if col in ("mission", "termination"):
            df[col] = df[col].astype(str)
        elif col == "converged":
            df[col] = df[col].astype(bool)
        elif col in ints:
            df[col] = df[col].astype("int64")
        else:
            df[col] = df[col].astype("float64")
    return df
