"""Expression text -> syntax tree (:mod:`._ast`), with errors that name line and column.

The lark LALR parser calls the tree builder bottom-up while it parses (no
recursion over the text), and the builder refuses trees deeper than
:data:`~._grammar.MAX_DEPTH`, so no input can exhaust the Python stack.
Every failure is an :class:`~._errors.ExpressionSyntaxError`; nothing else
escapes :func:`parse_expression`.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

from lark import Lark, Token, Transformer
from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedInput, UnexpectedToken, VisitError

from . import _ast as A
from ._errors import ExpressionSyntaxError, Where
from ._grammar import GRAMMAR, MAX_DEPTH, MAX_LENGTH

__all__ = ["parse_expression"]

_TERMINALS = {
    "ADDOP": "'+' or '-'", "MULOP": "'*', '/', '@', '//' or '%'", "CARET": "'^'", "COLON": "':'",
    "LSQB": "'['", "RSQB": "']'", "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "EQUAL": "'='",
    "RANGE": "'..'", "CMPOP": "a comparison", "NUMBER": "a number", "NAME": "a name", "SUM": "'sum'",
    "PROD": "'prod'", "VEC": "'vec'", "IF": "'if'", "AND": "'and'", "$END": "the end of the expression",
}
_MAX_INT_DIGITS = 15


class _Refused(Exception):
    def __init__(self, problem: str, pos, fix: str = "") -> None:
        super().__init__(problem)
        self.problem, self.pos, self.fix = problem, pos, fix


def _p(tok: Token) -> A.Pos:
    return (tok.line, tok.column)


def _depth(*nodes) -> int:
    d = 1 + max((n.depth for n in nodes if n is not None), default=0)
    if d > MAX_DEPTH:
        first = next(n for n in nodes if n is not None)
        raise _Refused(f"expression nested more than {MAX_DEPTH} levels deep", first.pos,
                       "split it into [definitions] or [functions]")
    return d


class _Build(Transformer):
    """Callbacks of the grammar's rules (names from ``_grammar.GRAMMAR``, never from user text)."""

    def number(self, c):
        tok = c[0]
        text = str(tok)
        if any(ch in text for ch in ".eE"):
            value = float(text)
            if value == float("inf"):
                raise _Refused(f"number {text} is too large", _p(tok), "use a value below 1e308")
        else:
            if len(text.lstrip("0")) > _MAX_INT_DIGITS:
                raise _Refused(f"integer literal {text} has more than {_MAX_INT_DIGITS} digits", _p(tok),
                               "write it as a float, e.g. 1.0e20")
            value = int(text)
        return A.Num(_p(tok), 1, value)

    def name(self, c):
        return A.Name(_p(c[0]), 1, str(c[0]))

    def _chain(self, c):
        if len(c) == 1:
            return c[0]
        rest = tuple((str(c[k]), c[k + 1], _p(c[k])) for k in range(1, len(c), 2))
        return A.Chain(rest[0][2], _depth(c[0], *(x for _o, x, _q in rest)), c[0], rest)

    chain_add = _chain
    chain_mul = _chain

    def signed(self, c):
        return A.Signed(_p(c[0]), _depth(c[1]), str(c[0]), c[1])

    def power(self, c):
        return A.Power(_p(c[1]), _depth(c[0], c[2]), c[0], c[2])

    def subscripts(self, c):
        return tuple(c)

    def slice2(self, c):
        return A.Slice(_p(c[1]), _depth(c[0], c[2], A.Num((0, 0), 0, 0)), c[0], c[2], None)

    def slice3(self, c):
        return A.Slice(_p(c[1]), _depth(c[0], c[2], c[4], A.Num((0, 0), 0, 0)), c[0], c[2], c[4])

    def index(self, c):
        target, tok, subs = c
        if len(subs) > 2:
            raise _Refused(f"{len(subs)} subscripts; an index has one (vector entries, matrix rows) or two "
                           "(matrix entries)", _p(tok))
        return A.Index(_p(tok), _depth(target, *subs), target, subs)

    def vector(self, c):
        items = tuple(x for x in c[1:] if x is not None)
        if not items:
            raise _Refused("empty vector []", _p(c[0]), "a vector literal needs at least one entry")
        return A.Vector(_p(c[0]), _depth(*items), items)

    def call(self, c):
        args = tuple(x for x in c[1:] if x is not None)
        return A.Call(_p(c[0]), _depth(*args, A.Num((0, 0), 0, 0)), str(c[0]), args)

    def reducer(self, c):
        return c[0]

    def condition(self, c):
        return A.Cond(_p(c[1]), _depth(c[0], c[2]), str(c[1]), c[0], c[2])

    def conditions(self, c):
        return tuple(x for x in c if isinstance(x, A.Cond))

    def reduction(self, c):
        kind, var, lo, _rng, hi, _if, conds, body = c
        conds = conds or ()
        return A.Reduce(_p(kind), _depth(lo, hi, body, *conds), str(kind), str(var), _p(var), lo, hi, conds, body)


@lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark(GRAMMAR, parser="lalr", lexer="contextual", maybe_placeholders=True, transformer=_Build())


def _end(text: str) -> A.Pos:
    lines = text.split("\n")
    return (len(lines), len(lines[-1]) + 1)


def _hint_char(ch: str) -> tuple[str, str]:
    if ch == ".":
        return ("there is no attribute access: '.' appears only inside a number (1.5) or a range (0..n-1)",
                "remove the '.'; call a whitelisted function instead of a method")
    if ch in "'\"`":
        return "strings are not part of the expression language", "use numbers and declared names only"
    if ch == "_":
        return ("a name cannot start or end with '_' or contain '__'",
                "use a declared name such as k_p (letters, digits, single underscores inside)")
    if ch in "=<>!":
        return ("comparisons appear only in the filter of sum/prod/vec (sum(i=0..n-1 if i != j, ...)), "
                "between integers", "use a smooth function (tanh, exp, ...) instead of a comparison")
    if ch == "#":
        return "comments are not allowed inside an expression", "put the comment on its own TOML line"
    return "", ""


def _describe(e: UnexpectedInput, text: str) -> tuple[str, A.Pos, str, str]:
    if isinstance(e, UnexpectedCharacters):
        ch = text[e.pos_in_stream] if 0 <= e.pos_in_stream < len(text) else "?"
        why, fix = _hint_char(ch)
        return f"unexpected character {ch!r}" + (f": {why}" if why else ""), (e.line, e.column), "", fix
    tok = e.token if isinstance(e, UnexpectedToken) else None
    accepted = (e.accepts or e.expected) if isinstance(e, UnexpectedToken) else (e.expected or ())
    expected = sorted({_TERMINALS.get(t, t) for t in accepted})
    exp = ", ".join(expected)
    if tok is None or tok.type == "$END":
        return "unexpected end of the expression", _end(text), exp, "complete or close the expression"
    pos = (tok.line, tok.column)
    why, fix = "", ""
    if tok.type == "CMPOP" or tok.type == "EQUAL":
        why, fix = _hint_char("=")
    elif tok.type == "COLON":
        why = "':' appears only in a slice x[a:b]"
    elif tok.type in ("SUM", "PROD", "VEC", "IF", "AND"):
        why = f"'{tok}' is a keyword"
    if expected == ["'='"]:
        fix = "sum, prod and vec take an index range: sum(j = 0..n-1, expr); sum1(v) adds the entries of a vector"
    what = f"{tok.type.lower()} {str(tok)!r}" if tok.type in ("NAME", "NUMBER") else repr(str(tok))
    return f"unexpected {what}" + (f": {why}" if why else ""), pos, exp, fix


def parse_expression(text: str, where: Where | None = None):
    """Parse one expression into a syntax tree.

    Parameters
    ----------
    text : str
        The expression (grammar in ``docs/model_files.md``).
    where : Where, optional
        File and key path, for messages.

    Returns
    -------
    Node
        The root of the tree (:mod:`hai_analysis.modelfile._ast`).

    Raises
    ------
    ExpressionSyntaxError
        With line and column of the offending character or token.

    Examples
    --------
    >>> parse_expression("k_p * (R - X[0])").pos
    (1, 5)
    >>> try:
    ...     parse_expression("x.__class__")
    ... except ExpressionSyntaxError as err:
    ...     print(err.line, err.column)
    1 2
    """
    where = replace(where or Where(), text=text if isinstance(text, str) else None)
    if not isinstance(text, str):
        raise ExpressionSyntaxError(f"an expression must be a string; got {type(text).__name__}", where,
                                    fix='write the expression in quotes, e.g. "k_p * (R - X)"')
    if len(text) > MAX_LENGTH:
        raise ExpressionSyntaxError(f"expression has {len(text)} characters; at most {MAX_LENGTH}", where,
                                    fix="split it into [definitions] or [functions]")
    if not text.strip():
        raise ExpressionSyntaxError("empty expression", where, (1, 1), expected="a number, a name or '('")
    try:
        return _parser().parse(text)
    except VisitError as exc:           # a callback refused (lark may wrap it)
        inner = exc.orig_exc
        if isinstance(inner, _Refused):
            raise ExpressionSyntaxError(inner.problem, where, inner.pos, fix=inner.fix) from None
        raise ExpressionSyntaxError(f"cannot read the expression: {inner}", where) from None
    except _Refused as exc:
        raise ExpressionSyntaxError(exc.problem, where, exc.pos, fix=exc.fix) from None
    except UnexpectedInput as exc:
        problem, pos, expected, fix = _describe(exc, text)
        raise ExpressionSyntaxError(problem, where, pos, expected=expected, fix=fix) from None
    except LarkError as exc:
        raise ExpressionSyntaxError(f"cannot read the expression: {exc}", where) from None
