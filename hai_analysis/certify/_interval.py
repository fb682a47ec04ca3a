"""Sound interval enclosure of CasADi SX Functions, by walking the expression graph.

An SX Function is a straight-line program: each instruction (``f.instruction_id``,
``_input``, ``_output``) applies one real operation to earlier work values.  Run on
intervals, the program gives by induction an interval for every work value that
contains every value it takes for inputs in the box, provided each interval
operation encloses the range of its real operation over its arguments (the
fundamental theorem of interval arithmetic).  That holds here because:

* ``+ - * /``, integer powers, ``exp log sqrt sin cos atan2`` are mpmath's interval
  arithmetic (a private ``MPIntervalContext``, the class of ``mpmath.iv``; the
  global ``mpmath.iv.prec`` is never touched), which rounds lower endpoints down
  and upper endpoints up.  ``iv.sign`` (wrong for intervals containing 0) and
  ``iv.expm1``/``iv.log1p`` (a truncated series for tiny arguments) are not used;
* what mpmath.iv lacks is built from monotonicity: the range of a monotone function
  on ``[a, b]`` is spanned by its values at ``a`` and ``b``, each enclosed by
  evaluating an exact identity in interval arithmetic on the point ``[a, a]``:
  ``tanh t = 1 - 2/(e^{2t} + 1)``, ``sinh/cosh t = (e^t -/+ e^-t)/2`` (at twice the
  precision, and below 2^-32 the proven bounds ``t - t^3/3 <= tanh t <= t``,
  ``t <= sinh t <= t + t^3/3``), ``asin t = atan2(t, sqrt((1-t)(1+t)))``,
  ``acos t = atan2(sqrt((1-t)(1+t)), t)``, ``tan`` on one branch (cos excludes 0);
* ``fabs sq sign floor ceil fmin fmax`` and the 0/1 logical operations are exact
  on the endpoints (``[0, 1]`` when a comparison is undecided on the box);
* division by an interval containing 0 gives ``(-inf, inf)``.  An operation that
  is not real on part of its box (``sqrt``/``log`` below 0, ``asin``/``acos``
  outside [-1, 1], a negative base to a non-integer power) raises
  :class:`~hai_analysis._errors.CertificateError`, as does any operation not in
  ``SUPPORTED_OPS`` (a model-supplied bound hook is needed then);
* endpoints become floats rounded outward: nearest, then one ``nextafter`` step
  when the exact mpf comparison shows the wrong side.

The exact real value of the expression graph is enclosed.  CasADi's float
evaluation agrees to within its own rounding for continuous operations; near a
switching surface of a discontinuous one (comparison, sign, ``if_else``) it may
take the other branch.  ``atan2`` is widened to ``[-pi, pi]`` when the box touches
its branch cut, so signed zeros are covered.
"""
from __future__ import annotations

import functools
import math
from typing import Sequence

import casadi as ca
import numpy as np
from mpmath.ctx_iv import MPIntervalContext
from mpmath.libmp import (finf, fnan, fninf, fone, fzero, from_float, from_int, mpf_ceil, mpf_cmp, mpf_eq,
                          mpf_floor, mpf_gt, mpf_le, mpf_lt, mpf_neg, mpf_sign, to_float, to_int)

from .._errors import CertificateError, ModelDimensionError, ParameterError

__all__ = ["SUPPORTED_OPS", "WORK_PREC", "deviation_norm_bound", "enclose", "jacobian_enclosure"]

#: Working precision (bits) of the interval evaluation (floats have 53).
WORK_PREC = 64
_IV, _HI = MPIntervalContext(), MPIntervalContext()
_IV.prec, _HI.prec = WORK_PREC, 2 * WORK_PREC  # _HI: endpoint identities that cancel near 0
_OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}

