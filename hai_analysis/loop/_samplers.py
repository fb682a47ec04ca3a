"""The record of a closed loop's event-triggered samplers.

Every layer above :mod:`hai_analysis.loop` reads sampler facts from
:attr:`ClosedLoop.samplers <hai_analysis.loop.ClosedLoop.samplers>` instead
of spelling names: which parameter holds ``tau_i`` (a model may call it
``h_p``), which state is the timer, which compiled Functions are the jump
map, the trigger functions and the sampling error, and which block the
sampler closes (the paper's plant block ``q_p`` or commander block ``q_c``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .._errors import ParameterError

__all__ = ["Sampler", "SamplerSet"]


@dataclass(frozen=True)
class Sampler:
    """One event-triggered sampler.

    Attributes
    ----------
    name : str
        ``"plant"`` (sampler 1, the system status interface) or
        ``"commander"`` (sampler 2, the commander intervention interface);
        also the name of its jump component in the hybrid system.
    tau : str
        Name of the model parameter holding the minimum inter-sample time.
    timer : str
        Name of the timer state (``eta_p`` or ``eta_c``).
    jump : str
        Key of the jump map in ``ClosedLoop.functions`` (``G1`` or ``G2``).
    V, W : str
        Keys of the trigger functions in ``ClosedLoop.functions``.
    error : str
        Key of the sampling error in ``ClosedLoop.functions`` (``e_m`` or ``e_u``).
    index : int
        Index of the jump component in ``ClosedLoop.hybrid.jumps``.
    """

    name: str
    tau: str
    timer: str
    jump: str
    V: str
    W: str
    error: str
    index: int


class SamplerSet(tuple):
    """The samplers of a loop, in jump-component order, with look-ups by name.

    Examples
    --------
    >>> s = SamplerSet([Sampler("plant", "h_p", "eta_p", "G1", "V_p", "W_p", "e_m", 0)])
    >>> s["plant"].tau, s.names, s.tau_overrides({"plant": 0.2})
    ('h_p', ('plant',), {'h_p': 0.2})
    """

    def __new__(cls, items: Sequence[Sampler] = ()):
        return super().__new__(cls, tuple(items))

    @property
    def names(self) -> tuple[str, ...]:
        """Sampler names in order."""
        return tuple(s.name for s in self)

    @property
    def tau_names(self) -> tuple[str, ...]:
        """Names of the tau parameters, in sampler order."""
        return tuple(s.tau for s in self)

    def __getitem__(self, key):
        if isinstance(key, str):
            for s in self:
                if s.name == key:
                    return s
            raise ParameterError(f"no sampler {key!r}; this loop has {', '.join(self.names) or 'none'}")
        return super().__getitem__(key)

    def __contains__(self, key) -> bool:
        if isinstance(key, str):
            return key in self.names
        return super().__contains__(key)

    def tau_overrides(self, taus: Mapping[str, float] | float) -> dict[str, float]:
        """Parameter overrides ``{tau parameter: value}`` from ``{sampler name: value}``.

        A single number sets every sampler's tau.
        """
        if not isinstance(taus, Mapping):
            return {s.tau: float(taus) for s in self}
        return {self[k].tau: float(v) for k, v in taus.items()}

    def taus(self, param_names: Sequence[str], params) -> dict[str, float]:
        """``{sampler name: tau value}`` read from a parameter vector."""
        p = np.asarray(params, dtype=float).ravel()
        return {s.name: float(p[list(param_names).index(s.tau)]) for s in self}
