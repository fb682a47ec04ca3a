"""Timer gates of the event function, read off the structure of guards and margins.

A sampler with a minimum inter-sample time has a guard of the form

    d_k = min(eta - tau, ...)        (D_k within {eta >= tau})

and, symmetrically, a flow margin ``c = max(tau - eta, ...)``: the guard
cannot hold, and the margin cannot fail, while the timer ``eta`` (a state)
is below ``tau`` (a parameter or a constant).  :func:`timer_gates` finds, for
every term of ``psi = max(d_1, ..., d_m, -c_1, ..., -c_r)``, such a bound
``term <= x[i] - p[j]`` (or ``x[i] - constant``) in the SX graph; if every term
has one, the terms sharing a timer form a *group* that is closed (all its
terms ``< 0``) while that timer is below its threshold.  The simulator
screens each grid point with the terms of the open groups only (a
Function compiled per set of open groups) and skips points where every
group is closed: a point is an event (``psi >= 0``) exactly when some open
term is ``>= 0``.  The bound is read from the expression itself
(``min(a, b) <= a``), so it holds exactly; a system without this structure
simply gets no gates.  :class:`~hai_analysis.simulate.HybridSystem` declares
no timers, so this is how "guards only where a timer has expired" is known.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._system import HybridSystem

__all__ = ["TimerGates", "group_masks", "subset_terms", "timer_gates"]

#: Depth of nested min (guards) / max (margins) searched for a timer term.
_MAX_DEPTH = 8
#: At most this many gate groups (2**n - 1 screening Functions are compiled).
MAX_GATE_GROUPS = 4


@dataclass(frozen=True)
class TimerGates:
    """Groups of terms of ``psi``, each closed (all its terms ``< 0``) while its timer is below its threshold.

    Attributes
    ----------
    state : numpy.ndarray of int
        Index of the timer of each group.
    param : numpy.ndarray of int
        Index of its threshold parameter (``-1``: a constant).
    constant : numpy.ndarray
        The constant threshold where ``param == -1``.
    term_group : numpy.ndarray of int
        The group of each term of ``psi`` (guards in listed order, then margins).
    """

    state: np.ndarray
    param: np.ndarray
    constant: np.ndarray
    term_group: np.ndarray

    @property
    def n_groups(self) -> int:
        """Number of gate groups."""
        return int(self.state.size)

    def open_groups(self, xs: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``(N, n_groups)`` mask: where each group's timer reached its threshold (its terms may be ``>= 0``)."""
        threshold = self.constant.copy()
        uses_p = self.param >= 0
        threshold[uses_p] = p[self.param[uses_p]]
        return xs[:, self.state] >= threshold


def subset_terms(terms: list, gates: TimerGates | None, mask: tuple[bool, ...]) -> list:
    """The terms of ``psi`` whose group is open in ``mask`` (every term without gates)."""
    if gates is None:
        return list(terms)
    return [term for term, g in zip(terms, gates.term_group) if mask[g]]


def group_masks(gates: TimerGates | None) -> list[tuple[bool, ...]]:
    """Every non-empty set of open groups (``[(True,)]`` without gates)."""
    n = 1 if gates is None else gates.n_groups
    return [tuple(bool(code >> g & 1) for g in range(n)) for code in range(1, 1 << n)]


def _index(elem: ca.SX, symbols: ca.SX) -> int:
    for i in range(symbols.numel()):
        if ca.is_equal(elem, symbols[i]):
            return i
    return -1


def _timer_term(e: ca.SX, x: ca.SX, p: ca.SX, op: int, sign: int, depth: int) -> tuple[int, int, float] | None:
    """A term ``x[i] - q`` (``sign = 1``) or ``q - x[i]`` (``sign = -1``) bounding ``e`` through nested ``op``."""
    if e.is_op(ca.OP_SUB):
        a, b = (e.dep(0), e.dep(1)) if sign > 0 else (e.dep(1), e.dep(0))
        i = _index(a, x) if a.is_symbolic() else -1
        if i >= 0:
            if b.is_symbolic():
                j = _index(b, p)
                if j >= 0:
                    return i, j, 0.0
            elif b.is_constant():
                return i, -1, float(ca.evalf(b))
    if depth < _MAX_DEPTH and e.is_op(op):
        for k in range(e.n_dep()):
            found = _timer_term(e.dep(k), x, p, op, sign, depth + 1)
            if found is not None:
                return found
    return None


def timer_gates(system: HybridSystem) -> TimerGates | None:
    """The timer gates of ``system``, or ``None`` when some term of ``psi`` has none.

    Examples
    --------
    >>> timer_gates(loop.hybrid).state        # doctest: +SKIP
    array([45, 46])
    """
    if not system.jumps:
        return None
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", system.n_x), ca.SX.sym("p", system.n_p)
    try:
        terms = [(jc.guard(t, x, p), ca.OP_FMIN, 1) for jc in system.jumps]
        if system.flow_margin is not None:
            c = ca.reshape(system.flow_margin(t, x, p), -1, 1)
            terms += [(c[r], ca.OP_FMAX, -1) for r in range(c.numel())]
    except (RuntimeError, NotImplementedError, TypeError):
        return None  # not expandable to SX: no structure to read
    found = [_timer_term(e, x, p, op, sign, 0) for e, op, sign in terms]
    if any(f is None for f in found):
        return None
    keys = list(dict.fromkeys(found))
    if len(keys) > MAX_GATE_GROUPS:
        return None
    return TimerGates(
        state=np.array([k[0] for k in keys], dtype=int),
        param=np.array([k[1] for k in keys], dtype=int),
        constant=np.array([k[2] for k in keys], dtype=float),
        term_group=np.array([keys.index(f) for f in found], dtype=int),
    )
