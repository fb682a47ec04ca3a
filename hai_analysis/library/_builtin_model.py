"""What a ready model is: how to build it, start its missions, and the hooks the layers above read."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

from ..loop import ClosedLoop

__all__ = ["BuiltinModel"]


@dataclass(frozen=True)
class BuiltinModel:
    """A ready model: how to build it, how to start its missions, and its hooks.

    Every layer above the library reads model-specific knowledge from these
    hooks, never from a model's name.

    Attributes
    ----------
    name, description : str
    config_type : type
        Frozen dataclass of structural settings (with ``with_overrides``).
    build : callable
        ``build(config) -> ClosedLoop``.
    initial_state : callable
        ``initial_state(loop, mission, params) -> z0``.
    missions : tuple of str
        Named initial conditions.
    convergence : callable, optional
        ``convergence(loop, params) -> (criterion, threshold, metric name)``
        with ``criterion(traj, z0) -> (converged, metric)``: what "the loop
        converged" means in sweeps and boundaries.  ``None``: distance of the
        non-timer states to the loop's operating point.
    summary_extras : callable, optional
        ``summary_extras(loop, traj, params) -> dict`` added to a run summary
        under the model's name.
    certification : callable, optional
        ``certification(config, params, options) -> CertificationProblem``:
        the problem (manifold, hooks) the certificate is about; ``None``: the
        general pipeline's defaults (an equilibrium found by Newton, dense
        blocks, interval remainder bounds).
    certify_options : tuple of str
        Names of the options ``certification`` accepts (e.g. ``manifold``).
    legacy_options : mapping
        Option values a certificate's record means when it lacks the key (it
        was made before the option existed), applied when rebuilding it.
    certifiable : str
        What can be certified about the model (listed by ``models --json``).
    """

    name: str
    description: str
    config_type: type
    build: Callable[[object], ClosedLoop]
    initial_state: Callable[[ClosedLoop, str, object], object]
    missions: tuple[str, ...]
    convergence: Callable | None = None
    summary_extras: Callable | None = None
    certification: Callable | None = None
    certify_options: tuple[str, ...] = ()
    certifiable: str = ""
    legacy_options: Mapping = field(default_factory=dict)
