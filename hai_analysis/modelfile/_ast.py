"""The syntax tree of an expression: small frozen dataclasses, built by :mod:`._parse`.

Every node has ``pos`` (1-based line and column of the token that names it:
the operator of a chain, the name of a call, the ``[`` of an index) and
``depth`` (height of its subtree, bounded by
:data:`~hai_analysis.modelfile._grammar.MAX_DEPTH`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Union

__all__ = ["Pos", "Num", "Name", "Chain", "Signed", "Power", "Call", "Vector", "Slice", "Index", "Cond",
           "Reduce", "Node", "walk", "names_used"]

Pos = tuple[int, int]


@dataclass(frozen=True, slots=True)
class Num:
    """A number literal; ``value`` is an ``int`` for an integer literal (no ``.`` and no exponent)."""

    pos: Pos
    depth: int
    value: Union[int, float]


@dataclass(frozen=True, slots=True)
class Name:
    """A declared name: parameter, size, constant, signal, component, definition, index variable."""

    pos: Pos
    depth: int
    id: str


@dataclass(frozen=True, slots=True)
class Chain:
    """``first op1 x1 op2 x2 ...``, left-associative; ops all additive or all multiplicative."""

    pos: Pos
    depth: int
    first: "Node"
    rest: tuple[tuple[str, "Node", Pos], ...]


@dataclass(frozen=True, slots=True)
class Signed:
    """Unary ``-x`` or ``+x``."""

    pos: Pos
    depth: int
    op: str
    operand: "Node"


@dataclass(frozen=True, slots=True)
class Power:
    """``base ^ exponent`` (right-associative, binds tighter than unary minus)."""

    pos: Pos
    depth: int
    base: "Node"
    exponent: "Node"


@dataclass(frozen=True, slots=True)
class Call:
    """``func(args...)``: a whitelisted function or a function of the file's ``[functions]``."""

    pos: Pos
    depth: int
    func: str
    args: tuple["Node", ...]


@dataclass(frozen=True, slots=True)
class Vector:
    """``[a, b, c]``: the entries (scalars or column vectors) stacked into one column."""

    pos: Pos
    depth: int
    items: tuple["Node", ...]


@dataclass(frozen=True, slots=True)
class Slice:
    """``start:stop`` or ``start:stop:step`` inside an index; each part may be omitted."""

    pos: Pos
    depth: int
    start: "Node | None"
    stop: "Node | None"
    step: "Node | None"


@dataclass(frozen=True, slots=True)
class Index:
    """``target[s1]`` or ``target[s1, s2]`` (0-based)."""

    pos: Pos
    depth: int
    target: "Node"
    subs: tuple["Node | Slice", ...]


@dataclass(frozen=True, slots=True)
class Cond:
    """``left op right``: an integer comparison, only in the filter of a reduction."""

    pos: Pos
    depth: int
    op: str
    left: "Node"
    right: "Node"


@dataclass(frozen=True, slots=True)
class Reduce:
    """``sum(j = lo..hi [if conds], body)``, and ``prod``, ``vec``; ``hi`` is included."""

    pos: Pos
    depth: int
    kind: str
    var: str
    var_pos: Pos
    lo: "Node"
    hi: "Node"
    conds: tuple[Cond, ...]
    body: "Node"


Node = Union[Num, Name, Chain, Signed, Power, Call, Vector, Index, Reduce]


def _children(node) -> tuple:
    if isinstance(node, Chain):
        return (node.first,) + tuple(x for _op, x, _p in node.rest)
    if isinstance(node, Signed):
        return (node.operand,)
    if isinstance(node, Power):
        return (node.base, node.exponent)
    if isinstance(node, Call):
        return node.args
    if isinstance(node, Vector):
        return node.items
    if isinstance(node, Slice):
        return tuple(x for x in (node.start, node.stop, node.step) if x is not None)
    if isinstance(node, Index):
        return (node.target,) + node.subs
    if isinstance(node, Cond):
        return (node.left, node.right)
    if isinstance(node, Reduce):
        return (node.lo, node.hi) + node.conds + (node.body,)
    return ()


def walk(node) -> Iterator:
    """Every node of the tree, parents before children (iterative)."""
    stack = [node]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(reversed(_children(n)))


def names_used(node) -> set[str]:
    """Names and called functions that appear in the tree (index variables included)."""
    out = set()
    for n in walk(node):
        if isinstance(n, Name):
            out.add(n.id)
        elif isinstance(n, Call):
            out.add(n.func)
    return out
