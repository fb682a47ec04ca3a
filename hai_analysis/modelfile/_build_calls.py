"""Calls of the evaluator: whitelisted CasADi functions (:mod:`._functions`) and the file's ``[functions]``."""

from __future__ import annotations

import difflib

from ._errors import ModelFileDimensionError
from ._functions import FUNCTIONS
from ._values import MAX_RANGE, dims, sx

__all__ = ["call"]


def _arity(ev, node, n_args: int, allowed: tuple[int, ...] | str) -> None:
    ok = n_args >= 2 if allowed == "2+" else n_args in allowed
    if not ok:
        want = "two or more arguments" if allowed == "2+" else " or ".join(map(str, allowed)) + " argument(s)"
        doc = FUNCTIONS[node.func].doc if node.func in FUNCTIONS else ""
        raise ev._err(f"{node.func} takes {want}; got {n_args}", node.pos, fix=f"{node.func}: {doc}" if doc else "")


def _user(ev, node, loc):
    argnames, body, where = ev.decl.functions[node.func]
    if len(node.args) != len(argnames):
        raise ev._err(f"function '{node.func}' takes {len(argnames)} argument(s) ({', '.join(argnames)}); got "
                      f"{len(node.args)}", node.pos)
    if node.func in ev._active:
        raise ev._err(f"function '{node.func}' calls itself ({' -> '.join(ev._active + [node.func])})", node.pos,
                      fix="functions of a model file cannot be recursive")
    values = [ev._ev(a, loc) for a in node.args]
    return ev._enter(node.func, body, where, dict(zip(argnames, values)), node.pos)


def _not_a_function(ev, node, loc):
    f, d = node.func, ev.decl
    if f in loc or f in ev.signals or f in d.sizes or f in d.values or f in d.definitions:
        raise ev._err(f"'{f}' is a value, not a function", node.pos, fix=f"to multiply, write {f} * (...)")
    close = difflib.get_close_matches(f, list(FUNCTIONS) + list(d.functions), n=3)
    raise ev._err(f"unsupported function '{f}'", node.pos,
                  expected="one of " + ", ".join(sorted(FUNCTIONS)) + (", or a function of [functions]"),
                  fix=(f"did you mean {', '.join(repr(c) for c in close)}? " if close else "")
                  + "only whitelisted functions can be called; define others under [functions]")


def call(ev, node, loc):
    """``func(args...)``."""
    if node.func in ev.decl.functions:
        return _user(ev, node, loc)
    spec = FUNCTIONS.get(node.func)
    if spec is None:
        _not_a_function(ev, node, loc)
    n = len(node.args)
    kind = spec.kind
    if kind == "fill":
        _arity(ev, node, n, (1, 2))
        sizes = [ev._integer(a, loc, f"the size argument of {node.func}") for a in node.args]
        for s, a in zip(sizes, node.args):
            if not 1 <= s <= MAX_RANGE:
                raise ev._err(f"{node.func} size {s} must be between 1 and {MAX_RANGE}", a.pos)
        return spec.fun(*sizes)
    if kind == "map2":
        _arity(ev, node, n, (2,) if node.func == "atan2" else "2+")
        vals = [sx(ev._ev(a, loc)) for a in node.args]
        acc = vals[0]
        for v, a in zip(vals[1:], node.args[1:]):
            ev._same(node.func, acc, v, a.pos)
            acc = spec.fun(acc, v)
        return acc
    if kind == "dot":
        _arity(ev, node, n, (2,))
        a, b = (sx(ev._ev(x, loc)) for x in node.args)
        if a.shape != b.shape:
            raise ev._err(f"dimension mismatch in dot: the first argument is {dims(a)}, the second {dims(b)}",
                          node.pos, ModelFileDimensionError)
        return spec.fun(a, b)
    _arity(ev, node, n, (1,))
    v = ev._ev(node.args[0], loc)
    if kind == "numel":
        return 1 if isinstance(v, int) else int(v.numel())
    v = sx(v)
    if kind == "reduce":
        if node.func == "sum1" and v.size2() != 1:
            raise ev._err(f"sum1 takes a column vector; got {dims(v)}", node.args[0].pos, ModelFileDimensionError,
                          fix="use transpose(...) on a row vector")
        if node.func.startswith("norm") and v.size1() != 1 and v.size2() != 1:
            raise ev._err(f"{node.func} takes a vector; got {dims(v)}", node.args[0].pos, ModelFileDimensionError)
    return spec.fun(v)
