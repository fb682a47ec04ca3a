"""Exact discretisation of flows that are affine in the state, with constant or sinusoidal forcing.

For a flow ``x' = f(t, x, p) = A(p) x + b(p)`` the state after a time ``s``
is known in closed form (the matrix exponential of the augmented matrix):

    [x(t + s); 1] = expm(s M) [x(t); 1],     M = [[A(p), b(p)], [0, 0]],

and a flow forced by sinusoids of time, ``A(p) x + b(p) + B(p) z(t)`` with
``z = [sin(w_k t + phi_k), cos(w_k t + phi_k)]_k`` (:mod:`._forcing`), is the
same with the exosystem ``z' = W z`` appended to the state:

    [x(t + s); z(t + s); 1] = expm(s M) [x(t); z(t); 1],
    M = [[A, B, b], [0, W, 0], [0, 0, 0]],   W = diag(w_k [[0, 1], [-1, 0]]),

so the simulator's two flow primitives need no integrator: the chunk
(states at ``t + h * grid``) applies the propagators ``expm(h g_k M)`` of
the grid points ``g_k`` to the chunk's start point (on a uniform grid the
powers of one step's propagator, from its squares by the binary digits of
``k``, so the error stays within ``log2(k)`` roundings), and
the point flow of event location applies ``expm(tau M)``: as the nearest
grid state of the chunk it starts from and a Taylor series of the rest (a
few matrix-vector products, :data:`TAYLOR_MAX_NORM`), or, from elsewhere,
the series for a short step and the exponential for a long one.

:func:`affine_flow` decides once per system, symbolically, whether its flow
qualifies: the flow is expanded to an SX graph (an MX graph that cannot be
expanded does not qualify), its sinusoids of time are split off as above, its
Jacobian ``J = df/dx`` must then depend neither on ``x`` nor on ``t``, the
rest must not depend on ``t`` and must be affine in ``z``, and no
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

from ._forcing import split_sinusoids
from ._system import HybridSystem

__all__ = ["EXACT_AUTO_MAX_DIMENSION", "AffineFlow", "ExactFlow", "affine_flow", "exosystem_state", "expm",
           "PROPAGATOR_CACHE", "TAYLOR_MAX_NORM"]

#: Propagator sets kept by one :class:`ExactFlow` (least recently used dropped first); twice the
#: largest batch block, so that a batch of missions with different matrices does not thrash.
PROPAGATOR_CACHE = 128
#: Largest augmented matrix ``M`` (states, exosystem states and 1) for which ``flow_solver="auto"``
#: takes the exact path.  Its cost grows as the cube of the dimension and the integrator's (on the
#: sparse flows of swarms) about linearly; and a batch keeps each member's grid propagators (N x n x m
#: floats, 2 MB at 52 rows): the paper's example (52 rows) is 1.04x faster exact for one mission but a
#: batch of 1,000 seeded commanders took 363 s exact against 99 s integrated (the propagator cache
#: thrashes), so ``"auto"`` integrates it and ``flow_solver="exact"`` forces it
#: (``benchmarks/exact_flow.md``).
EXACT_AUTO_MAX_DIMENSION = 48
#: Largest ``|s| ||M||_1`` for which a point flow sums the Taylor series of ``expm(s M) y`` on the
#: vector (terms until they fall below unit roundoff) instead of forming the exponential.
TAYLOR_MAX_NORM = 2.0
#: Most Taylor terms (a series that has not converged by then falls back to the exponential).
TAYLOR_MAX_TERMS = 40
#: Most Taylor substeps of a short point flow with ``|s| ||M||_1`` above TAYLOR_MAX_NORM (beyond: the
#: exponential; each substep restarts the exosystem from ``z(t)`` evaluated directly).
TAYLOR_MAX_SUBSTEPS = 4
#: Chunks whose grid states are kept for point flows that start at their start point.
CHUNK_BASES = 64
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


def _uniform_rows(a: np.ndarray, count: int, rows: int) -> np.ndarray:
    """The first ``rows`` rows of ``expm(k a)`` for ``k = 1..count`` (shape ``(count, rows, m)``).

    ``E = expm(a)`` once, its squares ``E^(2^j)``, and each ``E^k`` as the product of the squares of
    the binary digits of ``k``, taken from the left on the first ``rows`` rows: at most
    ``log2(count)`` products per point, so the rounding error grows as ``log2(k)`` eps (a plain
    ``E^k = E^(k-1) E`` grows as ``k`` eps and moved sensitive jump times of the example by 5e-10 s),
    at a fraction of the cost of ``count`` exponentials.
    """
    squares = [expm(a)]
    while (1 << len(squares)) <= count:
        squares.append(squares[-1] @ squares[-1])
    out = np.empty((count, rows, a.shape[0]))
    for k in range(1, count + 1):
        bits = [j for j in range(len(squares)) if k >> j & 1]
        acc = squares[bits[-1]][:rows]
        for j in reversed(bits[:-1]):
            acc = acc @ squares[j]
        out[k - 1] = acc
    return out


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
    """A flow ``x' = A(p) x + B(p) z(t) + b(p)`` as the augmented matrix of its parameters.

    Attributes
    ----------
    matrix : casadi.Function
        ``p -> M`` with ``M = [[A(p), B(p), b(p)], [0, W(p), 0], [0, 0, 0]]`` of
        shape ``(n_x + n_z + 1, n_x + n_z + 1)``.
    n_x : int
        Number of states.
    phases : casadi.Function or None
        ``p -> (w, phi)``, the frequencies and phases of the sinusoids
        ``z = [sin(w_k t + phi_k), cos(w_k t + phi_k)]_k`` (``None``: no forcing).
    n_z : int
        Number of exosystem states ``z`` (twice the number of sinusoid arguments).
    """

    matrix: ca.Function
    n_x: int
    phases: ca.Function | None = None
    n_z: int = 0

    @property
    def dimension(self) -> int:
        """Size of the augmented matrix ``M``: ``n_x + n_z + 1``."""
        return self.n_x + self.n_z + 1

    def augmented(self, p: np.ndarray) -> np.ndarray:
        """``M(p)`` as a dense numpy array."""
        m = self.dimension
        return np.asarray(self.matrix(p), dtype=float).reshape(m, m, order="F")

    def forcing(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frequencies and phases of the sinusoids at ``p`` (empty without forcing)."""
        if self.phases is None:
            return np.zeros(0), np.zeros(0)
        w, phi = self.phases(p)
        return np.asarray(w, dtype=float).ravel(), np.asarray(phi, dtype=float).ravel()


