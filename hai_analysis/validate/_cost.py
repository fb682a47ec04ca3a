"""Cost estimates of sweeps and validations, announced before the work starts.

The estimate is ``number of runs x expected time per run`` (plus a start-up cost per sweep
task), with the time per run from a simple model of the simulator's work fitted to runs
measured on the development machine (2 cores, other jobs running, December 2026):

* sweep run: ``SWEEP_RUN_S + SWEEP_STEP_S * horizon / max_step + SWEEP_SAMPLE_S * samples``,
  ``samples = sum_i horizon / tau_i`` (the most samples the timers allow); e.g. the paper's
  example at ``max_step = 0.01`` over 40 s gives 0.32 s per run on the grid of
  ``examples/sweep_example.toml`` (measured 0.33 s), Tabuada's loop at ``tau = 0.05`` over
  20 s 0.48 s (measured 0.38 s), the paper's example at ``tau = 0.2`` over 10 s with loose
  tolerances 0.13 s (measured 0.065 s);
* two-sampler validation arc (tolerances ``1e-12``): ``VALIDATION_STEP_S * n_x * horizon /
  max_step`` (``n_x`` state components): 0.24 s per 8 s arc of the paper's forced certificate
  (measured 0.24 s), 0.047 s for ``linear_hai`` (measured 0.05 s);
* linear-loop validation arc (40 ``tau*`` long, 800 grid points): :data:`LINEAR_ARC_S`
  (measured 0.16 to 0.2 s on ``tabuada2007``).

So it is good to about a factor of 3, on a machine like that one; the progress bar then
shows the measured rate and the time left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CostEstimate", "sweep_cost", "validation_cost", "linear_validation_cost", "format_seconds"]

#: Fixed cost of one sweep run (s): set-up of the run and of its convergence check.
SWEEP_RUN_S = 0.02
#: Cost per simulator grid step of a sweep run (s).
SWEEP_STEP_S = 3e-5
#: Cost per sample (jump) of a sweep run (s).
SWEEP_SAMPLE_S = 1e-3
#: Start-up cost of one sweep task: the model is built and compiled once per task (s).
SWEEP_TASK_S = 0.3
#: Cost per grid step and state component of a validation arc, integrated to rtol 1e-12 (s).
VALIDATION_STEP_S = 1.3e-5
#: Cost of one arc of a linear-loop validation (s).
LINEAR_ARC_S = 0.2


def format_seconds(seconds: float) -> str:
    """``"<1 s"``, ``"12 s"``, ``"3.4 min"`` or ``"2.1 h"``.

    Examples
    --------
    >>> format_seconds(0.2), format_seconds(42), format_seconds(600), format_seconds(9000)
    ('<1 s', '42 s', '10 min', '2.5 h')
    """
    if seconds < 1:
        return "<1 s"
    if seconds < 100:
        return f"{seconds:.0f} s"
    if seconds < 6000:
        return f"{seconds / 60:.2g} min"
    return f"{seconds / 3600:.2g} h"


@dataclass(frozen=True)
class CostEstimate:
    """Expected work of a sweep or a validation (see the module docstring for the model).

    Attributes
    ----------
    what : str
        ``"sweep"`` or ``"validation"``.
    runs : int
        Runs (arcs) still to simulate.
    unit : str
        ``"run"`` or ``"arc"``.
    seconds_per_run : float
        Expected time of one run.
    overhead_s : float
        Expected start-up time (model builds) on top of the runs.
    workers : int or None
        Runs in parallel (``None``: unknown, an external cluster).
    resumed : int
        Runs already done (kept from an interrupted run).
    detail : str
        What the runs are (e.g. ``"2 missions x 3 tau x 4 commanders, 8 tasks"``).
    """

    what: str
    runs: int
    unit: str
    seconds_per_run: float
    overhead_s: float = 0.0
    workers: int | None = 1
    resumed: int = 0
    detail: str = ""

    @property
    def cpu_seconds(self) -> float:
        """Expected total compute time (s)."""
        return self.runs * self.seconds_per_run + self.overhead_s

    @property
    def wall_seconds(self) -> float | None:
        """Expected elapsed time with :attr:`workers` in parallel (s); ``None`` when unknown."""
        return None if not self.workers else self.cpu_seconds / self.workers

    def plus(self, runs: int, what: str) -> "CostEstimate":
        """The estimate with ``runs`` more runs of the same cost (``what`` names them in :attr:`detail`)."""
        if not runs:
            return self
        detail = f"{self.detail}; " if self.detail else ""
        return CostEstimate(self.what, self.runs + runs, self.unit, self.seconds_per_run, self.overhead_s,
                            self.workers, self.resumed, f"{detail}including {runs} {what}")

    def message(self) -> str:
        """One line for the user, e.g. ``sweep: 24 runs to do (...); expected about 0.03 s per run, ...``."""
        done = f", {self.resumed} done before (resumed)" if self.resumed else ""
        detail = f" ({self.detail}{done})" if self.detail or done else ""
        head = f"{self.what}: {self.runs} {self.unit}{'s' if self.runs != 1 else ''} to do{detail}"
        if not self.runs:
            return head
        wall = self.wall_seconds
        on = (f", about {format_seconds(wall)} on {self.workers} worker{'s' if self.workers != 1 else ''}"
              if wall is not None and self.workers != 1 else "")
        return (f"{head}; expected about {self.seconds_per_run:.2g} s per {self.unit}, "
                f"{format_seconds(self.cpu_seconds)} of compute{on} (a rough estimate, good to a factor of about 3)")

    def to_dict(self) -> dict:
        """JSON-ready: the fields and the expected compute and elapsed times."""
        return {"runs": self.runs, "seconds_per_run": self.seconds_per_run, "overhead_s": self.overhead_s,
                "workers": self.workers, "resumed": self.resumed, "cpu_seconds": self.cpu_seconds,
                "wall_seconds": self.wall_seconds}


def sweep_cost(spec, *, tasks: int, runs: int, resumed: int, workers: int | None) -> CostEstimate:
    """Expected cost of the ``runs`` runs (``tasks`` tasks) of ``spec`` still to do.

    Parameters
    ----------
    spec : SweepSpec
    tasks, runs : int
        Tasks and runs left.
    resumed : int
        Runs kept from an interrupted run.
    workers : int or None
        Parallel workers (``None``: unknown).

    Returns
    -------
    CostEstimate
    """
    from ..library import resolve_model
    from ..loop import SAMPLERS
    from ..simulate import DEFAULT_MAX_STEP

    _builtin, _, loop, overrides = resolve_model(spec.model, spec.settings)
    present = loop.samplers.names
    max_step = float(spec.simulation.get("max_step", DEFAULT_MAX_STEP))
    per_run = []
    for pair in spec.tau_pairs:
        chosen = {n: v for n, v in zip(SAMPLERS, pair) if v is not None and n in present}
        taus = loop.taus(loop.param_values({**overrides, **loop.tau_overrides(chosen)}))
        samples = sum(spec.horizon / t for t in taus.values() if t > 0)
        per_run.append(SWEEP_RUN_S + SWEEP_STEP_S * spec.horizon / max_step + SWEEP_SAMPLE_S * samples)
    detail = (f"{len(spec.missions)} mission{'s' if len(spec.missions) != 1 else ''} x {len(spec.tau_pairs)} tau x "
              f"{spec.n_commanders} commander{'s' if spec.n_commanders != 1 else ''}, {tasks} task"
              f"{'s' if tasks != 1 else ''} to do")
    return CostEstimate("sweep", runs, "run", math.fsum(per_run) / len(per_run), SWEEP_TASK_S * tasks, workers,
                        resumed, detail)


def validation_cost(n_x: int, horizon: float, max_step: float, *, runs: int, resumed: int) -> CostEstimate:
    """Expected cost of ``runs`` arcs of a two-sampler validation (``n_x`` states, ``horizon`` s each)."""
    return CostEstimate("validation", runs, "arc", VALIDATION_STEP_S * n_x * horizon / max_step, 0.0, 1, resumed)


def linear_validation_cost(*, runs: int, resumed: int) -> CostEstimate:
    """Expected cost of ``runs`` arcs of a linear-loop validation."""
    return CostEstimate("validation", runs, "arc", LINEAR_ARC_S, 0.0, 1, resumed)
