"""The result of a simulation: a hybrid arc with its sample log."""

from __future__ import annotations

import enum
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._atomic import atomic_write
from .._errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["TerminationCause", "HybridTrajectory"]

#: Format version written by :meth:`HybridTrajectory.save`.
FILE_FORMAT_VERSION = 1
#: Values of :attr:`HybridTrajectory.flow_solver`: not recorded (a hand-built arc), the exact
#: discretisation of an affine flow, the integrator.
FLOW_SOLVERS_RECORDED = ("", "exact", "integrated")
#: Relative slack when counting periodic samples, so that a horizon of
#: exactly ``k * period`` (up to rounding) counts ``k`` samples.
_PERIOD_COUNT_SLACK = 1e-9

_ARRAY_FIELDS = (
    "t", "j", "x", "y", "params",
    "sample_component", "sample_t", "sample_j", "sample_x_before", "sample_x_after",
)  # fmt: skip


class TerminationCause(enum.Enum):
    """Why a simulation ended; each member carries a message with the fix.

    Examples
    --------
    >>> TerminationCause.MAX_JUMPS.message
    'the maximum number of jumps was reached; raise SimulationSettings.max_jumps or look for Zeno behaviour'
    """

    END_OF_HORIZON = "the end of the time span was reached"
    MAX_JUMPS = (
        "the maximum number of jumps was reached; raise SimulationSettings.max_jumps or look for Zeno behaviour"
    )
    NON_FINITE_STATE = (
        "the state became non-finite (inf or nan), e.g. a finite escape time; shorten the time span "
        "or check the flow map"
    )
    LEFT_FLOW_SET = (
        "the state left the flow set C without being in the jump set D; check that C ∪ D covers the "
        "reachable states (closed sets, no gap at the boundary)"
    )
    STEP_FAILURE = (
        "the integrator failed (too much work, error test or convergence failures), often near a finite "
        "escape time or for stiff dynamics; try integrator='cvodes', looser rtol/atol or a larger max_num_steps"
    )

    @property
    def message(self) -> str:
        """Human-readable description of the cause and what to do about it."""
        return str(self.value)


