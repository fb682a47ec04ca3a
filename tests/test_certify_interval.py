"""Interval enclosure of CasADi SX Functions (hai_analysis.certify._interval)."""

from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from hai_analysis._errors import CertificateError, ModelDimensionError, ParameterError
from hai_analysis.certify._interval import deviation_norm_bound, enclose, jacobian_enclosure

#: Slack for CasADi's own float evaluation error (the enclosure bounds the exact real value).
EVAL_TOL = 1e-12
EXACT_TOL = 1e-15
N_POINTS = 2000

X = ca.SX.sym("x", 3)
Y = ca.SX.sym("y", 3)
EXPRESSIONS = {
    "poly": X[0] ** 3 - 2 * X[0] * X[1] + X[2] ** 4 - 0.5,
    "poly_prod": (X[0] + X[1]) ** 2 * X[2] - Y[0] * Y[1] * Y[2],
    "tanh": ca.tanh(2 * X[0] - X[1]),
    "exp": ca.exp(X[0] + X[1]) - ca.exp(-Y[2]),
    "sincos": ca.sin(X[0]) * ca.cos(X[1]) + ca.sin(3 * Y[0]),
    "sqrt_pos": ca.sqrt(X[2] ** 2 + 0.1) + ca.sqrt(1.5 + ca.sin(X[0])),
    "norm2": ca.norm_2(X),
    "fminmax": ca.fmin(X[0], X[1]) + ca.fmax(X[1], Y[2]),
    "division": X[0] / (2 + X[1] ** 2),
    "indicator": 0.5 * (1 - ca.tanh(3 * (ca.norm_2(X - Y) - 1))),
    "vector": ca.vertcat(ca.atan(X[0]), ca.sinh(X[1]), ca.cosh(X[2]), ca.fabs(X[0] - Y[0])),
}


def _random_box(rng, n, spread=2.0):
    centre = rng.uniform(-spread, spread, n)
    half = rng.uniform(0.01, 1.0, n)
    return np.column_stack([centre - half, centre + half])


def _assert_contains(fun, boxes, rng, n=N_POINTS):
    enc = enclose(fun, boxes)
    pts = [rng.uniform(b[:, 0], b[:, 1], size=(n, b.shape[0])).T for b in boxes]
    vals = fun.map(n)(*pts)
    vals = [vals] if fun.n_out() == 1 else vals
    for e, v in zip(enc, vals):
        v = np.asarray(v)
        tol = EVAL_TOL * (1 + np.abs(v))
        assert np.all(e[:, [0]] - tol <= v) and np.all(v <= e[:, [1]] + tol)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", sorted(EXPRESSIONS))
def test_random_points_lie_in_enclosure(name, seed):
    rng = np.random.default_rng(seed)
    fun = ca.Function(name, [X, Y], [EXPRESSIONS[name]])
    _assert_contains(fun, [_random_box(rng, 3), _random_box(rng, 3)], rng)


def test_mx_function_is_expanded_and_enclosed():
    rng = np.random.default_rng(5)
    x, y = ca.MX.sym("x", 2), ca.MX.sym("y", 2)
    fun = ca.Function("ind", [x, y], [0.5 * (1 - ca.tanh(3 * (ca.norm_2(x - y) - 1)))])
    _assert_contains(fun, [_random_box(rng, 2, 1.0), _random_box(rng, 2, 1.0)], rng)


def test_more_ops_are_contained():
    rng = np.random.default_rng(7)
    x = ca.SX.sym("x", 2)
    outs = ca.vertcat(ca.asin(x[0] / 4), ca.acos(x[1] / 4), ca.tan(x[0] / 3), ca.sign(x[0]),
                      ca.if_else(x[0] > x[1], x[0], x[1] ** 2), ca.atan2(x[1], x[0]), 1 / (3 + x[1]),
                      ca.constpow(x[1] + 4, 2.5), x[0] ** 3, ca.log(x[1] + 4), ca.floor(x[0]),
                      ca.logic_and(x[0] < 1, x[1] >= 0), ca.logic_or(x[0] == 0, x[1] != 1))
    fun = ca.Function("ops", [x], [outs])
    for _ in range(5):
        _assert_contains(fun, [_random_box(rng, 2, 2.0)], rng)


def test_sq_is_tight_and_cse_simplifies_x_times_x():
    x = ca.SX.sym("x")
    box = [np.array([[-1.0, 2.0]])]
    # CasADi rewrites x*x to sq(x) at construction, so both give the tight range.
    for expr in (x ** 2, x * x):
        fun = ca.Function("f", [x], [expr])
        ops = [fun.instruction_id(k) for k in range(fun.n_instructions())]
        assert ops == [ca.OP_INPUT, ca.OP_SQ, ca.OP_OUTPUT]
        assert np.allclose(enclose(fun, box)[0], [[0.0, 4.0]], rtol=0, atol=EXACT_TOL)