_mk = lambda a, b: _IV.make_mpf((a, b))
_pt = lambda v: _mk(from_float(float(v)), from_float(float(v)))  # a float, exactly
_ZERO, _ONE, _UNDECIDED, _WHOLE = _mk(fzero, fzero), _mk(fone, fone), _mk(fzero, fone), _mk(fninf, finf)
_TINY = from_float(2.0 ** -32)  # below this, tanh/sinh use series bounds (no cancellation)
_lo, _hi = (lambda x: x._mpi_[0]), (lambda x: x._mpi_[1])
_K = functools.cmp_to_key(mpf_cmp)  # exact ordering of raw mpf endpoints
_has_zero = lambda x: mpf_le(_lo(x), fzero) and mpf_le(fzero, _hi(x))
_is_zero = lambda x: mpf_eq(_lo(x), fzero) and mpf_eq(_hi(x), fzero)
_excl = lambda x: mpf_lt(fzero, _lo(x)) or mpf_lt(_hi(x), fzero)  # 0 is not in x
_apart = lambda x, y: mpf_lt(_hi(x), _lo(y)) or mpf_lt(_hi(y), _lo(x))
_same_point = lambda x, y: all(mpf_eq(_lo(x), e) for e in (_hi(x), _lo(y), _hi(y)))
_bool = lambda surely_true, surely_false: _ONE if surely_true else (_ZERO if surely_false else _UNDECIDED)
_hull = lambda x, y: _mk(min(_lo(x), _lo(y), key=_K), max(_hi(x), _hi(y), key=_K))


def _mono(point_fn, x, increasing: bool = True):
    """Range of a monotone function from enclosures of its values at the endpoints."""
    fa, fb = point_fn(_mk(_lo(x), _lo(x)))._mpi_, point_fn(_mk(_hi(x), _hi(x)))._mpi_
    return _mk(fa[0], fb[1]) if increasing else _mk(fb[0], fa[1])


def _odd(fn):
    """Extend a point evaluation valid for t >= 0 to all t by oddness."""
    return lambda t: -fn(-t) if mpf_lt(_lo(t), fzero) else fn(t)


def _tanh_pt(t):  # t >= 0: t - t^3/3 <= tanh t <= t (derivatives: t^2 - tanh^2 t >= 0, sech^2 t <= 1)
    u = _HI.make_mpf(t._mpi_)
    if mpf_lt(_lo(t), _TINY):
        return _mk(_lo(u - u ** 3 / 3), _lo(t))
    return _ONE if _lo(t) == finf else _IV.make_mpf((1 - 2 / (_HI.exp(2 * u) + 1))._mpi_)


def _sinh_pt(t):  # 0 <= t <= 1: t <= sinh t <= t + t^3 cosh(t)/6 <= t + t^3/3 (termwise series bound)
    u = _HI.make_mpf(t._mpi_)
    if mpf_lt(_lo(t), _TINY):
        return _mk(_lo(t), _hi(u + u ** 3 / 3))
    e = _HI.exp(u)
    return _IV.make_mpf(((e - 1 / e) / 2)._mpi_)


def _domain(x, lo, hi, op: str) -> None:
    if (lo is not None and mpf_lt(_lo(x), lo)) or (hi is not None and mpf_gt(_hi(x), hi)):
        raise CertificateError(
            f"interval enclosure: {op} of the interval {x} is not real on the whole interval, so the "
            "generic bound cannot be used here; shrink the box or supply a model bound hook")


_checked = lambda fn, lo, hi, op: lambda x: _domain(x, lo, hi, op) or fn(x)
_div = lambda x, y: _WHOLE if _has_zero(y) else x / y


def _pow(x, y, op: str = "OP_POW"):
    ya, yb = y._mpi_
    if mpf_eq(ya, yb) and ya not in (finf, fninf) and mpf_eq(ya, mpf_floor(ya)):
        n = to_int(ya)
        return _WHOLE if n < 0 and _has_zero(x) else x ** n
    _domain(x, fzero, None, f"{op} with non-integer exponent {y}")
    return _WHOLE if _has_zero(x) and mpf_lt(ya, fzero) else x ** y


def _atan2(y, x):
    if _has_zero(y) and mpf_le(_lo(x), fzero):  # branch cut; also covers signed zeros
        pi = _hi(+_IV.pi)
        return _mk(mpf_neg(pi), pi)
    return _IV.atan2(y, x)


