"""Exact discretisation of flows that are affine in the state and do not depend on time.

For a flow ``x' = f(t, x, p) = A(p) x + b(p)`` the state after a time ``s``
is known in closed form (the matrix exponential of the augmented matrix):

    [x(t + s); 1] = expm(s M) [x(t); 1],     M = [[A(p), b(p)], [0, 0]],

so the simulator's two flow primitives need no integrator: the chunk
(states at ``t + h * grid``) applies the propagators ``expm(h g_k M)`` of
the grid points ``g_k`` to the chunk's start point (each computed directly,
not by repeated multiplication, so the error stays at rounding level), and
the point flow of event location applies ``expm(tau M)``.

:func:`affine_flow` decides once per system, symbolically, whether its flow
qualifies: the flow is expanded to an SX graph (an MX graph that cannot be
expanded does not qualify), its Jacobian ``J = df/dx`` must depend neither on
``x`` nor on ``t``, ``f(t, 0, p)`` must not depend on ``t``, and no
piecewise-constant operation (``floor``, ``sign``, a comparison, the
condition of an ``if_else``, ...) may take ``t`` or ``x`` as an argument:
such an operation has a zero Jacobian, but it is not affine.  The test is
structural, so it can only err on the safe side: an affine flow written in a
way CasADi does not simplify (``(x + 1)**2 - x**2``) is integrated.

:class:`ExactFlow` evaluates the propagators and caches them per
``(M, h)`` in a small LRU (chunks mostly have the same length, so a mission
computes its grid propagators once); it is not thread safe, so each
simulator keeps one per thread.  :func:`expm` is the matrix exponential:
Higham's scaling and squaring with Padé approximants, on numpy alone
(``scipy.linalg.expm`` calls a BLAS that, on a loaded machine, was measured
spending 8 ms on a 13-by-13 matrix against 20 µs with one BLAS thread).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._system import HybridSystem

__all__ = ["AffineFlow", "ExactFlow", "affine_flow", "expm", "PROPAGATOR_CACHE"]

#: Propagator sets kept by one :class:`ExactFlow` (least recently used dropped first); twice the
#: largest batch block, so that a batch of missions with different matrices does not thrash.
PROPAGATOR_CACHE = 128
#: Point propagators kept (event location asks for a new ``tau`` almost every time).
POINT_CACHE = 16
#: Operations whose derivative is zero but which are not constant: piecewise constant in the
#: listed arguments (``None``: every argument).  ``if_else(c, a, b)`` is built from
#: ``if_else_zero(c, a)``, whose condition is its first argument; ``copysign(a, b)`` takes the sign of ``b``.
_DISCRETE_OPS = {op: None for op in (ca.OP_FLOOR, ca.OP_CEIL, ca.OP_SIGN, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE,
                                     ca.OP_NOT, ca.OP_AND, ca.OP_OR, ca.OP_FMOD, ca.OP_REMAINDER)}
_DISCRETE_OPS.update({ca.OP_IF_ELSE_ZERO: (0,), ca.OP_COPYSIGN: (1,)})
#: What :func:`_discrete_use` returns for an embedded Function call (not looked into).
_CALL = "call"


#: Padé approximants of exp by degree, with the 1-norm up to which each is accurate to unit roundoff
#: (Higham 2005, "The scaling and squaring method for the matrix exponential revisited", table 2.3).
_PADE = {
    3: (1.495585217958292e-2, (120.0, 60.0, 12.0, 1.0)),
    5: (2.539398330063230e-1, (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0)),
    7: (9.504178996162932e-1, (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0)),
    9: (2.097847961257068e0, (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0,
                              110880.0, 3960.0, 90.0, 1.0)),
    13: (5.371920351148152e0, (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
                               129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
                               40840800.0, 960960.0, 16380.0, 182.0, 1.0)),
}


def _pade_uv(x: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Odd and even parts ``U``, ``V`` of the Padé approximant ``(V - U)^-1 (V + U)`` of ``exp(x)``."""
    b = _PADE[degree][1]
    eye = np.broadcast_to(np.eye(x.shape[-1]), x.shape)
    x2 = x @ x
    if degree == 13:
        x4 = x2 @ x2
        x6 = x4 @ x2
        u = x @ (x6 @ (b[13] * x6 + b[11] * x4 + b[9] * x2) + b[7] * x6 + b[5] * x4 + b[3] * x2 + b[1] * eye)
        v = x6 @ (b[12] * x6 + b[10] * x4 + b[8] * x2) + b[6] * x6 + b[4] * x4 + b[2] * x2 + b[0] * eye
        return u, v
    powers = [eye, x2]
    while 2 * len(powers) <= degree:
        powers.append(powers[-1] @ x2)
    u = x @ sum(b[2 * k + 1] * pk for k, pk in enumerate(powers))
    v = sum(b[2 * k] * pk for k, pk in enumerate(powers))
    return u, v


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of each matrix of a stack ``(..., m, m)`` (finite entries).

    Scaling and squaring with Padé approximants (Higham 2005): the lowest degree
    accurate for the largest 1-norm of the stack, and for a norm beyond
    ``theta_13`` each matrix scaled by ``2**-s`` to at most ``theta_13`` and
    its approximant squared ``s`` times; backward error within unit roundoff.

    Examples
    --------
    >>> float(expm(np.array([[0.0, 1.0], [0.0, 0.0]]))[0, 1])
    1.0
    """
    a = np.asarray(a, dtype=float)
    stack = a.reshape(-1, a.shape[-1], a.shape[-1])
    norms = np.abs(stack).sum(axis=-2).max(axis=-1)
    theta13 = _PADE[13][0]
    degree = next(m for m, (theta, _) in _PADE.items() if m == 13 or norms.max(initial=0.0) <= theta)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / theta13))).astype(int)
    x = stack * np.ldexp(1.0, -squarings)[:, None, None]
    u, v = _pade_uv(x, degree)
    r = np.linalg.solve(v - u, v + u)
    for k in range(int(squarings.max(initial=0))):
        more = squarings > k
        r[more] = r[more] @ r[more]
    return r.reshape(a.shape)


@dataclass(frozen=True)
class AffineFlow:
    """A flow ``x' = A(p) x + b(p)`` as the augmented matrix of its parameters.

    Attributes
    ----------
    matrix : casadi.Function
        ``p -> M`` with ``M = [[A(p), b(p)], [0, 0]]`` of shape ``(n_x + 1, n_x + 1)``.
    n_x : int
        Number of states.
    """

    matrix: ca.Function
    n_x: int

    def augmented(self, p: np.ndarray) -> np.ndarray:
        """``M(p)`` as a dense numpy array."""
        return np.asarray(self.matrix(p), dtype=float).reshape(self.n_x + 1, self.n_x + 1, order="F")


def _discrete_use(fun: ca.Function) -> str | None:
    """Name of a piecewise-constant operation of ``fun`` with an argument that depends on ``t`` or ``x``.

    Dependence is propagated forward through the work vector of the SX algorithm
    (inputs 0 and 1 of ``fun`` are ``t`` and ``x``).
    """
    names = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}
    work: dict[int, bool] = {}
    for k in range(fun.n_instructions()):
        op, ins, outs = fun.instruction_id(k), fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            work[outs[0]] = ins[0] in (0, 1)
        elif op == ca.OP_OUTPUT:
            continue
        elif op == ca.OP_CALL:
            return _CALL
        else:
            args = [work.get(i, False) for i in ins]
            which = _DISCRETE_OPS.get(op, ())
            checked = args if which is None else [args[i] for i in which if i < len(args)]
            if op in _DISCRETE_OPS and any(checked):
                return names.get(op, str(op))
            for o in outs:
                work[o] = any(args)
    return None


def affine_flow(system: HybridSystem) -> tuple[AffineFlow | None, str]:
    """Whether the flow of ``system`` is affine in the state and independent of time.

    Parameters
    ----------
    system : HybridSystem
        The system whose ``flow`` is analysed (guards, margins and jumps do not matter).

    Returns
    -------
    (AffineFlow or None, str)
        The flow as ``A(p) x + b(p)`` and ``""`` when it qualifies; ``None`` and
        the reason (a phrase completing "the flow of '<name>' ...") otherwise.

    Examples
    --------
    >>> import casadi as ca, numpy as np
    >>> from hai_analysis.simulate import HybridSystem
    >>> t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p")
    >>> fun = lambda e: ca.Function("f", [t, x, p], [e])
    >>> affine_flow(HybridSystem("osc", ("q", "v"), fun(ca.vertcat(x[1], -p * x[0])),
    ...                          param_names=("k",), param_values=np.array([1.0])))[1]
    ''
    >>> affine_flow(HybridSystem("forced", ("q", "v"), fun(ca.vertcat(x[1], ca.sin(t))),
    ...                          param_names=("k",), param_values=np.array([1.0])))[1]
    'depends on time t (a time-varying flow)'
    """
    n = system.n_x
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("p", system.n_p)
    try:
        f = ca.densify(ca.reshape(system.flow(t, x, p), n, 1))
        fun = ca.Function("flow_sx", [t, x, p], [f])
    except (RuntimeError, NotImplementedError, TypeError):
        return None, "is not an SX graph (an MX Function that cannot be expanded)"
    discrete = _discrete_use(fun)
    if discrete == _CALL:
        return None, "embeds Function calls, which are not analysed (build the flow from SX expressions)"
    if discrete is not None:
        return None, f"uses the piecewise-constant operation '{discrete}' of the state or time"
    jac = ca.jacobian(f, x)
    rows = [system.state_names[i] for i in range(n) if ca.depends_on(jac[i, :], x)]
    if rows:
        return None, f"is not affine in the state (the rate of {', '.join(rows)} is nonlinear in x)"
    offset = ca.substitute(f, x, ca.SX.zeros(n))
    if ca.depends_on(jac, t) or ca.depends_on(offset, t):
        return None, "depends on time t (a time-varying flow)"
    big = ca.vertcat(ca.horzcat(jac, offset), ca.SX.zeros(1, n + 1))
    return AffineFlow(ca.Function(f"{system.name}_affine", [p], [ca.densify(big)]), n), ""


class ExactFlow:
    """The exact chunk and point flows of one :class:`AffineFlow` (one instance per simulator and thread).

    Parameters
    ----------
    affine : AffineFlow
        The flow.
    grid : numpy.ndarray
        The normalised chunk grid ``1/N, ..., 1``.
    cache_size : int
        Propagator sets kept (see :data:`PROPAGATOR_CACHE`).
    """

    def __init__(self, affine: AffineFlow, grid: np.ndarray, cache_size: int = PROPAGATOR_CACHE) -> None:
        self._affine, self._grid, self._size = affine, np.asarray(grid, dtype=float), int(cache_size)
        self._n = affine.n_x
        self._m: OrderedDict[bytes, np.ndarray] = OrderedDict()
        # grid propagators (reused by every chunk of the same length) and point propagators (mostly
        # used once, by event location) are kept apart, so that the latter never evict the former
        self._props: dict[str, OrderedDict] = {"grid": OrderedDict(), "point": OrderedDict()}

    def _lru(self, cache: OrderedDict, key, make, size: int):
        value = cache.get(key)
        if value is None:
            value = cache[key] = make()
            if len(cache) > size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return value

    def _matrix(self, p: np.ndarray) -> np.ndarray:
        p = np.ascontiguousarray(p, dtype=float)
        return self._lru(self._m, p.tobytes(), lambda: self._affine.augmented(p), self._size)

    def _propagators(self, m: np.ndarray, times: np.ndarray, tag: str) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi[k], gamma[k])`` with ``expm(times[k] M) = [[Phi, gamma], [0, 1]]``."""
        def make() -> tuple[np.ndarray, np.ndarray]:
            scaled = times[:, None, None] * m[None, :, :]
            if not np.all(np.isfinite(scaled)):
                nan = np.full((times.size, self._n + 1, self._n + 1), np.nan)
                return nan[:, :-1, :-1], nan[:, :-1, -1]
            with np.errstate(over="ignore", invalid="ignore"):
                e = expm(scaled)
            return np.ascontiguousarray(e[:, :-1, :-1]), np.ascontiguousarray(e[:, :-1, -1])

        size = self._size if tag == "grid" else POINT_CACHE
        return self._lru(self._props[tag], (m.tobytes(), times.tobytes()), make, size)

    def chunk(self, h: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States at ``t + h * grid`` from ``x`` at ``t``: shape ``(N, n_x)``."""
        phi, gamma = self._propagators(self._matrix(p), float(h) * self._grid, "grid")
        with np.errstate(over="ignore", invalid="ignore"):
            return (phi.reshape(-1, self._n) @ x).reshape(-1, self._n) + gamma

    def point(self, tau: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The state after ``tau`` (may be negative) from ``x``."""
        phi, gamma = self._propagators(self._matrix(p), np.array([float(tau)]), "point")
        with np.errstate(over="ignore", invalid="ignore"):
            return phi[0] @ x + gamma[0]