def test_dependency_effect_on_products():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    box = np.array([[-1.0, 2.0]])
    # x * fmin(x, 3) equals x*x on [-1, 2], but interval multiplication forgets the dependency.
    f = ca.Function("f", [x], [x * ca.fmin(x, 3)])
    assert np.allclose(enclose(f, [box])[0], [[-2.0, 4.0]], rtol=0, atol=EXACT_TOL)
    g = ca.Function("g", [x, y], [x * y])
    assert np.allclose(enclose(g, [box, box])[0], [[-2.0, 4.0]], rtol=0, atol=EXACT_TOL)


@pytest.mark.parametrize("name", sorted(EXPRESSIONS))
def test_point_box_is_narrow_around_value(name):
    rng = np.random.default_rng(11)
    fun = ca.Function(name, [X, Y], [EXPRESSIONS[name]])
    px, py = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
    enc = enclose(fun, [px, py])[0]
    val = np.asarray(fun(px, py)).ravel()
    assert np.all(enc[:, 1] - enc[:, 0] <= 1e-12)
    assert np.all(enc[:, 0] - 1e-12 <= val) and np.all(val <= enc[:, 1] + 1e-12)


@pytest.mark.parametrize("t", [1e-300, 3e-10, -1e-3, 0.7, -25.0])
def test_tanh_sinh_points_are_tight_relative(t):
    x = ca.SX.sym("x")
    fun = ca.Function("f", [x], [ca.tanh(x), ca.sinh(x)])
    for enc, exact in zip(enclose(fun, [np.array([t])]), (np.tanh(t), np.sinh(t))):
        lo, hi = enc[0]
        assert hi - lo <= 4 * np.spacing(abs(exact))  # at most 4 ulps wide
        assert lo - 2 * np.spacing(abs(exact)) <= exact <= hi + 2 * np.spacing(abs(exact))  # numpy's own error


def test_sparse_column_input_uses_nonzero_rows():
    s = ca.SX.sym("s", ca.Sparsity.triplet(3, 1, [0, 2], [0, 0]))
    fun = ca.Function("f", [s], [s[0] + 10 * s[2], s])
    box = np.array([[1.0, 2.0], [100.0, 200.0], [3.0, 4.0]])  # entry 1 is a structural zero: ignored
    total, dense = enclose(fun, [box])
    assert total.tolist() == [[31.0, 42.0]]
    assert dense.tolist() == [[1.0, 2.0], [0.0, 0.0], [3.0, 4.0]]


def test_outward_rounding_brackets_the_exact_rational():
    x = ca.SX.sym("x")
    lo, hi = enclose(ca.Function("third", [x], [x / 3]), [np.array([1.0])])[0][0]
    assert Fraction(lo) < Fraction(1, 3) < Fraction(hi)  # tolerance: exact (1/3 is no float)
    assert np.nextafter(lo, np.inf) >= np.nextafter(hi, -np.inf)  # at most 2 ulps wide


def test_constant_and_structural_zero_outputs_are_exact():
    x = ca.SX.sym("x", 2)
    m = ca.SX(2, 2)
    m[0, 0], m[1, 1] = x[0] * x[1], 2.5
    fun = ca.Function("f", [x], [ca.SX(3.25), m, ca.SX(3, 1), ca.vertcat(x[1], 0, -1.5)])
    box = np.array([[1.0, 2.0], [3.0, 4.0]])
    c, mat, zeros, vec = enclose(fun, [box])
    assert c.tolist() == [[3.25, 3.25]]
    assert mat.tolist() == [[3.0, 8.0], [0.0, 0.0], [0.0, 0.0], [2.5, 2.5]]
    assert zeros.tolist() == [[0.0, 0.0]] * 3
    assert vec.tolist() == [[3.0, 4.0], [0.0, 0.0], [-1.5, -1.5]]
    # Column-major dense order, as numpy.asarray(DM).ravel(order="F").
    val = np.asarray(fun([1.5, 3.5])[1]).ravel(order="F")
    assert np.all(mat[:, 0] <= val) and np.all(val <= mat[:, 1])


def test_division_by_interval_containing_zero_is_whole_line():
    x = ca.SX.sym("x")
    enc = enclose(ca.Function("f", [x], [1 / x, 2 / x]), [np.array([[-1.0, 1.0]])])
    assert all(e.tolist() == [[-np.inf, np.inf]] for e in enc)


def test_jacobian_of_linear_map_is_exact():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 4))
    x = ca.SX.sym("x", 4)
    enc = jacobian_enclosure(ca.Function("lin", [x], [ca.mtimes(ca.DM(A), x)]), 0, [_random_box(rng, 4)])
    assert enc.shape == (3, 4, 2)
    assert np.allclose(enc[..., 0], A, rtol=0, atol=1e-14) and np.allclose(enc[..., 1], A, rtol=0, atol=1e-14)