_minmax = lambda pick: lambda x, y: _mk(pick(_lo(x), _lo(y), key=_K), pick(_hi(x), _hi(y), key=_K))
_COSH_PT = lambda t: (_IV.exp(t) + 1 / _IV.exp(t)) / 2
_endpointwise = lambda fn: lambda x: _mk(fn(_lo(x)), fn(_hi(x)))  # nondecreasing, exact
_ASIN_PT = lambda t: _IV.atan2(t, _IV.sqrt((1 - t) * (1 + t)))
_ACOS_PT = lambda t: _IV.atan2(_IV.sqrt((1 - t) * (1 + t)), t)
_M1 = from_int(-1)
_UNARY = {
    ca.OP_ASSIGN: lambda x: x, ca.OP_NEG: lambda x: -x, ca.OP_TWICE: lambda x: 2 * x,
    ca.OP_SQ: lambda x: x ** 2, ca.OP_FABS: _IV.fabs, ca.OP_INV: lambda x: _div(_ONE, x),
    ca.OP_EXP: _IV.exp, ca.OP_EXPM1: lambda x: _IV.exp(x) - 1,
    ca.OP_LOG: _checked(_IV.log, fzero, None, "OP_LOG"),
    ca.OP_LOG1P: _checked(lambda x: _IV.log(1 + x), _M1, None, "OP_LOG1P"),
    ca.OP_SQRT: _checked(_IV.sqrt, fzero, None, "OP_SQRT"),
    ca.OP_SIN: _IV.sin, ca.OP_COS: _IV.cos,
    ca.OP_TAN: lambda x: _WHOLE if _has_zero(_IV.cos(x)) else _mono(_IV.tan, x),  # one branch: increasing
    ca.OP_TANH: lambda x: _mono(_odd(_tanh_pt), x), ca.OP_SINH: lambda x: _mono(_odd(_sinh_pt), x),
    ca.OP_COSH: lambda x: _mono(_COSH_PT, _IV.fabs(x)), ca.OP_ATAN: lambda x: _IV.atan2(x, _ONE),
    ca.OP_ASIN: _checked(lambda x: _mono(_ASIN_PT, x), _M1, fone, "OP_ASIN"),
    ca.OP_ACOS: _checked(lambda x: _mono(_ACOS_PT, x, False), _M1, fone, "OP_ACOS"),
    ca.OP_SIGN: _endpointwise(lambda m: from_int(mpf_sign(m))), ca.OP_FLOOR: _endpointwise(mpf_floor),
    ca.OP_CEIL: _endpointwise(mpf_ceil), ca.OP_NOT: lambda x: _bool(_is_zero(x), _excl(x)),
}
_BINARY = {
    ca.OP_ADD: lambda x, y: x + y, ca.OP_SUB: lambda x, y: x - y, ca.OP_MUL: lambda x, y: x * y,
    ca.OP_DIV: _div, ca.OP_POW: _pow, ca.OP_CONSTPOW: lambda x, y: _pow(x, y, "OP_CONSTPOW"),
    ca.OP_FMIN: _minmax(min), ca.OP_FMAX: _minmax(max), ca.OP_ATAN2: _atan2,
    ca.OP_HYPOT: lambda x, y: _IV.sqrt(x ** 2 + y ** 2),
    ca.OP_IF_ELSE_ZERO: lambda c, v: _ZERO if _is_zero(c) else (v if _excl(c) else _hull(v, _ZERO)),
    ca.OP_LT: lambda x, y: _bool(mpf_lt(_hi(x), _lo(y)), mpf_le(_hi(y), _lo(x))),
    ca.OP_LE: lambda x, y: _bool(mpf_le(_hi(x), _lo(y)), mpf_lt(_hi(y), _lo(x))),
    ca.OP_EQ: lambda x, y: _bool(_same_point(x, y), _apart(x, y)),
    ca.OP_NE: lambda x, y: _bool(_apart(x, y), _same_point(x, y)),
    ca.OP_AND: lambda x, y: _bool(_excl(x) and _excl(y), _is_zero(x) or _is_zero(y)),
    ca.OP_OR: lambda x, y: _bool(_excl(x) or _excl(y), _is_zero(x) and _is_zero(y)),
}
#: Names of the CasADi operations :func:`enclose` handles.
SUPPORTED_OPS = tuple(sorted({_OP_NAMES[o] for o in (*_UNARY, *_BINARY)}
                             | {"OP_CONST", "OP_INPUT", "OP_OUTPUT"}))


def _down(m) -> float:  # largest float <= the raw mpf m
    f = to_float(m)
    return math.nextafter(f, -math.inf) if mpf_gt(from_float(f), m) else f