def exosystem_state(t: float, omega: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``z(t) = [sin(w_k t + phi_k), cos(w_k t + phi_k)]_k`` (interleaved)."""
    a = omega * float(t) + phi
    return np.column_stack([np.sin(a), np.cos(a)]).ravel()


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
    """Whether the flow of ``system`` is affine in the state, with forcing that is constant or sinusoidal.

    Parameters
    ----------
    system : HybridSystem
        The system whose ``flow`` is analysed (guards, margins and jumps do not matter).

    Returns
    -------
    (AffineFlow or None, str)
        The flow as ``A(p) x + B(p) z(t) + b(p)`` and ``""`` when it
        qualifies; ``None`` and the reason (a phrase completing "the flow of
        '<name>' ...") otherwise.

    Examples
    --------
    >>> import casadi as ca, numpy as np
    >>> from hai_analysis.simulate import HybridSystem
    >>> t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p")
    >>> fun = lambda e: ca.Function("f", [t, x, p], [e])
    >>> affine_flow(HybridSystem("osc", ("q", "v"), fun(ca.vertcat(x[1], -p * x[0] + ca.sin(p * t))),
    ...                          param_names=("k",), param_values=np.array([1.0])))[0].n_z
    2
    >>> affine_flow(HybridSystem("chirp", ("q", "v"), fun(ca.vertcat(x[1], ca.sin(t * t))),
    ...                          param_names=("k",), param_values=np.array([1.0])))[1]
    'depends on time t other than through sinusoids sin(w t + phi) (a time-varying flow)'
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
    split = split_sinusoids(fun, t, x, p)
    f, z, n_z = split.flow, split.z, split.n_z
    jac = ca.jacobian(f, x)
    rows = [system.state_names[i] for i in range(n) if ca.depends_on(jac[i, :], x)]
    if rows:
        return None, f"is not affine in the state (the rate of {', '.join(rows)} is nonlinear in x)"
    if ca.depends_on(f, t):
        return None, "depends on time t other than through sinusoids sin(w t + phi) (a time-varying flow)"
    if n_z and ca.depends_on(jac, z):
        return None, "depends on time t through its state matrix (x multiplied by a sinusoid of t)"
    offset = ca.substitute(f, x, ca.SX.zeros(n))
    forced = ca.jacobian(offset, z) if n_z else ca.SX(n, 0)
    if n_z and ca.depends_on(forced, z):
        return None, "depends on time t through products of sinusoids (expand them into sums)"
    constant = ca.substitute(offset, z, ca.SX.zeros(n_z)) if n_z else offset
    w = ca.SX.zeros(n_z, n_z)
    for k, omega in enumerate(split.omega):
        w[2 * k, 2 * k + 1], w[2 * k + 1, 2 * k] = omega, -omega
    big = ca.vertcat(ca.horzcat(jac, forced, constant),
                     ca.horzcat(ca.SX.zeros(n_z, n), w, ca.SX.zeros(n_z, 1)),
                     ca.SX.zeros(1, n + n_z + 1))
    matrix = ca.Function(f"{system.name}_affine", [p], [ca.densify(big)])
    phases = None
    if n_z:
        phases = ca.Function(f"{system.name}_forcing", [p],
                             [ca.densify(ca.vertcat(*split.omega)), ca.densify(ca.vertcat(*split.phi))])
    return AffineFlow(matrix, n, phases, n_z), ""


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
        # the grid states of recent chunks, by (p, start time, start state): event location flows from a
        # chunk's start to a point inside it, which is a short Taylor step from the nearest grid state
        self._bases: OrderedDict[tuple, tuple[float, np.ndarray]] = OrderedDict()
        self._grid0 = np.concatenate([[0.0], self._grid])

    def _lru(self, cache: OrderedDict, key, make, size: int):
        value = cache.get(key)
        if value is None:
            value = cache[key] = make()
            if len(cache) > size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return value

    def _matrix(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M(p)`` and the frequencies and phases of the forcing at ``p`` (cached)."""
        p = np.ascontiguousarray(p, dtype=float)
        return self._lru(self._m, p.tobytes(), lambda: (self._affine.augmented(p), *self._affine.forcing(p)),
                         self._size)

    def _norm1(self, m: np.ndarray) -> float:
        return float(np.abs(m).sum(axis=0).max(initial=0.0))

    def _propagators(self, m: np.ndarray, times: np.ndarray, tag: str) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi[k], gamma[k])``: the first ``n_x`` rows of ``expm(times[k] M)``, split off its last column."""
        n, n_y = self._n, m.shape[0] - 1

        def make() -> tuple[np.ndarray, np.ndarray]:
            scaled = times[:, None, None] * m[None, :, :]
            if not np.all(np.isfinite(scaled)):
                nan = np.full((times.size, n, n_y + 1), np.nan)
                return nan[:, :, :-1], nan[:, :, -1]
            with np.errstate(over="ignore", invalid="ignore"):
                step = times[0]
                if times.size > 1 and np.allclose(times, step * np.arange(1, times.size + 1), rtol=1e-13, atol=0):
                    e = _uniform_rows(step * m, times.size, n)
                else:
                    e = expm(scaled)[:, :n, :]
            return np.ascontiguousarray(e[:, :, :-1]), np.ascontiguousarray(e[:, :, -1])

        size = self._size if tag == "grid" else POINT_CACHE
        return self._lru(self._props[tag], (m.tobytes(), times.tobytes()), make, size)

    def _start(self, t: float, x: np.ndarray, omega: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """The augmented start point ``[x; z(t)]`` (``x`` itself without forcing)."""
        return x if omega.size == 0 else np.concatenate([x, exosystem_state(t, omega, phi)])

    def chunk(self, t: float, h: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States at ``t + h * grid`` from ``x`` at ``t``: shape ``(N, n_x)``."""
        m, omega, phi = self._matrix(p)
        prop, gamma = self._propagators(m, float(h) * self._grid, "grid")
        y = self._start(t, x, omega, phi)
        with np.errstate(over="ignore", invalid="ignore"):
            xs = (prop.reshape(-1, y.size) @ y).reshape(-1, self._n) + gamma
        key = (np.ascontiguousarray(p, dtype=float).tobytes(), float(t), np.ascontiguousarray(x, dtype=float).tobytes())
        self._lru(self._bases, key, lambda: (float(h), xs), CHUNK_BASES)
        return xs

    def _taylor(self, m: np.ndarray, s: float, x: np.ndarray, t: float, omega, phi) -> np.ndarray | None:
        """``[expm(s M) [x; z(t); 1]]_x`` by the Taylor series on the vector (``None``: did not converge)."""
        v = np.concatenate([self._start(t, x, omega, phi), [1.0]])
        acc = v.copy()
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(1, TAYLOR_MAX_TERMS + 1):
                v = (s / k) * (m @ v)
                acc += v
                size = np.abs(acc).max()
                if not np.isfinite(size):
                    return acc[: self._n]
                if np.abs(v).max() <= np.finfo(float).eps * 0.25 * size:
                    return acc[: self._n]
        return None

    def point(self, t: float, tau: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The state at ``t + tau`` (``tau`` may be negative) from ``x`` at ``t``.

        From the start of a recent chunk to a point inside it, a Taylor step of at most half a grid
        spacing from the nearest grid state; a short step anywhere, at most
        :data:`TAYLOR_MAX_SUBSTEPS` Taylor steps from ``x``; otherwise the exponential ``expm(tau M)``.
        """
        m, omega, phi = self._matrix(p)
        tau = float(tau)
        norm = self._norm1(m)
        key = (np.ascontiguousarray(p, dtype=float).tobytes(), float(t), np.ascontiguousarray(x, dtype=float).tobytes())
        base = self._bases.get(key)
        if base is not None and 0.0 < tau <= base[0]:
            h, xs = base
            k = int(np.argmin(np.abs(self._grid0 * h - tau)))
            step = tau - self._grid0[k] * h
            if abs(step) * norm <= TAYLOR_MAX_NORM:
                xk = x if k == 0 else xs[k - 1]
                out = self._taylor(m, step, xk, t + self._grid0[k] * h, omega, phi)
                if out is not None:
                    return out
        substeps = max(1, int(np.ceil(abs(tau) * norm / TAYLOR_MAX_NORM)))
        if substeps <= TAYLOR_MAX_SUBSTEPS and np.isfinite(norm):
            out, s_k = x, tau / substeps
            for j in range(substeps):
                out = self._taylor(m, s_k, out, t + j * s_k, omega, phi)
                if out is None:
                    break
            if out is not None:
                return out
        prop, gamma = self._propagators(m, np.array([tau]), "point")
        with np.errstate(over="ignore", invalid="ignore"):
            return prop[0] @ self._start(t, x, omega, phi) + gamma[0]
