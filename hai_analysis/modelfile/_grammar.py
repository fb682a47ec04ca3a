"""The expression grammar of model files (lark, LALR(1)).

An expression is arithmetic over numbers and declared names; nothing in it
can name a Python object.  The grammar has no strings, no attribute access
(a ``.`` after a name is a syntax error: the only dotted token is the range
``..``), no keyword arguments, no lambdas and no statements.  Names match
``[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*``, so a name can neither start nor
end with an underscore nor contain ``__``: dunder names are not even
tokens.  ``docs/model_files.md`` writes this grammar in EBNF.

Associative chains (``a + b - c``, ``a * b / c``) are flat lists, so a long
sum does not nest; nesting (parentheses, calls, powers, indices) is limited
by :data:`MAX_DEPTH` when the syntax tree is built.
"""

from __future__ import annotations

from functools import lru_cache

from lark import Lark

__all__ = ["GRAMMAR", "KEYWORDS", "NAME_PATTERN", "MAX_DEPTH", "MAX_LENGTH", "parser"]

#: Names of declared things (parameters, sizes, signals, components, ...).
NAME_PATTERN = r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*"
#: Words of the grammar that cannot be names.
KEYWORDS = ("sum", "prod", "vec", "if", "and")
#: Deepest nesting of an expression's syntax tree.
MAX_DEPTH = 100
#: Longest expression text (characters).
MAX_LENGTH = 20_000

GRAMMAR = r"""
?start: expr

?expr: term (ADDOP term)*             -> chain_add
?term: unary (MULOP unary)*           -> chain_mul
?unary: power
      | ADDOP unary                   -> signed
?power: postfix
      | postfix CARET unary           -> power
?postfix: atom
        | postfix LSQB subscripts "]" -> index

subscripts: subscript ("," subscript)*
?subscript: expr
          | [expr] COLON [expr]                -> slice2
          | [expr] COLON [expr] COLON [expr]   -> slice3

?atom: NUMBER                                  -> number
     | NAME                                    -> name
     | "(" expr ")"
     | LSQB [expr ("," expr)*] "]"             -> vector
     | NAME "(" [expr ("," expr)*] ")"         -> call
     | reducer "(" NAME "=" expr RANGE expr [IF conditions] "," expr ")"  -> reduction

reducer: SUM | PROD | VEC

conditions: condition (AND condition)*
condition: expr CMPOP expr

SUM: "sum"
PROD: "prod"
VEC: "vec"
IF: "if"
AND: "and"
ADDOP: "+" | "-"
MULOP: "*" | "//" | "/" | "@" | "%"
CARET: "^"
COLON: ":"
LSQB: "["
RANGE: ".."
CMPOP: "==" | "!=" | "<=" | ">=" | "<" | ">"
NUMBER: /[0-9]+(\.[0-9]+)?([eE][+-]?[0-9]+)?/
NAME: /""" + NAME_PATTERN + r"""/

%ignore /[ \t\f\r\n]+/
"""


@lru_cache(maxsize=1)
def parser() -> Lark:
    """The LALR(1) parser (built once)."""
    return Lark(GRAMMAR, parser="lalr", lexer="contextual", maybe_placeholders=True, start="start")