def _up(m) -> float:  # smallest float >= the raw mpf m
    f = to_float(m)
    return math.nextafter(f, math.inf) if mpf_lt(from_float(f), m) else f


def _as_sx(fun: ca.Function) -> ca.Function:
    if fun.is_a("SXFunction"):
        return fun
    try:
        return fun.expand()
    except RuntimeError as exc:
        raise CertificateError(f"interval enclosure needs an SX Function; {fun.name()!r} cannot be "
                               f"expanded ({exc}); supply a model bound hook instead") from exc


def _input_intervals(fun: ca.Function, boxes) -> list:
    if len(boxes) != fun.n_in():
        raise ParameterError(f"{fun.name()} has {fun.n_in()} inputs; got {len(boxes)} boxes")
    out = []
    for i, box in enumerate(boxes):
        sp = fun.sparsity_in(i)
        if sp.size2() != 1 and sp.numel() != 0:
            raise ModelDimensionError(f"input {i} ({fun.name_in(i)}) of {fun.name()} is {sp.size1()}x"
                                      f"{sp.size2()}; only column vectors are supported (use casadi.vec)")
        n = sp.numel()
        arr = np.asarray(box, dtype=float)
        arr = arr.reshape(1) if arr.ndim == 0 else arr
        if arr.shape == (n,):
            lo = hi = arr
        elif arr.shape == (n, 2):
            lo, hi = arr[:, 0], arr[:, 1]
        else:
            raise ParameterError(f"box {i} for input {fun.name_in(i)} has shape {arr.shape}; expected "
                                 f"({n}, 2) (lower, upper per entry) or ({n},) (a point)")
        if not (np.all(np.isfinite(arr)) and np.all(lo <= hi)):
            raise ParameterError(f"box {i} for input {fun.name_in(i)} must be finite with lower <= upper")
        out.append([_mk(from_float(float(lo[r])), from_float(float(hi[r]))) for r in sp.row()])
    return out


def enclose(fun: ca.Function, boxes: Sequence) -> list[np.ndarray]:
    """Sound interval enclosure of every output of a CasADi Function over a box.

    Parameters
    ----------
    fun : casadi.Function
        An SX Function (an MX Function is ``expand()``-ed first) whose inputs are
        column vectors.
    boxes : sequence of array_like
        One entry per input: shape ``(n_i, 2)`` (lower, upper per dense entry) or
        ``(n_i,)`` (a point).  Entries that are structural zeros are ignored.

    Returns
    -------
    list of numpy.ndarray
        Per output, a float array of shape ``(numel_j, 2)`` over the dense entries
        in column-major order (``numpy.asarray(DM).ravel(order="F")``): every
        exact value of the output for inputs in the box lies in ``[lo, hi]``.
        Structural zeros are exactly ``[0, 0]``.

    Raises
    ------
    CertificateError
        On an operation outside ``SUPPORTED_OPS``, a free symbol, or a domain
        violation (e.g. ``sqrt`` of an interval reaching below 0).
    ParameterError, ModelDimensionError
        On malformed boxes or non-column-vector inputs.
    """
    fun = _as_sx(fun)
    ins = _input_intervals(fun, boxes)
    outs = [np.zeros((fun.sparsity_out(j).numel(), 2)) for j in range(fun.n_out())]
    dense = [fun.sparsity_out(j).find() for j in range(fun.n_out())]
    missing = {(j, nz) for j in range(fun.n_out()) for nz in range(fun.nnz_out(j))}
    w = {}
    for k in range(fun.n_instructions()):
        op, i_k, o_k = fun.instruction_id(k), fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:  # input: (input index, nonzero), output: (work,)
            w[o_k[0]] = ins[i_k[0]][i_k[1]]
            continue
        if op == ca.OP_OUTPUT:  # input: (work,), output: (output index, nonzero)
            lo, hi = w[i_k[0]]._mpi_
            outs[o_k[0]][dense[o_k[0]][o_k[1]]] = (_down(lo), _up(hi))
            missing.discard((o_k[0], o_k[1]))
            continue
        if op == ca.OP_CONST:
            c = fun.instruction_constant(k)
            if math.isnan(c):
                raise CertificateError(f"interval enclosure: {fun.name()} has a NaN constant (instr. {k})")
            r = _pt(c)
        elif op in _UNARY:
            r = _UNARY[op](w[i_k[0]])
        elif op in _BINARY:
            r = _BINARY[op](w[i_k[0]], w[i_k[1]])
        elif op == ca.OP_PARAMETER:
            raise CertificateError(f"interval enclosure: {fun.name()} has free symbols {fun.free_sx()} "
                                   "(OP_PARAMETER) with no known range; make them inputs and give boxes")
        else:
            raise CertificateError(
                f"interval enclosure: {fun.name()} uses CasADi operation {_OP_NAMES.get(op, op)} "
                f"(instruction {k}), which the generic interval bound does not support, so the generic "
                "bound cannot be used; a model-supplied bound hook is needed")
        w[o_k[0]] = _WHOLE if fnan in r._mpi_ else r
    if missing:
        raise CertificateError(f"interval enclosure: output nonzeros {sorted(missing)} of {fun.name()} "
                               "were never written by the instruction list")
    return outs


