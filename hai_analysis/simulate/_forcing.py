"""Sinusoidal forcing of a flow as the state of a linear exosystem.

A flow ``x' = A(p) x + b(p) + B(p) z(t)`` whose time dependence is only
through sinusoids ``z(t) = [sin(w_k t + phi_k), cos(w_k t + phi_k)]_k``
(frequencies ``w_k(p)`` and phases ``phi_k(p)`` depending on parameters
only) is linear and time-invariant in the augmented state ``(x, z)``: the
sinusoids obey ``s_k' = w_k c_k``, ``c_k' = -w_k s_k``.  The paper's
search-and-rescue loop is of this kind (its formation centre moves on a
Lissajous curve, ``c(t) = A [sin(w1 t), sin(w2 t)]``).

:func:`split_sinusoids` finds such sinusoids in an SX flow by rewriting its
algorithm: every ``sin(a)`` and ``cos(a)`` whose argument ``a`` depends on
``t`` but not on ``x`` and is affine in ``t`` (``da/dt`` free of ``t``)
becomes a symbol of ``z``; identical arguments share one pair.  Whatever
else depends on ``t`` is left as it is, so the caller's test "does the
rewritten flow still depend on t" decides whether the flow qualifies.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["Sinusoids", "split_sinusoids"]

#: Depth to which two candidate arguments are compared symbolically (``casadi.is_equal``).
_EQUAL_DEPTH = 64


@dataclass(frozen=True)
class Sinusoids:
    """The flow with its sinusoids of time replaced by symbols.

    Attributes
    ----------
    flow : casadi.SX
        The flow as an expression of ``t``, ``x``, ``z``, ``p``; it depends on
        ``t`` only if some time dependence was not a sinusoid.
    z : casadi.SX
        The symbols ``[s_1, c_1, s_2, c_2, ...]`` (``sin`` and ``cos`` of each argument).
    omega, phi : list of casadi.SX
        Frequency and phase of each argument ``omega_k t + phi_k`` (expressions of ``p``).
    """

    flow: ca.SX
    z: ca.SX
    omega: list
    phi: list

    @property
    def n_z(self) -> int:
        """Number of exosystem states (twice the number of distinct arguments)."""
        return 2 * len(self.omega)


def split_sinusoids(fun: ca.Function, t: ca.SX, x: ca.SX, p: ca.SX) -> Sinusoids:
    """Rewrite the SX Function ``fun(t, x, p)`` with its sinusoids of time as symbols.

    Parameters
    ----------
    fun : casadi.Function
        An SX Function of ``(t, x, p)`` with one output (the flow); it must
        not embed Function calls (the caller checks).
    t, x, p : casadi.SX
        Symbols to rebuild the flow in (``t`` scalar, ``x`` and ``p`` columns).

    Returns
    -------
    Sinusoids
        The rewritten flow and the sinusoids it uses (none when ``fun`` has none).

    Examples
    --------
    >>> import casadi as ca
    >>> t, x, p = ca.SX.sym("t"), ca.SX.sym("x"), ca.SX.sym("p")
    >>> fun = ca.Function("f", [t, x, p], [-x + ca.sin(p * t) + ca.cos(p * t)])
    >>> s = split_sinusoids(fun, t, x, p)
    >>> s.n_z, ca.depends_on(s.flow, t)
    (2, False)
    """
    inputs = (t, x, p)
    work: dict[int, ca.SX] = {}
    timed: dict[int, bool] = {}     # depends on t
    stated: dict[int, bool] = {}    # depends on x
    out = [ca.SX(0)] * fun.nnz_out(0)
    z: list[ca.SX] = []
    omega: list[ca.SX] = []
    phi: list[ca.SX] = []

    def pair(arg: ca.SX) -> int | None:
        w = ca.jacobian(arg, t)
        if ca.depends_on(w, t):
            return None
        ph = ca.substitute(arg, t, ca.SX(0))
        for k, (wk, pk) in enumerate(zip(omega, phi)):
            if ca.is_equal(ca.simplify(w - wk), ca.SX(0), _EQUAL_DEPTH) and \
                    ca.is_equal(ca.simplify(ph - pk), ca.SX(0), _EQUAL_DEPTH):
                return k
        k = len(omega)
        omega.append(w)
        phi.append(ph)
        z.extend([ca.SX.sym(f"sin_{k}"), ca.SX.sym(f"cos_{k}")])
        return k

    for k in range(fun.n_instructions()):
        op, ins, outs = fun.instruction_id(k), fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            which, nz = ins
            work[outs[0]] = inputs[which][nz]
            timed[outs[0]], stated[outs[0]] = which == 0, which == 1
            continue
        if op == ca.OP_OUTPUT:
            out[outs[1]] = work[ins[0]]
            continue
        if op == ca.OP_CONST:
            work[outs[0]] = ca.SX(fun.instruction_constant(k))
            timed[outs[0]] = stated[outs[0]] = False
            continue
        args = [work[i] for i in ins]
        is_t = any(timed[i] for i in ins)
        is_x = any(stated[i] for i in ins)
        if op in (ca.OP_SIN, ca.OP_COS) and is_t and not is_x:
            j = pair(args[0])
            if j is not None:
                work[outs[0]] = z[2 * j + (0 if op == ca.OP_SIN else 1)]
                timed[outs[0]], stated[outs[0]] = False, False
                continue
        work[outs[0]] = ca.SX.unary(op, args[0]) if len(args) == 1 else ca.SX.binary(op, args[0], args[1])
        timed[outs[0]], stated[outs[0]] = is_t, is_x
    return Sinusoids(ca.vertcat(*out), ca.vertcat(*z) if z else ca.SX(0, 1), omega, phi)
