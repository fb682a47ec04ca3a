"""Numerical settings of the hybrid simulator."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from .._errors import ParameterError

__all__ = ["SimulationSettings", "INTEGRATORS", "FLOW_SOLVERS"]

#: Integrator plugins the simulator knows: CasADi's CVODES (variable step,
#: variable order) and CasADi's fixed-step explicit Runge-Kutta (``"rk"``).
INTEGRATORS = ("cvodes", "rk")
#: Linear multistep families of CVODES: Adams-Moulton (non-stiff, fewer
#: steps at tight tolerances) and BDF (stiff).
MULTISTEP_METHODS = ("adams", "bdf")

#: Relative tolerances below this are under the resolution of double
#: precision; CVODES then spends its step budget on rounding noise.
_MIN_RTOL = 1e-15

DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-14
DEFAULT_MAX_STEP = 0.01
DEFAULT_EVENT_TOL = 1e-12
DEFAULT_MAX_JUMPS = 100_000
DEFAULT_CHUNK_STEPS = 100
DEFAULT_RK_SUBSTEPS = 4
DEFAULT_MAX_NUM_STEPS = 100_000


def _positive_float(name: str, value: float, hint: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ParameterError(f"{name} must be a finite number > 0; got {value!r}. {hint}")
    return v


def _positive_int(name: str, value: int, minimum: int, hint: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be an integer; got {value!r}. {hint}")
    v = int(value)
    if v < minimum:
        raise ParameterError(f"{name} must be >= {minimum}; got {v}. {hint}")
    return v


@dataclass(frozen=True)
class SimulationSettings:
    """How :func:`~hai_analysis.simulate.simulate` integrates a hybrid system.

    Parameters
    ----------
    integrator : {"cvodes", "rk"}
        ``"cvodes"`` (default): SUNDIALS CVODES through CasADi, variable step
        and order, error-controlled by ``rtol``/``atol``.  ``"rk"``: CasADi's
        fixed-step explicit Runge-Kutta (4th order) with ``rk_substeps`` steps
        per grid interval; a fallback with no error control.
    rtol, atol : float
        Relative and absolute tolerances of CVODES (ignored by ``"rk"``).
    max_step : float
        Spacing of the time grid on which guards and flow margins are
        sampled.  An excursion of a guard into ``d >= 0`` that starts and ends
        between two grid points is not seen, so keep it below the shortest
        time a guard can stay positive.
    event_tol : float
        Width of the time bracket at which event location stops; the jump is
        taken at the right end of the bracket (where the guard is ``>= 0``).
    max_jumps : int
        After this many jumps, the next due jump ends the simulation with
        ``MAX_JUMPS`` (so a trajectory holds at most ``max_jumps`` jumps).
    chunk_steps : int
        Grid points integrated by one call of the compiled integrator.
    rk_substeps : int
        Runge-Kutta steps per grid interval (``"rk"`` only).
    max_num_steps : int
        Internal CVODES steps allowed per integrator call.
    event_location : {"dense", "reintegrate"}
        How an event is located in its grid interval: ``"dense"`` (default)
        on the cubic Hermite interpolant of the state, then one integration
        to the crossing and a Newton check; ``"reintegrate"`` (the reference)
        by Illinois iteration re-integrating from the grid point, 6–16
        integrations per event.  Both stop within ``event_tol``.
    multistep : {"adams", "bdf"}
        CVODES method family.  ``"adams"`` (default) needs about half the
        steps of BDF on the non-stiff loops of this toolkit at the same
        tolerance; use ``"bdf"`` for stiff dynamics (fast and slow time
        scales), where Adams is forced into tiny steps.
    flow_solver : {"auto", "integrate", "exact"}
        How the flow between grid points is computed.  ``"auto"`` (default):
        exactly, by matrix exponentials, when the flow is affine in the state
        with constant or sinusoidal forcing (``x' = A(p) x + b(p) + B(p) z(t)``,
        ``z`` sines and cosines of ``w(p) t + phi(p)``, see
        :mod:`hai_analysis.simulate._exact`) and its augmented matrix has at
        most ``EXACT_AUTO_MAX_DIMENSION`` (48) rows, by the integrator otherwise;
        ``"integrate"``: always by the integrator (``integrator``, ``rtol``,
        ... apply); ``"exact"``: always exactly, and a system that does not
        qualify raises :class:`~hai_analysis.ParameterError` naming why.  On
        the exact path the integrator options are not used; grid, screening
        and event location are unchanged.  The arc records the choice in
        :attr:`HybridTrajectory.flow_solver` (``"exact"`` or ``"integrated"``).

    Examples
    --------
    >>> SimulationSettings(max_step=0.005).integrator
    'cvodes'
    >>> SimulationSettings(integrator="euler")
    Traceback (most recent call last):
    ...
    hai_analysis._errors.ParameterError: integrator must be one of 'cvodes', 'rk'; got 'euler'
    """

    integrator: str = "cvodes"
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    max_step: float = DEFAULT_MAX_STEP
    event_tol: float = DEFAULT_EVENT_TOL
    max_jumps: int = DEFAULT_MAX_JUMPS
    chunk_steps: int = DEFAULT_CHUNK_STEPS
    rk_substeps: int = DEFAULT_RK_SUBSTEPS
    max_num_steps: int = DEFAULT_MAX_NUM_STEPS
    multistep: str = "adams"
    # ---- simulation engine options (engine block; validated by _check_engine_options) ----
    event_location: str = "dense"
    flow_solver: str = "auto"
    # ---- end of the engine block ----

    def __post_init__(self) -> None:
        _check_engine_options(self)
        if self.integrator not in INTEGRATORS:
            raise ParameterError(
                f"integrator must be one of {', '.join(repr(i) for i in INTEGRATORS)}; got {self.integrator!r}"
            )
        if self.multistep not in MULTISTEP_METHODS:
            raise ParameterError(
                f"multistep must be one of {', '.join(repr(m) for m in MULTISTEP_METHODS)}; got {self.multistep!r}"
            )
        tol_hint = "Typical values are 1e-12 to 1e-6."
        for name in ("rtol", "atol"):
            object.__setattr__(self, name, _positive_float(name, getattr(self, name), tol_hint))
        if self.rtol < _MIN_RTOL:
            raise ParameterError(
                f"rtol={self.rtol:g} is below double-precision resolution; use rtol >= {_MIN_RTOL:g}"
            )
        object.__setattr__(
            self, "max_step", _positive_float("max_step", self.max_step, "It is the guard sampling interval.")
        )
        object.__setattr__(
            self,
            "event_tol",
            _positive_float("event_tol", self.event_tol, "It is the time tolerance of event location."),
        )
        if self.event_tol >= self.max_step:
            raise ParameterError(
                f"event_tol={self.event_tol:g} must be smaller than max_step={self.max_step:g}; "
                "event location refines a bracket of one grid interval"
            )
        int_hint = "Pass a positive integer."
        object.__setattr__(self, "max_jumps", _positive_int("max_jumps", self.max_jumps, 0, int_hint))
        object.__setattr__(self, "chunk_steps", _positive_int("chunk_steps", self.chunk_steps, 1, int_hint))
        object.__setattr__(self, "rk_substeps", _positive_int("rk_substeps", self.rk_substeps, 1, int_hint))
        object.__setattr__(
            self, "max_num_steps", _positive_int("max_num_steps", self.max_num_steps, 1, int_hint)
        )


# ---------------------------------------------------------------- engine block
#: Event locators (see hai_analysis.simulate._events).
EVENT_LOCATIONS = ("dense", "reintegrate")
#: Flow solvers (see hai_analysis.simulate._exact): exact where the system qualifies, always the
#: integrator, always exact.
FLOW_SOLVERS = ("auto", "integrate", "exact")


def _check_engine_options(settings: "SimulationSettings") -> None:
    """Validate the simulation-engine options of ``settings``."""
    if settings.event_location not in EVENT_LOCATIONS:
        raise ParameterError(
            f"event_location must be one of {', '.join(repr(e) for e in EVENT_LOCATIONS)}; "
            f"got {settings.event_location!r}"
        )
    if settings.flow_solver not in FLOW_SOLVERS:
        raise ParameterError(
            f"flow_solver must be one of {', '.join(repr(f) for f in FLOW_SOLVERS)}; got {settings.flow_solver!r}"
        )
# ------------------------------------------------------------ end engine block
