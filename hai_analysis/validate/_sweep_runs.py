"""One task of a sweep: one mission for a chunk of commanders at every tau, on one compiled Simulator.

This module holds what runs on a worker (local process, thread or a remote
Dask worker): it imports only the model and simulation layers and the
convergence criteria (:func:`~hai_analysis.validate.model_convergence`), and
returns a :class:`pandas.DataFrame` with the columns of :data:`COLUMNS`.
A model without a commander sampler has ``tau_commander = nan`` and
``commander_samples = commander_saved = 0``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..loop import SAMPLERS
from ._sweep_spec import SweepSpec

__all__ = ["COLUMNS", "TAU_COLUMNS", "KAPPA_PREFIX", "simulate_chunk", "chunk_plan", "settle_time",
           "convergence_info"]

#: One tau column per sampler name: ``tau_plant``, ``tau_commander`` (``nan`` where the model lacks the sampler).
TAU_COLUMNS = tuple(f"tau_{name}" for name in SAMPLERS)
#: Sample counts per sampler name and periodic minus event-triggered per sampler name (0 where absent).
SAMPLE_COLUMNS = tuple(f"{name}_samples" for name in SAMPLERS)
SAVED_COLUMNS = tuple(f"{name}_saved" for name in SAMPLERS)
#: Columns of the run table, in order (``kappa_<name>`` columns follow ``commander``).
COLUMNS = (
    ("mission",) + TAU_COLUMNS + ("commander", "metric", "converged", "settle_time")
    + SAMPLE_COLUMNS + ("periodic_samples",) + SAVED_COLUMNS
    + ("saved_fraction", "termination", "t_end", "certificate_margin")
)
#: Prefix of the per-commander parameter columns.
KAPPA_PREFIX = "kappa_"
#: Sort key of the table: results do not depend on which task finished first.
RUN_KEY = ("mission",) + TAU_COLUMNS + ("commander",)
#: Runs of a task simulated together (one batched call; the arcs of one batch are held in memory at a time).
SWEEP_BATCH = 64
#: Integer columns of the table.
INT_COLUMNS = ("commander",) + SAMPLE_COLUMNS + ("periodic_samples",) + SAVED_COLUMNS


def chunk_plan(spec: SweepSpec) -> list[tuple[str, int, tuple[int, ...]]]:
    """The tasks of a sweep, in a fixed order.

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    list of tuple
        ``(mission, chunk index, commander ids)``: each mission x each chunk of
        ``spec.chunk_size`` commanders.
    """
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


def _criterion(builtin, loop, params):
    """The model's criterion at ``params``, or ``None`` when it has nothing to converge to."""
    from .._errors import ModelDefinitionError, ParameterError
    from ._boundary import model_convergence

    try:
        return model_convergence(builtin, loop, params)
    except (ParameterError, ModelDefinitionError):
        return None


def convergence_info(spec: SweepSpec) -> dict:
    """The convergence criterion of a sweep, for ``spec.json`` and :attr:`SweepResult.convergence`.

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    dict
        ``{"metric": name, "threshold": value}`` of the model's criterion
        (:func:`~hai_analysis.validate.model_convergence`) at the spec's
        settings and commander 0's traits; both ``None`` when the criterion
        cannot be built there.
    """
    from ..library import resolve_model

    builtin, _, loop, overrides = resolve_model(spec.model, spec.settings)
    found = _criterion(builtin, loop, {**overrides, **spec.commander_kappa(0)})
    return {"metric": found[2], "threshold": float(found[1])} if found else {"metric": None, "threshold": None}


