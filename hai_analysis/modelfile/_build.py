"""Syntax tree + declared names -> CasADi SX.

A value is a Python ``int`` (structural: integer literals, sizes, index
variables, and ``+ - * // %`` of these; usable as an index or a range bound)
or a ``casadi.SX`` (everything else; an ``int`` used in arithmetic with an
SX becomes an SX constant).  Shapes are checked before CasADi sees an
operation, so every mismatch is reported with both sides; names are looked
up in three layers: local (index variables, function arguments), the
signals the key receives, and the file's declarations.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca

from . import _ast as A
from ._errors import ModelFileDimensionError, ModelFileError, Where
from ._functions import FUNCTIONS
from ._grammar import KEYWORDS
from ._values import MAX_INT, MAX_NODES, Value, dims as _dims, sx as _sx
from . import _build_calls, _build_index

__all__ = ["Declarations", "Evaluator"]

@dataclass
class Declarations:
    """The file's declarations, shared by every key of one model.

    Attributes
    ----------
    sizes : mapping of str to int
    values : mapping of str to casadi.SX
        Parameters (symbols), constants and ``pi``.
    definitions : mapping of str to (Node, Where)
    functions : mapping of str to (argument names, Node, Where)
    elsewhere : mapping of str to str
        Signal names and where they are available (for messages).
    scoped : frozenset of str
        Component names of signals (aliases: available only where their signal is).
    memo : dict
        Values of definitions that use no signal, built once per model (so that
        two keys using one definition share its graph, as a Python model does).
    """

    sizes: Mapping[str, int] = field(default_factory=dict)
    values: Mapping[str, ca.SX] = field(default_factory=dict)
    definitions: Mapping[str, tuple] = field(default_factory=dict)
    functions: Mapping[str, tuple] = field(default_factory=dict)
    elsewhere: Mapping[str, str] = field(default_factory=dict)
    scoped: frozenset = frozenset()
    nodes: int = 0
    memo: dict = field(default_factory=dict)
    _pure: dict = field(default_factory=dict)

    def pure(self, name: str) -> bool:
        """Whether definition or function ``name`` uses no signal (then a definition is built once per model)."""
        if name in self._pure:
            return self._pure[name]
        self._pure[name] = False                       # a cycle is reported by the evaluator
        entry = self.definitions.get(name) or self.functions.get(name)
        node = entry[0] if name in self.definitions else entry[1]
        used = A.names_used(node)
        ok = not (used & (set(self.elsewhere) | self.scoped)) and all(
            self.pure(u) for u in used if u in self.definitions or u in self.functions)
        self._pure[name] = ok
        return ok

    def declared(self, name: str) -> bool:
        """Whether ``name`` is declared at file level (or is a whitelisted function or keyword)."""
        return (name in self.sizes or name in self.values or name in self.definitions or name in self.functions
                or name in FUNCTIONS or name in KEYWORDS)


class Evaluator:
    """Evaluates syntax trees of one key (or one block) into CasADi values.

    Parameters
    ----------
    decl : Declarations
    signals : mapping of str to value
        The signals (and their component names) the key receives.
    where : Where
        File and key, for messages.
    receives : str
        Sentence naming what the key receives (for messages).
    """

    def __init__(self, decl: Declarations, signals: Mapping[str, Value], where: Where, receives: str = "") -> None:
        self.decl, self.signals, self.receives = decl, dict(signals), receives
        self._where, self._trail = where, []
        self._memo: dict[str, Value] = {}
        self._active: list[str] = []

    # --- errors ---------------------------------------------------------------------------------
    def _err(self, problem: str, pos, cls=ModelFileError, expected: str = "", fix: str = ""):
        if self._trail:
            problem += " [" + "; ".join(self._trail) + "]"
        return cls(problem, self._where, pos, expected=expected, fix=fix)

    def _visible(self, loc) -> list[str]:
        d = self.decl
        return sorted(set(loc) | set(self.signals) | set(d.sizes) | set(d.values) | set(d.definitions))

    # --- entry points -----------------------------------------------------------------------------
    def evaluate(self, node, where: Where | None = None) -> Value:
        """The value of a syntax tree (``where``: the key it came from)."""
        if where is not None:
            self._where = where
        try:
            return self._ev(node, {})
        except ModelFileError:
            raise
        except RecursionError:
            raise self._err("definitions and functions are nested too deeply", None) from None
        except (RuntimeError, NotImplementedError, TypeError, OverflowError) as exc:  # CasADi's own refusal
            first = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise self._err(f"CasADi could not build the expression: {first}", None) from None

    # --- nodes ------------------------------------------------------------------------------------
    def _ev(self, node, loc) -> Value:
        self.decl.nodes += 1
        if self.decl.nodes > MAX_NODES:
            raise self._err(f"the model needs more than {MAX_NODES} expression evaluations to build", node.pos,
                            fix="reduce the ranges of nested sum/prod/vec")
        return self._DISPATCH[type(node)](self, node, loc)

    def _num(self, node: A.Num, loc) -> Value:
        return node.value if isinstance(node.value, int) else ca.SX(node.value)

    def _name(self, node: A.Name, loc) -> Value:
        k, d = node.id, self.decl
        for layer in (loc, self.signals, d.sizes, d.values):
            if k in layer:
                return layer[k]
        if k in d.definitions:
            return self._definition(k, node.pos)
        if k in d.functions or k in FUNCTIONS:
            raise self._err(f"'{k}' is a function, not a value", node.pos, fix=f"call it: {k}(...)")
        if k in d.elsewhere:
            raise self._err(f"symbol '{k}' is not available here (this expression receives "
                            f"{self.receives or 'no signals'})", node.pos,
                            fix=f"'{k}' is a signal of {d.elsewhere[k]}; it is not an input of this key")
        close = difflib.get_close_matches(k, self._visible(loc), n=3)
        raise self._err(f"unknown symbol '{k}'", node.pos,
                        expected="a declared name: " + (self.receives + "; " if self.receives else "")
                        + "a parameter, size, constant or definition of the file",
                        fix=(f"did you mean {', '.join(repr(c) for c in close)}? Otherwise d" if close else "D")
                        + f"eclare it, e.g. [parameters.{k}] value = ... (or under [constants] or [definitions])")

    def _definition(self, k: str, pos) -> Value:
        memo = self.decl.memo if self.decl.pure(k) else self._memo
        if k in memo:
            return memo[k]
        if k in self._active:
            raise self._err(f"definition '{k}' refers to itself ({' -> '.join(self._active + [k])})", pos,
                            fix="definitions must not form a cycle")
        node, where = self.decl.definitions[k]
        value = self._enter(k, node, where, {}, pos)
        memo[k] = value
        return value

    def _enter(self, k: str, node, where: Where, loc, pos) -> Value:
        outer = self._where
        self._trail.append(f"used in {outer.key or 'an expression'} at line {pos[0]}, column {pos[1]}")
        self._active.append(k)
        self._where = where
        try:
            return self._ev(node, loc)
        finally:
            self._where = outer
            self._active.pop()
            self._trail.pop()

    def _chain(self, node: A.Chain, loc) -> Value:
        acc = self._ev(node.first, loc)
        for op, x, pos in node.rest:
            acc = self._binary(op, acc, self._ev(x, loc), pos)
        return acc

    def _binary(self, op: str, a: Value, b: Value, pos) -> Value:
        if isinstance(a, int) and isinstance(b, int) and op in ("+", "-", "*", "//", "%"):
            if op in ("//", "%") and b == 0:
                raise self._err(f"integer division by zero in '{op}'", pos)
            r = {"+": a + b, "-": a - b, "*": a * b}.get(op) if op in "+-*" else (a // b if op == "//" else a % b)
            if abs(r) > MAX_INT:
                raise self._err(f"integer {r} is larger than {MAX_INT}", pos)
            return r
        if op in ("//", "%"):
            raise self._err(f"'{op}' needs integer operands (literals, sizes, index variables); got {_dims(a)} "
                            f"and {_dims(b)} that are not integers", pos, fix="use '/' for real division")
        a, b = _sx(a), _sx(b)
        if op == "@":
            if a.size2() != b.size1():
                raise self._err(f"dimension mismatch in '@': the left side is {_dims(a)}, the right side is "
                                f"{_dims(b)}", pos, ModelFileDimensionError,
                                fix="a matrix product needs columns(left) == rows(right)")
            return ca.mtimes(a, b)
        self._same(op, a, b, pos)
        if op == "/" and any(b[k].is_constant() and float(b[k]) == 0.0 for k in range(b.numel())):
            raise self._err("division by zero: the divisor is the constant 0", pos,
                            fix="check the divisor (CasADi would turn x / 0 into +inf whatever the sign of x)")
        return a + b if op == "+" else a - b if op == "-" else a * b if op == "*" else a / b

    def _same(self, op: str, a: ca.SX, b: ca.SX, pos) -> None:
        if a.shape != b.shape and not a.is_scalar() and not b.is_scalar():
            raise self._err(f"dimension mismatch in '{op}': the left side is {_dims(a)}, the right side is "
                            f"{_dims(b)}", pos, ModelFileDimensionError,
                            fix="index or slice one side (x[0], x[0:2]) so both have the same size, or make one "
                                "side a scalar")

    def _signed(self, node: A.Signed, loc) -> Value:
        v = self._ev(node.operand, loc)
        return v if node.op == "+" else -v

    def _power(self, node: A.Power, loc) -> Value:
        a, b = self._ev(node.base, loc), self._ev(node.exponent, loc)
        if isinstance(a, int) and isinstance(b, int) and 0 <= b <= 64:
            r = a ** b
            if abs(r) <= MAX_INT:
                return r
        a, b = _sx(a), _sx(b)
        self._same("^", a, b, node.pos)
        return a ** b

    def _vector(self, node: A.Vector, loc) -> Value:
        items = []
        for item in node.items:
            v = _sx(self._ev(item, loc))
            if v.size2() != 1:
                raise self._err(f"a vector entry must be a scalar or a column vector; got {_dims(v)}", item.pos,
                                ModelFileDimensionError, fix="use transpose(...) on a row, or index a matrix")
            items.append(v)
        return ca.vertcat(*items)

    _index = _build_index.index
    _reduce = _build_index.reduce
    _integer = _build_index.integer
    _call = _build_calls.call
    _DISPATCH: dict = {}


Evaluator._DISPATCH = {A.Num: Evaluator._num, A.Name: Evaluator._name, A.Chain: Evaluator._chain,
                       A.Signed: Evaluator._signed, A.Power: Evaluator._power, A.Vector: Evaluator._vector,
                       A.Index: Evaluator._index, A.Reduce: Evaluator._reduce, A.Call: Evaluator._call}