def jacobian_enclosure(fun: ca.Function, wrt: int, boxes: Sequence) -> np.ndarray:
    """Sound entrywise enclosure of the Jacobian of output 0 over a box.

    Parameters
    ----------
    fun : casadi.Function
        SX (or expandable MX) Function with column-vector inputs.
    wrt : int
        Index of the input to differentiate with respect to.
    boxes : sequence of array_like
        As in :func:`enclose`.

    Returns
    -------
    numpy.ndarray
        Shape ``(n_out, n_in, 2)``: ``[..., 0] <= d out0 / d in_wrt <= [..., 1]``
        entrywise for every point of the box (``n_out`` = numel of output 0,
        flattened column-major like :func:`casadi.jacobian`).
    """
    fun = _as_sx(fun)
    if not 0 <= int(wrt) < fun.n_in():
        raise ParameterError(f"wrt must be an input index in [0, {fun.n_in()}); got {wrt!r}")
    xs = fun.sx_in()
    jac = ca.jacobian(fun.call(xs)[0], xs[int(wrt)])
    m, n = jac.shape
    enc = enclose(ca.Function(f"{fun.name()}_jac", xs, [jac]), boxes)[0]
    return enc.reshape(n, m, 2).transpose(1, 0, 2)


def deviation_norm_bound(enclosure: np.ndarray, A: np.ndarray) -> float:
    """Sound upper bound of ``sup ||J - A||_2`` over matrices ``J`` in an entrywise enclosure.

    Parameters
    ----------
    enclosure : numpy.ndarray
        Shape ``(m, n, 2)``, lower and upper bound per entry (e.g. from
        :func:`jacobian_enclosure`).
    A : numpy.ndarray
        Shape ``(m, n)``, the reference matrix.

    Returns
    -------
    float
        ``||D||_F`` rounded up, with ``D_ij = max(|lo_ij - A_ij|, |hi_ij - A_ij|)``;
        ``||J - A||_2 <= ||J - A||_F <= ||D||_F`` because ``|J_ij - A_ij| <= D_ij``.
        All arithmetic is done in mpmath intervals, so no float rounding is lost.
        ``inf`` if an endpoint is infinite.
    """
    enc, A = np.asarray(enclosure, dtype=float), np.asarray(A, dtype=float)
    if enc.ndim != 3 or enc.shape[2] != 2 or enc.shape[:2] != A.shape:
        raise ParameterError(f"enclosure must have shape (m, n, 2) and A (m, n); got {enc.shape}, {A.shape}")
    if np.isnan(enc).any() or np.isnan(A).any() or (enc[..., 0] > enc[..., 1]).any():
        raise ParameterError("enclosure and A must not contain NaN, and lower <= upper")
    if not (np.isfinite(enc).all() and np.isfinite(A).all()):
        return math.inf
    total = _ZERO
    for lo, hi, a in zip(enc[..., 0].ravel(), enc[..., 1].ravel(), A.ravel()):
        d = _hi(_hull(_IV.fabs(_pt(lo) - _pt(a)), _IV.fabs(_pt(hi) - _pt(a))))
        total = total + _mk(d, d) ** 2
    return _up(_hi(_IV.sqrt(total)))