def simulate_chunk(spec: SweepSpec, mission: str, commanders: Sequence[int]):
    """Simulate one mission for ``commanders`` at every tau of ``spec``.

    The model is built and compiled once (one
    :class:`~hai_analysis.simulate.Simulator` for the whole task) and only
    the parameter vector changes between runs; the runs (commanders x taus,
    in table order) are simulated in batches of :data:`SWEEP_BATCH` on the
    batched engine (:meth:`~hai_analysis.simulate.Simulator.run_batch`; each
    member gives the arc it gives alone).  The convergence criterion is
    the model's (:func:`~hai_analysis.validate.model_convergence`), built
    once per commander at its parameters; where it has nothing to converge
    to (no equilibrium for these traits) ``metric`` is ``nan`` and the run
    counts as not converged.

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

    from ..library import resolve_model
    from ..simulate import SimulationSettings, Simulator
    from ._batched_runs import run_grouped
    from ._interrupt import check_interrupted

    builtin, _, loop, overrides = resolve_model(spec.model, spec.settings)
    present = loop.samplers.names
    sim = Simulator(loop.hybrid, SimulationSettings(**spec.simulation))
    runs = []                              # (commander, its traits, criterion, p, taus, z0), in table order
    for c in commanders:
        kappa = spec.commander_kappa(c)
        base = {**overrides, **kappa}
        found = _criterion(builtin, loop, base)
        for pair in spec.tau_pairs:
            chosen = {n: v for n, v in zip(SAMPLERS, pair) if v is not None and n in present}
            p = loop.param_values({**base, **loop.tau_overrides(chosen)})
            runs.append((c, kappa, found, p, loop.taus(p), builtin.initial_state(loop, mission, p)))
    rows = []
    for start in range(0, len(runs), SWEEP_BATCH):    # batches of runs; only one batch's arcs are held at a time
        group = runs[start:start + SWEEP_BATCH]
        trajs = run_grouped([(sim, run[5], run[3]) for run in group], (0.0, spec.horizon))
        check_interrupted()                # an interrupt swallowed by the integrator is not a failed run
        rows.extend(_row(mission, present, c, kappa, found, taus, z0, traj)
                    for (c, kappa, found, _p, taus, z0), traj in zip(group, trajs))
    return typed_frame(pd.DataFrame(rows), tuple(spec.kappa))


def _row(mission: str, present, c: int, kappa: dict, found, taus: dict, z0, traj) -> dict:
    """The table row of one simulated run."""
    converged, metric, settle = False, float("nan"), float("nan")
    if found is not None:
        check, tol, _ = found
        converged, metric = check(traj, z0)
        series = getattr(check, "series", None)
        if converged and series is not None:
            settle = settle_time(traj.t, np.asarray(series(traj), dtype=float), tol)
    counts = {n: traj.sample_count(n) for n in present}
    periodic = traj.periodic_sample_count(min(taus.values()))
    total = periodic * len(counts)
    return {
        "mission": mission, **{col: taus.get(n, math.nan) for col, n in zip(TAU_COLUMNS, SAMPLERS)},
        "commander": int(c), **{KAPPA_PREFIX + k: v for k, v in kappa.items()},
        "metric": float(metric), "converged": bool(converged), "settle_time": settle,
        **{col: counts.get(n, 0) for col, n in zip(SAMPLE_COLUMNS, SAMPLERS)},
        "periodic_samples": periodic,
        **{col: periodic - counts[n] if n in counts else 0 for col, n in zip(SAVED_COLUMNS, SAMPLERS)},
        "saved_fraction": 1.0 - sum(counts.values()) / total if total else float("nan"),
        "termination": traj.termination.name, "t_end": float(traj.t[-1]),
        "certificate_margin": float("nan"),
    }


def typed_frame(df, kappa_names: tuple[str, ...]):
    """Columns in schema order with fixed dtypes (so every part and every run mode agree).

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of runs.
    kappa_names : tuple of str
        The sampled commander parameters (their ``kappa_<name>`` columns follow ``commander``).

    Returns
    -------
    pandas.DataFrame
    """
    kappa_cols = [KAPPA_PREFIX + k for k in kappa_names]
    split = COLUMNS.index("commander") + 1
    order = list(COLUMNS[:split]) + kappa_cols + list(COLUMNS[split:])
    df = df.reindex(columns=order)
    for col in order:
        if col in ("mission", "termination"):
            df[col] = df[col].astype(str)
        elif col == "converged":
            df[col] = df[col].astype(bool)
        elif col in INT_COLUMNS:
            df[col] = df[col].astype("int64")
        else:
            df[col] = df[col].astype("float64")
    return df
