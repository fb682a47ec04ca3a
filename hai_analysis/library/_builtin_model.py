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
    data_settings : tuple of str
        Fields of ``config_type`` that are data, not settings (e.g. the example's survivor positions): not
        settable with ``--set`` and not listed (:func:`settable_settings`).
    summary_text : callable, optional
        ``summary_text(summary) -> str``: what ``simulate`` prints after its own lines about the model's
        part of the run summary (``summary["model_facts"]``, from ``summary_extras``).
    figure_options : callable, optional
        ``figure_options(config) -> dict``: keyword arguments of
        :func:`~hai_analysis.reporting.run_figures` that come from the model (e.g. points to mark on the
        path figure).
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
    data_settings: tuple[str, ...] = ()
    summary_text: Callable | None = None
    figure_options: Callable | None = None

    def settable_settings(self, loop: ClosedLoop) -> list[str]:
        """Names of the settings of ``config_type`` that ``--set`` may change: its fields that are neither
        parameters of ``loop`` nor :attr:`data_settings`."""
        import dataclasses

        return [f.name for f in dataclasses.fields(self.config_type)
                if f.name not in loop.params and f.name not in self.data_settings]