def test_jacobian_enclosure_contains_analytic_jacobian():
    rng = np.random.default_rng(4)
    x = ca.SX.sym("x", 2)
    enc = jacobian_enclosure(ca.Function("f", [x], [ca.vertcat(x[0] ** 2 + x[1], ca.sin(x[1]))]), 0,
                             [np.array([[-1.0, 0.5], [0.2, 2.0]])])
    for p in rng.uniform([-1.0, 0.2], [0.5, 2.0], size=(500, 2)):
        jac = np.array([[2 * p[0], 1.0], [0.0, np.cos(p[1])]])
        assert np.all(enc[..., 0] - EVAL_TOL <= jac) and np.all(jac <= enc[..., 1] + EVAL_TOL)


def test_jacobian_wrt_second_input():
    x, y = ca.SX.sym("x", 2), ca.SX.sym("y", 3)
    fun = ca.Function("f", [x, y], [ca.vertcat(x[0] * y[2], y[0] - y[1])])
    enc = jacobian_enclosure(fun, 1, [np.array([[1.0, 2.0], [0.0, 0.0]]), np.zeros(3)])
    assert enc[..., 0].tolist() == [[0.0, 0.0, 1.0], [1.0, -1.0, 0.0]]
    assert enc[..., 1].tolist() == [[0.0, 0.0, 2.0], [1.0, -1.0, 0.0]]


def test_deviation_norm_bound_dominates_spectral_norm():
    rng = np.random.default_rng(6)
    x = ca.SX.sym("x", 3)
    f = ca.vertcat(ca.tanh(x[0] * x[1]) + x[2] ** 2, ca.sin(x[0]) * ca.exp(-x[2]))
    fun = ca.Function("f", [x], [f])
    jac = ca.Function("J", [x], [ca.jacobian(f, x)])
    box = _random_box(rng, 3, 1.0)
    A = np.asarray(jac(box.mean(axis=1)))
    bound = deviation_norm_bound(jacobian_enclosure(fun, 0, [box]), A)
    assert np.isfinite(bound)
    for p in rng.uniform(box[:, 0], box[:, 1], size=(500, 3)):
        assert np.linalg.norm(np.asarray(jac(p)) - A, 2) <= bound * (1 + EVAL_TOL)


def test_deviation_norm_bound_small_cases():
    A = np.array([[1.0, -2.0]])
    assert deviation_norm_bound(np.stack([A, A], axis=-1), A) == 0.0
    enc = np.stack([A - [[3.0, 0.0]], A + [[0.0, 4.0]]], axis=-1)
    assert 5.0 <= deviation_norm_bound(enc, A) <= 5.0 * (1 + 1e-15)
    with pytest.raises(ParameterError):
        deviation_norm_bound(enc, np.zeros((2, 1)))


@pytest.mark.parametrize("op,expr", [("OP_ERF", ca.erf), ("OP_ASINH", ca.asinh)])
def test_unsupported_op_names_the_op(op, expr):
    x = ca.SX.sym("x")
    with pytest.raises(CertificateError, match=op) as info:
        enclose(ca.Function("f", [x], [expr(x) + 1]), [np.array([[0.0, 1.0]])])
    assert "hook" in str(info.value) and "generic bound cannot be used" in str(info.value)


@pytest.mark.parametrize("op,expr", [("OP_SQRT", ca.sqrt), ("OP_LOG", ca.log)])
def test_negative_domain_raises_naming_op_and_interval(op, expr):
    x = ca.SX.sym("x")
    with pytest.raises(CertificateError, match=op) as info:
        enclose(ca.Function("f", [x], [expr(x - 1)]), [np.array([[0.5, 2.0]])])
    assert "[-0.5, 1.0]" in str(info.value)


def test_free_symbol_and_bad_boxes_raise():
    x, p = ca.SX.sym("x"), ca.SX.sym("p")
    with pytest.raises(CertificateError, match="OP_PARAMETER"):
        enclose(ca.Function("f", [x], [x + p], {"allow_free": True}), [np.array([1.0])])
    with pytest.raises(ModelDimensionError, match="column vectors"):
        enclose(ca.Function("g", [ca.SX.sym("r", 1, 2)], [0]), [np.zeros((2, 2))])
    fun = ca.Function("h", [ca.SX.sym("v", 2)], [1])
    for bad in ([np.zeros((3, 2))], [np.array([[1.0, 0.0], [0.0, 1.0]])], [], [np.array([np.nan, 0.0])]):
        with pytest.raises(ParameterError):
            enclose(fun, bad)
