"""Validation by simulation: sweeps over missions, tau grids and commander populations on Dask,
and empirical stability boundaries; validation of certificates on simulated arcs.

Sweeps: :class:`SweepSpec` (a TOML file of data) -> :func:`run_sweep` ->
:class:`SweepResult` (a Parquet table with summaries and figures).
Boundaries: a system + initial states -> :func:`empirical_boundary` ->
:class:`BoundaryResult`.  See ``docs/sweeps.md``.
"""

from ._boundary import (
    BOUNDARY_GRID_POINTS,
    DECAY_FRACTION,
    EQUILIBRIUM_TOL,
    BoundaryResult,
    empirical_boundary,
    equilibrium_convergence,
    model_convergence,
    norm_decays,
)
from ._cert_validation import PATTERNS, U_TOL, falsify_certificate, validate_certificate
from ._linear_validation import validate_linear_certificate
from ._validate_any import validate_any, validation_parts
from ._arc_parts import ArcParts
from ._cost import CostEstimate
from ._outdir import PartFileWarning
from ._sweep import DEFAULT_LOCAL_MODE, LOCAL_MODES, run_sweep
from ._validation_report import ArcResult, ValidationReport
from ._sweep_plots import plot_convergence, plot_samples_saved
from ._sweep_result import SweepResult
from ._sweep_runs import COLUMNS, TAU_COLUMNS, settle_time
from ._sweep_spec import DISTRIBUTIONS, Distribution, SweepSpec, SweepSpecError
from ._outdir import EXIT_INTERRUPTED, folder_lock, remove_if_empty, remove_parts
from ._sweep import parts_dir_of
from ._sweep_runs import chunk_plan
from ._arc_parts import ARC_BATCH
from ._cert_validation import VALIDATION_HORIZON

__all__ = [
    "PATTERNS",
    "U_TOL",
    "ArcResult",
    "ValidationReport",
    "falsify_certificate",
    "validate_certificate",
    "validate_linear_certificate",
    "validate_any",
    "validation_parts",
    "ArcParts",
    "CostEstimate",
    "PartFileWarning",
    "BOUNDARY_GRID_POINTS",
    "DECAY_FRACTION",
    "EQUILIBRIUM_TOL",
    "BoundaryResult",
    "empirical_boundary",
    "equilibrium_convergence",
    "model_convergence",
    "norm_decays",
    "DEFAULT_LOCAL_MODE",
    "LOCAL_MODES",
    "run_sweep",
    "plot_convergence",
    "plot_samples_saved",
    "SweepResult",
    "COLUMNS",
    "TAU_COLUMNS",
    "settle_time",
    "DISTRIBUTIONS",
    "Distribution",
    "SweepSpec",
    "SweepSpecError", "EXIT_INTERRUPTED", "folder_lock", "remove_if_empty", "remove_parts", "parts_dir_of", "chunk_plan", "ARC_BATCH", "VALIDATION_HORIZON",
]
