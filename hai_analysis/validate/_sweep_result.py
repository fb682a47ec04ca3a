"""The result of a sweep: the run table, its summary and its figures."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ._sweep_spec import SweepSpec

__all__ = ["SweepResult", "RUNS_FILE", "SPEC_FILE", "GROUP_KEY"]

#: The run table in the output folder.
RUNS_FILE = "runs.parquet"
#: The checked spec and run metadata in the output folder.
SPEC_FILE = "spec.json"
#: Runs that share these columns differ only by commander (one point of the summary).
GROUP_KEY = ("mission", "tau_p", "tau_c")


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Runs of a sweep, one row each (see :func:`~hai_analysis.validate.run_sweep`).

    Attributes
    ----------
    table : pandas.DataFrame
        Sorted by ``(mission, tau_p, tau_c, commander)``.  Columns:

        - ``mission, tau_p, tau_c, commander`` and ``kappa_<name>``, the
          commander's sampled parameters;
        - ``P_star, T_star``: the commander equilibrium ``A_c`` for *this
          commander's* parameters (:func:`~hai_analysis.reporting.commander_equilibrium`);
        - ``P_end, T_end, distance_to_A_c`` (``max(|P-P*|, |T-T*|)`` at the horizon),
          ``converged`` (run ended normally and ``distance_to_A_c <=``
          :data:`~hai_analysis.reporting.CONVERGENCE_TOL`), ``settle_time``
          (first time after which the distance stays within that tolerance;
          ``nan`` when not converged);
        - ``plant_samples, commander_samples``, ``periodic_samples`` (a periodic
          sampler at ``min(tau_p, tau_c)`` over the horizon), ``plant_saved``,
          ``commander_saved`` (periodic minus event-triggered) and
          ``saved_fraction = 1 - (plant + commander) / (2 periodic)``;
        - ``termination`` (a :class:`~hai_analysis.simulate.TerminationCause` name), ``t_end``;
        - ``certificate_margin``: ``nan`` here.  It is filled when a certificate
          is given (:meth:`with_certificate_margins`; positive = the run's
          ``(tau_p, tau_c)`` lies inside the certified region).  The column is
          always present so the schema is stable.
    spec : SweepSpec
        The sweep.
    out_dir : pathlib.Path or None
        Where it was written.
    """

    table: Any
    spec: SweepSpec
    out_dir: Path | None = None

    @classmethod
    def load(cls, out_dir: str | Path) -> "SweepResult":
        """Read a sweep written by :func:`run_sweep` (``runs.parquet`` and ``spec.json``)."""
        import pandas as pd

        from ._sweep_spec import Distribution

        out = Path(out_dir)
        meta = json.loads((out / SPEC_FILE).read_text(encoding="utf-8"))["spec"]
        kappa = {k: Distribution(v.pop("dist"), v) for k, v in meta.pop("kappa").items()}
        meta["tau_pairs"] = tuple(tuple(p) for p in meta["tau_pairs"])
        meta["missions"] = tuple(meta["missions"])
        spec = SweepSpec(kappa=kappa, **meta)
        return cls(pd.read_parquet(out / RUNS_FILE), spec, out)

    def to_pandas(self):
        """A copy of :attr:`table`."""
        return self.table.copy()

    def summary(self):
        """One row per ``(mission, tau_p, tau_c)`` over the commander population.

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
                     ).groupby(list(GROUP_KEY), sort=True)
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
            run's ``(tau_p, tau_c)`` and commander are covered by a certificate
            (for example ``min(tau_p* - tau_p, tau_c* - tau_c)``).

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
        """
        from ._sweep_plots import plot_samples_saved

        return plot_samples_saved(self.summary(), ax=ax)

    def plot_convergence(self, ax=None):
        """Fraction of the commander population that converges against tau.

        See :func:`~hai_analysis.validate.plot_convergence`.
        """
        from ._sweep_plots import plot_convergence

        return plot_convergence(self.summary(), ax=ax)