def _frozen(a: Any, dtype: Any, ndim: int) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    if ndim == 2 and arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 0)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class HybridTrajectory:
    """A hybrid arc ``(t, j) -> x`` with outputs and the log of every jump.

    At a jump the arc holds both points ``(t, j)`` and ``(t, j + 1)`` (as in
    HyEQ), so ``t`` is non-decreasing and ``j`` steps by one at each jump.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Ordinary time of each point.
    j : numpy.ndarray of int, shape (N,)
        Jump counter of each point.
    x : numpy.ndarray, shape (N, n_x)
        States.
    y : numpy.ndarray, shape (N, n_y), or None
        Outputs (``n_y = 0`` when the system has none).  ``None`` with an
        ``output_fn``: evaluated on first access (the simulator's default,
        so that a run pays for outputs only when they are read).
    state_names, output_names, param_names : tuple of str
        Names of the columns of ``x``, ``y`` and of ``params``.
    params : numpy.ndarray
        Parameter vector used.
    component_names : tuple of str
        Names of the jump components, indexed by ``sample_component``.
    sample_component : numpy.ndarray of int, shape (M,)
        Index of the component that jumped, one row per jump.
    sample_t, sample_j : numpy.ndarray, shape (M,)
        Time and jump counter *before* each jump.
    sample_x_before, sample_x_after : numpy.ndarray, shape (M, n_x)
        State just before and just after each jump.
    termination : TerminationCause
        Why the simulation ended.
    message : str
        Human-readable account of the end.
    system_name : str
        Name of the simulated system.
    flow_solver : {"", "exact", "integrated"}
        How the simulator computed the flow between samples: ``"exact"``
        (matrix exponentials of an affine, time-invariant flow, see
        ``SimulationSettings.flow_solver``) or ``"integrated"`` (the
        integrator); ``""``: not recorded (an arc built by hand).  Saved with
        the arc; a file written before the field existed loads as
        ``"integrated"`` (the only solver of that time).
    output_fn : OutputEvaluator, optional
        Evaluates the outputs when ``y`` is ``None``
        (:class:`~hai_analysis.simulate._outputs.OutputEvaluator`: an object
        with ``evaluate(t, x, p, column=None)``); not saved and not compared.

    Examples
    --------
    Usually returned by :func:`~hai_analysis.simulate.simulate`; by hand, a
    timer sampled once at ``t = 1``:

    >>> traj = HybridTrajectory(
    ...     t=[0, 1, 1, 2], j=[0, 0, 1, 1], x=[[0], [1], [0], [1]], y=[], state_names=("tau",),
    ...     component_names=("sampler",), sample_component=[0], sample_t=[1.0], sample_j=[0],
    ...     sample_x_before=[[1.0]], sample_x_after=[[0.0]])
    >>> traj.sample_count("sampler"), traj.periodic_sample_count(0.5)
    (1, 4)
    >>> traj.to_pandas().shape
    (4, 3)
    """

    t: np.ndarray
    j: np.ndarray
    x: np.ndarray
    y: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...] = ()
    param_names: tuple[str, ...] = ()
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    component_names: tuple[str, ...] = ()
    sample_component: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    sample_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sample_j: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    sample_x_before: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    sample_x_after: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    termination: TerminationCause = TerminationCause.END_OF_HORIZON
    message: str = ""
    system_name: str = ""
    flow_solver: str = ""
    output_fn: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        lazy = self.y is None and self.output_fn is not None and len(self.output_names) > 0
        if self.y is None:
            object.__setattr__(self, "y", np.zeros((np.size(self.t), len(self.output_names))))
        for name in ("state_names", "output_names", "param_names", "component_names"):
            object.__setattr__(self, name, tuple(str(s) for s in getattr(self, name)))
        n_x = len(self.state_names)
        ints = {"j", "sample_component", "sample_j"}
        for name in _ARRAY_FIELDS:
            ndim = 2 if name in ("x", "y", "sample_x_before", "sample_x_after") else 1
            object.__setattr__(self, name, _frozen(getattr(self, name), int if name in ints else float, ndim))
        if self.sample_x_before.size == 0:
            object.__setattr__(self, "sample_x_before", _frozen(np.zeros((0, n_x)), float, 2))
            object.__setattr__(self, "sample_x_after", _frozen(np.zeros((0, n_x)), float, 2))
        if self.y.size == 0:
            object.__setattr__(self, "y", _frozen(np.zeros((self.t.size, len(self.output_names))), float, 2))
        n = self.t.size
        if self.j.shape != (n,) or self.x.shape != (n, n_x) or self.y.shape != (n, len(self.output_names)):
            raise ParameterError(
                f"inconsistent trajectory arrays: t{self.t.shape}, j{self.j.shape}, x{self.x.shape}, "
                f"y{self.y.shape} for {n_x} states and {len(self.output_names)} outputs"
            )
        if self.flow_solver not in FLOW_SOLVERS_RECORDED:
            known = ", ".join(repr(f) for f in FLOW_SOLVERS_RECORDED)
            raise ParameterError(f"flow_solver must be one of {known}; got {self.flow_solver!r}")
        if not isinstance(self.termination, TerminationCause):
            object.__setattr__(self, "termination", TerminationCause[str(self.termination)])
        if lazy:
            object.__delattr__(self, "y")  # evaluated by __getattr__ on first access

    def __getattr__(self, name: str) -> Any:
        # only called when normal lookup fails: the lazy outputs
        if name != "y" or "output_fn" not in self.__dict__:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        y = _frozen(self.output_fn.evaluate(self.t, self.x, self.params), float, 2)
        object.__setattr__(self, "y", y)
        return y

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k != "_columns"}
        state["y"], state["output_fn"] = self.y, None
        return state

    def _outputs_pending(self) -> bool:
        return "y" not in self.__dict__ and self.output_fn is not None

    def outputs_at(self, index: Any) -> np.ndarray:
        """Outputs at the arc points selected by ``index`` (a mask, indices or a slice) only.

        Unlike :attr:`y`, this evaluates the outputs on the selected points
        and nothing else (e.g. ``traj.outputs_at(traj.t >= 30)``).

        Returns
        -------
        numpy.ndarray, shape (k, n_y)
        """
        if not self._outputs_pending():
            return np.array(self.y[index])
        return self.output_fn.evaluate(self.t[index], self.x[index], self.params)

    # ------------------------------------------------------------------ access
    @property
    def success(self) -> bool:
        """``True`` when the simulation reached the end of the time span."""
        return self.termination is TerminationCause.END_OF_HORIZON

    @property
    def n_jumps(self) -> int:
        """Number of jumps taken."""
        return int(self.sample_t.size)

    @property
    def duration(self) -> float:
        """Ordinary time covered, ``t[-1] - t[0]``."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @staticmethod
    def _index(names: tuple[str, ...], name: str, what: str) -> int:
        if name not in names:
            raise ParameterError(f"'{name}' is not {what}; known: {', '.join(names) or '(none)'}")
        return names.index(name)

    def state(self, name: str) -> np.ndarray:
        """Column of ``x`` of the state called ``name``.

        Examples
        --------
        >>> traj.state("h")  # doctest: +SKIP
        """
        return self.x[:, self._index(self.state_names, name, "a state")]

    def output(self, name: str) -> np.ndarray:
        """Column of ``y`` of the output called ``name``.

        Before :attr:`y` is read, only this output is evaluated (and kept).
        """
        k = self._index(self.output_names, name, "an output")
        if not self._outputs_pending():
            return self.y[:, k]
        columns = self.__dict__.setdefault("_columns", {})
        if k not in columns:
            columns[k] = _frozen(self.output_fn.evaluate(self.t, self.x, self.params, column=k), float, 1)
        return columns[k]

    def _component_index(self, component: int | str) -> int:
        if isinstance(component, str):
            return self._index(self.component_names, component, "a jump component")
        k = int(component)
        if not 0 <= k < len(self.component_names):
            raise ParameterError(f"jump component index {k} is out of range 0..{len(self.component_names) - 1}")
        return k

    def sample_times(self, component: int | str) -> np.ndarray:
        """Times at which ``component`` (index or name) jumped.

        Examples
        --------
        >>> traj.sample_times("plant")  # doctest: +SKIP
        """
        return self.sample_t[self.sample_component == self._component_index(component)]

    def sample_count(self, component: int | str | None = None) -> int:
        """Number of jumps of ``component``; ``None`` counts every jump."""
        if component is None:
            return self.n_jumps
        return int(self.sample_times(component).size)

    def periodic_sample_count(self, period: float) -> int:
        """Samples a periodic sampler with ``period`` would take over the same horizon.

        The periodic sampler is taken to start with its timer at zero at
        ``t[0]``, so it samples at ``t[0] + k * period`` for ``k = 1, 2, ...``
        up to ``t[-1]``; compare with :meth:`sample_count` to quantify the
        attention an event-triggered sampler frees.

        Examples
        --------
        >>> traj.periodic_sample_count(0.1) - traj.sample_count("commander")  # doctest: +SKIP
        """
        period = float(period)
        if not np.isfinite(period) or period <= 0:
            raise ParameterError(f"period must be a finite number > 0; got {period!r}")
        return int(np.floor(self.duration / period * (1.0 + _PERIOD_COUNT_SLACK)))

    # ------------------------------------------------------------------ tables
    def to_pandas(self) -> "pd.DataFrame":
        """The arc as a DataFrame with columns ``t``, ``j``, states, outputs."""
        import pandas as pd

        data: dict[str, np.ndarray] = {"t": self.t, "j": self.j}
        data.update({name: self.x[:, i] for i, name in enumerate(self.state_names)})
        data.update({name: self.y[:, i] for i, name in enumerate(self.output_names)})
        return pd.DataFrame(data)

    def samples_to_pandas(self) -> "pd.DataFrame":
        """The sample log: ``t``, ``j``, ``component``, ``component_name``, ``<state>_before``, ``<state>_after``."""
        import pandas as pd

        names = np.array(self.component_names, dtype=object)
        data: dict[str, Any] = {
            "t": self.sample_t,
            "j": self.sample_j,
            "component": self.sample_component,
            "component_name": names[self.sample_component] if self.n_jumps else np.zeros(0, dtype=object),
        }
        data.update({f"{n}_before": self.sample_x_before[:, i] for i, n in enumerate(self.state_names)})
        data.update({f"{n}_after": self.sample_x_after[:, i] for i, n in enumerate(self.state_names)})
        return pd.DataFrame(data)

    # ---------------------------------------------------------------- storage
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the trajectory to ``path`` (``.npz`` with JSON metadata), atomically.

        The file is written to a temporary file in the same folder and moved
        into place with :func:`os.replace`, so a reader never sees a partial file.

        Examples
        --------
        >>> traj.save("run.npz"); HybridTrajectory.load("run.npz")  # doctest: +SKIP
        """
        meta = {
            "format_version": FILE_FORMAT_VERSION,
            "state_names": list(self.state_names),
            "output_names": list(self.output_names),
            "param_names": list(self.param_names),
            "component_names": list(self.component_names),
            "termination": self.termination.name,
            "message": self.message,
            "system_name": self.system_name,
            "flow_solver": self.flow_solver,
        }
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        return atomic_write(path, lambda fh: np.savez(fh, metadata=np.array(json.dumps(meta)), **arrays))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "HybridTrajectory":
        """Read a trajectory written by :meth:`save` (no pickles are loaded)."""
        with np.load(Path(path), allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"]))
            if meta.get("format_version") != FILE_FORMAT_VERSION:
                raise ParameterError(
                    f"{path} has trajectory format {meta.get('format_version')!r}; "
                    f"this version reads format {FILE_FORMAT_VERSION}"
                )
            arrays = {name: np.array(data[name]) for name in _ARRAY_FIELDS}
        meta.pop("format_version")
        meta.setdefault("flow_solver", "integrated")  # written before the field: the integrator was the only solver
        meta["termination"] = TerminationCause[meta["termination"]]
        return cls(**arrays, **meta)

    # ---------------------------------------------------------------- plotting
    def plot(self, names: list[str] | tuple[str, ...] | None = None, ax: Any = None) -> list[Any]:
        """Plot states and/or outputs against ``t``, broken at the jumps.

        Parameters
        ----------
        names : sequence of str, optional
            State or output names; default: every state.
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; default: a new figure.

        Returns
        -------
        list of matplotlib.lines.Line2D
            One line per name.

        Examples
        --------
        >>> lines = traj.plot(["h"])  # doctest: +SKIP
        """
        from ._plot import plot_arc

        return plot_arc(self, names, ax)

    def plot_samples(self, ax: Any = None) -> list[Any]:
        """Draw the jump instants of each component as event lines.

        Returns
        -------
        list of matplotlib.collections.EventCollection
            One collection per jump component.
        """
        from ._plot import plot_samples

        return plot_samples(self, ax)
