"""The result of a sweep: the run table, its summary and its figures."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from ._sweep_runs import TAU_COLUMNS
from ._sweep_spec import SweepSpec

__all__ = ["SweepResult", "RUNS_FILE", "SPEC_FILE", "GROUP_KEY"]

#: The run table in the output folder.
RUNS_FILE = "runs.parquet"
#: The checked spec and run metadata in the output folder.
SPEC_FILE = "spec.json"
#: Runs that share these columns differ only by commander (one point of the summary).
GROUP_KEY = ("mission",) + TAU_COLUMNS


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Runs of a sweep, one row each (see :func:`~hai_analysis.validate.run_sweep`).

    Attributes
    ----------
    table : pandas.DataFrame
        Sorted by ``(mission, tau_plant, tau_commander, commander)``.  Columns
        (the same for every model):

        - ``mission``, ``tau_plant, tau_commander`` (the tau each sampler ran
          with; ``nan`` where the model has no such sampler), ``commander`` and
          ``kappa_<name>``, the commander's sampled parameters;
        - ``metric``: the model's convergence metric at the horizon
          (:func:`~hai_analysis.validate.model_convergence`; named in
          :attr:`convergence`), ``nan`` when there is nothing to converge to;
          ``converged`` (the criterion holds: run ended normally and metric
          at most the threshold); ``settle_time`` (first time after which the
          metric stays within the threshold; ``nan`` when not converged or when
          the criterion gives no metric series);
        - ``plant_samples, commander_samples``, ``periodic_samples`` (a periodic
          sampler at the smallest tau of the run over the horizon),
          ``plant_saved, commander_saved`` (periodic minus event-triggered; 0 for an
          absent sampler) and ``saved_fraction = 1 - (sum of samples) / (n_samplers periodic)``;
        - ``termination`` (a :class:`~hai_analysis.simulate.TerminationCause` name), ``t_end``;
        - ``certificate_margin``: ``nan`` here.  It is filled when a certificate
          is given (:meth:`with_certificate_margins`; positive = the run's
          taus lie inside the certified region).  The column is always present
          so the schema is stable.
    spec : SweepSpec
        The sweep.
    out_dir : pathlib.Path or None
        Where it was written.
    convergence : mapping
        ``{"metric": name, "threshold": value}`` of the criterion (empty when unknown).
    """

    table: Any
    spec: SweepSpec
    out_dir: Path | None = None
    convergence: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, out_dir: str | Path) -> "SweepResult":
        """Read a sweep written by :func:`run_sweep` (``runs.parquet`` and ``spec.json``).

        Raises
        ------
        ParameterError
            No finished sweep in ``out_dir``: ``spec.json`` (written last) is missing, or
            ``runs.parquet`` is not the table it records (its SHA-256 differs).
        """
        import hashlib

        import pandas as pd

        from .._errors import ParameterError
        from ._sweep_spec import Distribution

        out = Path(out_dir)
        if not (out / SPEC_FILE).is_file() or not (out / RUNS_FILE).is_file():
            raise ParameterError(f"{out} holds no finished sweep ({SPEC_FILE}, written last, or {RUNS_FILE} is "
                                 "missing). Fix: run the sweep (again) into this folder; it resumes from its part files")
        written = json.loads((out / SPEC_FILE).read_text(encoding="utf-8"))
        recorded = written.get("runs_sha256")
        if recorded is not None and hashlib.sha256((out / RUNS_FILE).read_bytes()).hexdigest() != recorded:
            raise ParameterError(f"{out / RUNS_FILE} is not the table {out / SPEC_FILE} records (an interrupted "
                                 "write). Fix: run the sweep again into this folder; it resumes from its part files")
        meta = written["spec"]
        kappa = {k: Distribution(v.pop("dist"), v) for k, v in meta.pop("kappa").items()}
        meta["tau_pairs"] = tuple(tuple(p) for p in meta["tau_pairs"])
        meta["missions"] = tuple(meta["missions"])
        spec = SweepSpec(kappa=kappa, **meta)
        return cls(pd.read_parquet(out / RUNS_FILE), spec, out, written.get("convergence", {}))

    def to_pandas(self):
        """A copy of :attr:`table`."""
        return self.table.copy()

    def summary(self):
        """One row per ``(mission, tau_plant, tau_commander)`` over the commander population.

        Returns
        -------
        pandas.DataFrame
            ``runs``, ``converged_fraction``, ``certified_fraction`` (``nan``
            without certificate margins), ``saved_fraction`` (mean),
            ``commander_saved`` (mean), ``settle_time_median`` (converged runs)
            and ``early_terminations`` (runs that did not reach the horizon).
        """
        t = self.table
        g = t.assign(_early=t["termination"] != "END_OF_HORIZON",
                     _cert=(t["certificate_margin"] > 0).where(t["certificate_margin"].notna())
                     ).groupby(list(GROUP_KEY), sort=True, dropna=False)
        return g.agg(runs=("commander", "size"), converged_fraction=("converged", "mean"),
                     certified_fraction=("_cert", "mean"), saved_fraction=("saved_fraction", "mean"),
                     commander_saved=("commander_saved", "mean"), settle_time_median=("settle_time", "median"),
                     early_terminations=("_early", "sum")).reset_index()

    def with_certificate_margins(self, margins) -> "SweepResult":
        """The hook for certificates: a copy with ``certificate_margin`` filled.

        Parameters
        ----------
        margins : array_like or callable
            One margin per row of :attr:`table` (in its order), or a callable
            ``margins(row) -> float`` applied to each row; positive means the
            run's taus and commander are covered by a certificate (for example
            ``min(tau_plant* - tau_plant, tau_commander* - tau_commander)``).

        Returns
        -------
        SweepResult
            Its :meth:`summary` and :meth:`plot_convergence` then show the
            certified fraction next to the simulated one.
        """
        import numpy as np

        table = self.table.copy()
        values = table.apply(margins, axis=1) if callable(margins) else np.asarray(margins, dtype=float)
        table["certificate_margin"] = np.asarray(values, dtype=float)
        return replace(self, table=table)

    def plot_samples_saved(self, ax=None):
        """Heat map of the mean ``saved_fraction`` against tau for each mission.

        See :func:`~hai_analysis.validate.plot_samples_saved`.

        Returns
        -------
        dict
            The artists.
        """
        from ._sweep_plots import plot_samples_saved

        return plot_samples_saved(self.summary(), ax=ax)

    def plot_convergence(self, ax=None):
        """Fraction of the commander population that converges against tau.

        See :func:`~hai_analysis.validate.plot_convergence`.

        Returns
        -------
        dict
            The artists.
        """
        from ._sweep_plots import plot_convergence

        return plot_convergence(self.summary(), ax=ax, metric=self.convergence.get("metric"))
