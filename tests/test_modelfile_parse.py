"""Model files (issue 11): the expression parser is a whitelist, errors are located, nothing is executed.

Hostile inputs with a sentinel file, every kind of bad input with its message and type, and
property-based tests (hypothesis, derandomized): random well-formed expressions agree with a direct
numpy evaluation of the same tree; random text parses or fails with the package's error, never another
exception.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, reject, settings
from hypothesis import strategies as st

from hai_analysis import HaiError, ModelDefinitionError, ModelDimensionError, ParameterError
from hai_analysis.modelfile import (ExpressionSyntaxError, ModelFileDimensionError, ModelFileError,
                                    ModelFileParameterError, build_expression, load_model, loads_model,
                                    parse_expression)

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ROOT / "examples" / "models" / "linear_hai.toml"
BASE = LINEAR.read_text()
PACKAGE = ROOT / "hai_analysis" / "modelfile"


def _variant(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def _line_of(text: str, needle: str) -> int:
    return next(k + 1 for k, line in enumerate(text.split("\n")) if needle in line)


def _fails(text: str, cls=ModelFileError) -> ModelFileError:
    with pytest.raises(cls) as info:
        loads_model(text, "bad.toml")
    return info.value


# --- hostile input: nothing is executed -----------------------------------------------------------------

HOSTILE = [
    ("__import__('os').system('touch {s}')", (1, 1)),
    ("(lambda: 1)()", (1, 8)),
    ("x.__class__", (1, 2)),
    ("__builtins__", (1, 1)),
    ("open('{s}', 'w')", (1, 6)),
    ("exec('import os')", (1, 6)),
    ("x if x else x", (1, 3)),
    ("x; import os", (1, 2)),
    ("[x for x in X]", (1, 4)),
    ("getattr(x, '__class__')", (1, 12)),
    ("x[0].real", (1, 5)),
    ("1 +\n  x.__dict__", (2, 4)),
]


@pytest.mark.parametrize("text, pos", HOSTILE)
def test_hostile_expression_is_a_syntax_error_and_runs_nothing(tmp_path, text, pos):
    sentinel = tmp_path / "sentinel"
    text = text.format(s=sentinel)
    with pytest.raises(ExpressionSyntaxError) as info:
        parse_expression(text)
    assert (info.value.line, info.value.column) == pos
    assert f"line {pos[0]}, column {pos[1]}" in str(info.value)
    # the same text as an expression of a model file: a located error naming file and key
    bad = _variant('h_a = "x"', "h_a = '''" + text + "'''")
    err = _fails(bad, ExpressionSyntaxError)
    assert err.file == "bad.toml" and err.key == "blocks.dynamics.h_a" and (err.line, err.column) == pos
    assert str(err).startswith(f"bad.toml:{_line_of(bad, 'h_a = ') + pos[0] - 1}:")
    assert not sentinel.exists()


def test_hostile_file_on_disk_runs_nothing(tmp_path):
    sentinel = tmp_path / "sentinel"
    path = tmp_path / "evil.toml"
    path.write_text(_variant('f_a = "[v, k_x * (R - x) - k_v * v]"',
                             f"f_a = \"__import__('os').system('touch {sentinel}')\""))
    with pytest.raises(ExpressionSyntaxError) as info:
        load_model(path)
    err = info.value
    assert (err.line, err.column) == (1, 1) and err.key == "blocks.dynamics.f_a"
    line = _line_of(path.read_text(), "f_a = ")
    assert str(err).startswith(f"{path}:{line}:8: blocks.dynamics.f_a:")
    assert not sentinel.exists()


def test_hostile_names_in_declarations_are_refused(tmp_path):
    err = _fails(_variant("[parameters.k_x]", "[parameters.__import__]"))
    assert err.key == "parameters.__import__" and "not a valid name" in str(err)
    err = _fails(_variant('name = "linear_hai"', "name = \"os.system('ls')\""))
    assert err.key == "model.name" and "Python identifier" in str(err)
    err = _fails(_variant('tau = "h_status"', 'tau = "__class__"'))
    assert err.key == "triggers.plant.tau"


def test_loader_source_has_no_dynamic_execution():
    """No eval/exec/compile/getattr/__import__ calls and no pickle/importlib/sympy imports in the loader."""
    banned_calls = {"eval", "exec", "compile", "getattr", "setattr", "__import__", "globals", "locals"}
    banned_modules = {"pickle", "importlib", "sympy", "marshal", "dill", "subprocess", "os", "builtins"}
    for src in PACKAGE.glob("*.py"):
        tree = ast.parse(src.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in banned_calls, f"{src.name}:{node.lineno} calls {node.func.id}"
            if isinstance(node, ast.Import):
                assert not {a.name.split(".")[0] for a in node.names} & banned_modules, src.name
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                assert node.module.split(".")[0] not in banned_modules, src.name


# --- each kind of bad input: type, message, file, key, line, column ------------------------------------

def test_unknown_symbol():
    bad = _variant('f_a = "[v, k_x * (R - x) - k_v * v]"', 'f_a = "[v, k_x * (R - x) - k_y * v]"')
    err = _fails(bad)
    assert (err.key, err.line, err.column) == ("blocks.dynamics.f_a", 1, 21)
    line = _line_of(bad, "f_a = ")
    assert str(err).startswith(f"bad.toml:{line}:28: blocks.dynamics.f_a: unknown symbol 'k_y'")
    assert "did you mean 'k_x', 'k_v'" in str(err) and "[parameters.k_y]" in str(err)


def test_signal_that_the_key_does_not_receive():
    err = _fails(_variant('h_a = "x"', 'h_a = "T[0]"'))
    assert "symbol 'T' is not available here (this expression receives X (x, v))" in str(err)
    assert "blocks.trust" in err.fix
    err = _fails(_variant('W = "e_m[0]^2"', 'W = "e_m[0]^2 + X[0]"'))
    assert err.key == "triggers.plant.W" and (err.line, err.column) == (1, 12)


def test_dimension_mismatch_reports_both_sides():
    err = _fails(_variant('h_a = "x"', 'h_a = "X + [1, 2, 3]"'), ModelFileDimensionError)
    assert isinstance(err, ModelDimensionError)
    assert "the left side is 2x1 (a column vector), the right side is 3x1 (a column vector)" in str(err)
    assert (err.key, err.line, err.column) == ("blocks.dynamics.h_a", 1, 3)
    err = _fails(_variant('f_a = "[v, k_x * (R - x) - k_v * v]"', 'f_a = "[v, k_x * (R - x) - k_v * v, 0]"'),
                 ModelFileDimensionError)
    assert "has 3 entries but the state X" in str(err) and "has 2" in str(err) and err.key == "blocks.dynamics.f_a"
    err = _fails(_variant('V = "sigma_status^2 * (Ya[0] - y_star)^2"', 'V = "X"'), ModelFileDimensionError)
    assert "V must be a scalar; got 2x1" in str(err) and err.key == "triggers.plant.V"
    err = _fails(_variant('h_a = "x"', 'h_a = "X[2]"'), ModelFileDimensionError)
    assert "index 2 is out of range for 'X', which has 2 entries (valid: 0..1, 0-based)" in str(err)
    assert (err.line, err.column) == (1, 3)


def test_unsupported_function():
    err = _fails(_variant('h_a = "x"', 'h_a = "eval(x)"'))
    assert "unsupported function 'eval'" in str(err) and "tanh" in err.expected
    assert (err.key, err.line, err.column) == ("blocks.dynamics.h_a", 1, 1)
    err = _fails(_variant('h_a = "x"', 'h_a = "tanhh(x)"'))
    assert "did you mean 'tanh'" in str(err)
    err = _fails(_variant('h_a = "x"', 'h_a = "sin(x, x)"'))
    assert "sin takes 1 argument(s); got 2" in str(err)


def test_missing_block_and_missing_keys():
    err = _fails(_variant("[blocks.performance]", "[blocks.performanc]"))
    assert "missing block [blocks.performance]" in str(err) and "P, f_p" in str(err)
    err = _fails(_variant('h_a = "x"\n', ""))
    assert err.key == "blocks.dynamics" and "missing key 'h_a'" in str(err)
    err = _fails(_variant('h_a = "x"', 'h_a = "x"\nh_b = "x"'))
    assert err.key == "blocks.dynamics.h_b" and "did you mean 'h_a'" in str(err)
    err = _fails(_variant("[triggers.commander]", "[triggers.commandr]"))
    assert "unknown key 'commandr'" in str(err)


def test_bad_parameter_values():
    err = _fails(_variant('value = 4.0\nunit = "1/s^2"', 'value = nan\nunit = "1/s^2"'), ModelFileParameterError)
    assert isinstance(err, ParameterError) and isinstance(err, ModelDefinitionError)
    assert err.key == "parameters.k_x.value" and "must be finite; got nan" in str(err)
    bad = _variant('value = 4.0\nunit = "1/s"', 'value = -4.0\nunit = "1/s"')
    err = _fails(bad, ModelFileParameterError)
    assert err.key == "parameters.k_v.value" and "must be positive; got -4" in str(err)
    assert str(err).startswith(f"bad.toml:{_line_of(bad, 'value = -4.0')}:9:")
    err = _fails(_variant("value = 0.2\n", 'value = "0.2"\n'), ModelFileParameterError)
    assert "must be a number" in str(err)
    err = _fails(_variant("value = 0.2\n", "value = true\n"), ModelFileParameterError)
    assert "must be a number" in str(err)


def test_zero_tau():
    # a tau parameter declared positive: refused where it is declared
    err = _fails(_variant('value = 0.5\nunit = "s"', 'value = 0.0\nunit = "s"'), ModelFileParameterError)
    assert err.key == "parameters.h_intervention.value" and "must be positive" in str(err)
    # a tau parameter not declared positive: refused by the trigger that uses it
    bad = _variant('value = 0.1\nunit = "s"\ndescription = "minimum inter-sample time of the plant (status) '
                   'sampler"\npositive = true', 'value = 0.0\nunit = "s"')
    err = _fails(bad, ModelFileParameterError)
    assert err.key == "triggers.plant.tau" and "tau parameter 'h_status' has value 0" in str(err)
    assert str(err).startswith(f"bad.toml:{_line_of(bad, 'tau = ' + chr(34) + 'h_status')}:8:")


def test_duplicate_names():
    err = _fails(_variant("[definitions]\n", '[definitions]\nk_x = "1"\n'))
    assert "duplicate name 'k_x': declared as a parameter (parameters.k_x) and as a definition" in str(err)
    err = _fails(_variant('X = { dim = 2, components = ["x", "v"] }', 'X = { dim = 2, components = ["x", "k_v"] }'))
    assert "duplicate name 'k_v'" in str(err) and err.key == "blocks.dynamics.X"
    err = _fails(_variant("[definitions]\n", '[definitions]\nYa = "1"\n'))
    assert "it is a signal of the loop" in str(err)
    err = _fails(_variant("[definitions]\n", '[definitions]\nsin = "1"\n'))
    assert "built-in function" in str(err)


def test_other_structural_errors():
    err = _fails(_variant('name = "linear_hai"', 'name = "linear-hai"'))
    assert "Fix: use 'linear_hai'" in str(err)
    err = _fails(_variant('name = "linear_hai"', "name = linear_hai"))
    assert "not valid TOML" in str(err) and str(err).startswith(f"bad.toml:{_line_of(BASE, 'name = ')}:")
    err = _fails(_variant("region_radius = 0.1", "region_radius = 0.0"), ModelFileParameterError)
    assert err.key == "certification.region_radius" and "positive" in str(err)
    err = _fails(_variant('kappa = ["performance_rate",', 'kappa = ["performance_ratex",'))
    assert err.key == "blocks.trust.kappa"
    err = _fails(_variant('tau = "h_intervention"', 'tau = "h_status"'))
    assert "share the tau parameter 'h_status'" in str(err) and err.key == "triggers.commander.tau"


def test_errors_inside_definitions_and_functions_name_their_key():
    err = _fails(_variant('y_star = "intervention_offset / (1.0 - intervention_gain / x_goal)"',
                          'y_star = "intervention_offset / (1.0 - intervention_gain / x_gaol)"'))
    assert err.key == "definitions.y_star" and (err.line, err.column) == (1, 50)
    assert "used in triggers.plant.V at line 1, column 27" in str(err)
    err = _fails(_variant('y_star = "intervention_offset / (1.0 - intervention_gain / x_goal)"',
                          'y_star = "y_two"\ny_two = "y_star + 1"'))
    assert "refers to itself (y_star -> y_two -> y_star)" in str(err)
    err = _fails(_variant("[definitions]\n", '[functions.f]\nargs = ["a"]\nbody = "f(a)"\n\n[definitions]\n')
                 .replace('h_a = "x"', 'h_a = "f(x)"'))
    assert "function 'f' calls itself" in str(err)


def test_multiline_expression_positions():
    bad = _variant('V = "sigma_status^2 * (Ya[0] - y_star)^2"',
                   'V = """\nsigma_status^2 *\n  (Ya[0] - y_stat)^2"""')
    err = _fails(bad)
    assert (err.line, err.column) == (2, 12)
    assert str(err).startswith(f"bad.toml:{_line_of(bad, '  (Ya[0] - y_stat)')}:12:")


# --- the expression language itself -----------------------------------------------------------------------

X3 = ca.SX.sym("v", 3)
M23 = ca.SX.sym("M", 2, 3)
SYMS = {"x": ca.SX.sym("x"), "y": ca.SX.sym("y"), "z": ca.SX.sym("z"), "v": X3, "M": M23}


def _value(text, **extra):
    e = build_expression(text, {**SYMS, **extra}, sizes={"n": 3})
    f = ca.Function("f", [SYMS["x"], SYMS["y"], X3, M23], [e])
    return np.asarray(f(0.5, -2.0, [1.0, 2.0, 3.0], np.arange(6.0).reshape(3, 2).T))


@pytest.mark.parametrize("text, expected", [
    ("-x^2", -0.25), ("2^-1", 0.5), ("2^3^2", 512.0), ("x - y - 1", 1.5), ("8 / 4 / 2", 1.0),
    ("sum(j = 0..n-1, v[j]^2)", 14.0), ("prod(j = 0..n-1, v[j])", 6.0), ("sum(j = 1..0, v[j])", 0.0),
    ("sum(i = 0..n-1 if i != 1, v[i])", 4.0), ("sum(i = 0..n-1 if i >= 1 and i < 2, v[i])", 2.0),
    ("vec(i = 0..n-1, v[i] * i)", [[0.0], [2.0], [6.0]]), ("v[1:]", [[2.0], [3.0]]), ("v[::2]", [[1.0], [3.0]]),
    ("[x, v[0:2]]", [[0.5], [1.0], [2.0]]), ("M[1]", [[1.0], [3.0], [5.0]]), ("M[1, 2]", 5.0),
    ("M @ v", [[16.0], [22.0]]), ("norm_2([3, 4])", 5.0), ("sumsqr(v)", 14.0), ("sum1(v)", 6.0),
    ("dot(v, v)", 14.0), ("min(x, y, 0)", -2.0), ("max(v, 2)", [[2.0], [2.0], [3.0]]),
    ("numel(v) * 2", 6.0), ("zeros(n)", [[0.0], [0.0], [0.0]]), ("abs(y) + sqrt(4)", 4.0),
    ("v[n // 2] + 7 % 3", 3.0), ("atan2(1, 1) * 4", math.pi), ("cos(pi)", -1.0), ("1.5e1 - 15", 0.0),
])
def test_expression_values(text, expected):
    assert np.allclose(_value(text), expected, rtol=0, atol=1e-14)


@pytest.mark.parametrize("text, cls, needle", [
    ("x > 0", ExpressionSyntaxError, "comparisons appear only in the filter"),
    ("x == y", ExpressionSyntaxError, "comparisons appear only"),
    ("sum(v)", ExpressionSyntaxError, "sum1(v) adds the entries"),
    ("v[x]", ModelFileError, "an index must be an integer"),
    ("v[0:0]", ModelFileDimensionError, "slice 0:0 does not select"),
    ("v[n/3]", ModelFileError, "use // for integer division"),
    ("x // 2", ModelFileError, "needs integer operands"),
    ("sum(x = 0..2, x)", ModelFileError, "hides a name"),
    ("vec(j = 1..0, v[j])", ModelFileError, "vec over an empty range"),
    ("sum(j = 0..1000000, 1)", ModelFileError, "more than 100000 values"),
    ("sin", ModelFileError, "is a function, not a value"),
    ("x(1)", ModelFileError, "is a value, not a function"),
    ("norm_2(M)", ModelFileDimensionError, "takes a vector"),
    ("[M]", ModelFileDimensionError, "a vector entry must be"),
    ("M @ M", ModelFileDimensionError, "dimension mismatch in '@'"),
    ("x[0][0][0, 0, 0]", ExpressionSyntaxError, "3 subscripts"),
    ("(" * 120 + "x" + ")" * 120 + "^2" * 120, ExpressionSyntaxError, "nested more than 100 levels"),
    ("1" * 30, ExpressionSyntaxError, "more than 15 digits"),
    ("1e400", ExpressionSyntaxError, "too large"),
    ("", ExpressionSyntaxError, "empty expression"),
    ("[]", ExpressionSyntaxError, "empty vector"),
    ("x +", ExpressionSyntaxError, "unexpected end"),
    ("x / (1 - 1)", ModelFileError, "division by zero"),
])
def test_expression_errors(text, cls, needle):
    with pytest.raises(cls) as info:
        build_expression(text, SYMS, sizes={"n": 3})
    assert needle in str(info.value)


def test_deep_but_flat_chains_do_not_recurse():
    text = " + ".join(["x"] * 5000)
    e = build_expression(text, SYMS)
    assert float(ca.Function("f", [SYMS["x"]], [e])(1.0)) == 5000.0


# --- property-based tests ---------------------------------------------------------------------------------

NAMES = ("x", "y", "z")
_LEVEL = {"atom": 4, "pow": 3, "neg": 2, "mul": 1, "add": 0}


# A generated node is (text, precedence level, numpy oracle, index variables bound inside).
def _num():
    return st.sampled_from(["0", "1", "2", "3", "0.5", "1.25", "2.5e-1", "10"]).map(
        lambda s: (s, "atom", lambda env, v=np.float64(s): v, frozenset()))


def _name():
    return st.sampled_from(NAMES).map(lambda n: (n, "atom", lambda env, n=n: env[n], frozenset()))


def _paren(node, need: bool) -> str:
    return f"({node[0]})" if need else node[0]


def _binary(op, a, b):
    level = "add" if op in "+-" else "mul"
    p = _LEVEL[level]
    text = f"{_paren(a, _LEVEL[a[1]] < p)} {op} {_paren(b, _LEVEL[b[1]] <= p)}"
    fa, fb = a[2], b[2]
    fn = {"+": lambda e: fa(e) + fb(e), "-": lambda e: fa(e) - fb(e), "*": lambda e: fa(e) * fb(e),
          "/": lambda e: fa(e) / fb(e)}[op]
    return (text, level, fn, a[3] | b[3])


def _power(a, k):
    text = f"{_paren(a, _LEVEL[a[1]] < 4)}^{k}"
    return (text, "pow", lambda e, fa=a[2]: np.power(fa(e), np.float64(k)), a[3])


def _neg(a):
    return (f"-{_paren(a, _LEVEL[a[1]] < 2)}", "neg", lambda e, fa=a[2]: -fa(e), a[3])


def _trig(f):
    # sin/cos of a huge argument is ill-conditioned (argument reduction differs between libraries): not a point
    return lambda v: f(v) if abs(v) < 1e6 else np.nan


_UNARY = {
    "sin": _trig(np.sin), "cos": _trig(np.cos), "tanh": np.tanh, "atan": np.arctan, "exp": np.exp, "abs": np.abs,
    "sqrt": lambda v: np.sqrt(np.abs(v)), "log": lambda v: np.log(1.0 + np.abs(v)),
}
_WRAP = {"sqrt": "sqrt(abs({}))", "log": "log(1 + abs({}))"}


def _call(name, a):
    text = _WRAP.get(name, name + "({})").format(a[0])
    return (text, "atom", lambda e, fa=a[2], f=_UNARY[name]: f(fa(e)), a[3])


def _call2(name, a, b):
    bound = a[3] | b[3]
    if name == "norm_2":
        return (f"norm_2([{a[0]}, {b[0]}])", "atom",
                lambda e, fa=a[2], fb=b[2]: np.sqrt(fa(e) * fa(e) + fb(e) * fb(e)), bound)
    if name == "sumsqr":
        return (f"sumsqr([{a[0]}, {b[0]}])", "atom", lambda e, fa=a[2], fb=b[2]: fa(e) * fa(e) + fb(e) * fb(e),
                bound)
    f = {"min": np.minimum, "max": np.maximum}[name]      # NaN propagates: such points are skipped
    return (f"{name}({a[0]}, {b[0]})", "atom", lambda e, fa=a[2], fb=b[2]: f(fa(e), fb(e)), bound)


def _pick(a, b, k):
    return (f"[{a[0]}, {b[0]}][{k}]", "atom", lambda e, fs=(a[2], b[2]): fs[k](e), a[3] | b[3])


def _reduce(kind, a, hi):
    var = f"j{len(a[3])}"            # not bound anywhere inside the body
    text = f"{kind}({var} = 0..{hi}, {_paren(a, _LEVEL[a[1]] < 1)} * {var} + 1)"

    def fn(e, fa=a[2]):
        terms = [fa(e) * np.float64(j) + 1 for j in range(hi + 1)]
        acc = terms[0]
        for t in terms[1:]:
            acc = acc + t if kind == "sum" else acc * t
        return acc
    return (text, "atom", fn, a[3] | {var})


def _extend(children):
    ops = st.sampled_from("+-*/")
    return st.one_of(
        st.tuples(ops, children, children).map(lambda t: _binary(*t)),
        st.tuples(children, st.integers(-3, 4)).map(lambda t: _power(*t)),
        children.map(_neg),
        st.tuples(st.sampled_from(sorted(_UNARY)), children).map(lambda t: _call(*t)),
        st.tuples(st.sampled_from(["min", "max", "norm_2", "sumsqr"]), children, children).map(lambda t: _call2(*t)),
        st.tuples(children, children, st.integers(0, 1)).map(lambda t: _pick(*t)),
        st.tuples(st.sampled_from(["sum", "prod"]), children, st.integers(0, 3)).map(lambda t: _reduce(*t)),
    )


EXPRESSIONS = st.recursive(st.one_of(_num(), _name()), _extend, max_leaves=12)
POINTS = st.lists(st.tuples(*(st.floats(-3, 3, allow_nan=False) for _ in NAMES)), min_size=1, max_size=5)
SCALARS = {n: ca.SX.sym(n) for n in NAMES}


@settings(max_examples=500, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(EXPRESSIONS, POINTS)
def test_random_expressions_agree_with_numpy(expr, points):
    text, _level, oracle, _bound = expr
    try:
        e = build_expression(text, SCALARS)
    except ModelFileError as err:           # the only refusal of a well-formed expression over scalars
        assert "division by zero" in str(err), text
        reject()
    f = ca.Function("f", [SCALARS[n] for n in NAMES], [e])
    checked = 0
    for pt in points:
        with np.errstate(all="ignore"):
            want = float(oracle(dict(zip(NAMES, map(np.float64, pt)))))
        if not math.isfinite(want) or abs(want) > 1e12:
            continue
        got = float(f(*pt))
        assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9), (text, pt, got, want)
        checked += 1
    assume(checked > 0)


EXPR_CHARS = st.sampled_from(list("xyvMn0123456789.+-*/^@%()[],:=<>!_ '\"") + ["sum(", "vec(", "..", "if ",
                                                                                 "sin(", "norm_2(", "__", "\n"])


@settings(max_examples=1000, derandomize=True, deadline=None)
@given(st.one_of(st.text(max_size=40), st.lists(EXPR_CHARS, max_size=25).map("".join)))
def test_random_text_parses_or_raises_the_package_error(text):
    try:
        parse_expression(text)
    except ExpressionSyntaxError as err:
        assert err.line is None or err.line >= 1
        return
    try:
        build_expression(text, {"x": SYMS["x"], "v": X3, "M": M23}, sizes={"n": 3})
    except ModelFileError:
        pass


@settings(max_examples=150, derandomize=True, deadline=None)
@given(st.integers(0, len(BASE) - 1), st.integers(0, 12), st.text(max_size=6))
def test_mutated_model_files_load_or_raise_the_package_error(start, length, insert):
    text = BASE[:start] + insert + BASE[start + length:]
    try:
        loads_model(text, "mutated.toml")
    except HaiError:
        pass
