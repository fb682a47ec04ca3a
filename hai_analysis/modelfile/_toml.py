"""Reading the TOML text: decoding errors with the file name, key positions, and typed access to tables.

:class:`Locator` finds the line and column of each key's value by a light
scan of the text (``tomllib`` gives values, not positions), so that every
error can point into the file.  :class:`Table` reads one table: each
accessor checks a type, names the key path on failure, and :meth:`Table.done`
refuses keys the format does not know (with the closest known key).
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from typing import Any

from ._errors import ModelFileError, ModelFileParameterError, Where
from ._grammar import KEYWORDS, NAME_PATTERN

__all__ = ["decode", "Locator", "Table", "is_name"]

_NAME = re.compile(NAME_PATTERN + r"\Z")
_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_-]+|"[^"]*")(?:\s*\.\s*(?:[A-Za-z0-9_-]+|"[^"]*"))*)\s*=\s*""")
_INLINE_KEY = re.compile(r"""(?:[{,]\s*)([A-Za-z0-9_-]+)\s*=\s*""")


def is_name(text) -> bool:
    """Whether ``text`` can name something in a model file."""
    return isinstance(text, str) and bool(_NAME.match(text)) and text not in KEYWORDS


def _split(key: str) -> list[str]:
    return [k.strip().strip('"') for k in re.findall(r'"[^"]*"|[^.]+', key)]


class Locator:
    """Line and column (1-based) of the value of each key path of a TOML text."""

    def __init__(self, text: str) -> None:
        self.pos: dict[str, tuple[int, int]] = {}
        table: list[str] = []
        lines = text.split("\n")
        k = 0
        while k < len(lines):
            line = lines[k]
            h = _HEADER.match(line)
            if h and not line.lstrip().startswith("[["):
                table = _split(h.group(1))
                self.pos.setdefault(".".join(table), (k + 1, 1))
                k += 1
                continue
            m = _KEY.match(line)
            if m:
                path = table + _split(m.group(1))
                col = m.end() + 1
                rest = line[m.end():]
                for q in ('"""', "'''"):
                    if rest.startswith(q):
                        if rest == q:                      # the string starts on the next line
                            self.pos[".".join(path)] = (k + 2, 1)
                        else:
                            self.pos[".".join(path)] = (k + 1, col + 3)
                        if rest.count(q) < 2:              # skip to the closing quotes
                            k += 1
                            while k < len(lines) and q not in lines[k]:
                                k += 1
                        break
                else:
                    quoted = rest[:1] in ('"', "'")
                    self.pos[".".join(path)] = (k + 1, col + 1 if quoted else col)
                    if rest.startswith("{"):
                        for im in _INLINE_KEY.finditer(rest):
                            sub = rest[im.end():]
                            c = m.end() + im.end() + 1
                            self.pos[".".join(path + [im.group(1)])] = (k + 1, c + 1 if sub[:1] in "\"'" else c)
            k += 1

    def where(self, file: str, key: str, text: str | None = None) -> Where:
        """A :class:`Where` for ``key`` (its value's position when found, else its table's)."""
        parts = key.split(".")
        for n in range(len(parts), 0, -1):
            p = self.pos.get(".".join(parts[:n]))
            if p is not None:
                exact = n == len(parts)
                return Where(file, key, text, p[0], p[1] if exact else None)
        return Where(file, key, text)


def decode(text: str, file: str) -> dict:
    """``tomllib.loads`` with a :class:`ModelFileError` naming the file on bad TOML."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ModelFileError("nesting is too deep for the TOML parser (it ran out of stack)", Where(file),
                             fix="flatten the tables and arrays (a model file needs only a few levels)") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+), column (\d+)", str(exc))
        where = Where(file, None, None, int(m.group(1)), int(m.group(2))) if m else Where(file)
        raise ModelFileError(f"not valid TOML: {exc}", where, fix="see https://toml.io for the syntax") from None


class Table:
    """Typed, checked access to one TOML table at key path ``path``."""

    def __init__(self, data: Any, path: str, file: str, loc: Locator) -> None:
        self.path, self.file, self.loc = path, file, loc
        if not isinstance(data, dict):
            raise ModelFileError(f"must be a table; got {type(data).__name__}", self.where(),
                                 fix=f"write [{path}] followed by its keys")
        self.data, self._used = data, set()

    def key(self, k: str) -> str:
        """Full key path of ``k``."""
        return f"{self.path}.{k}" if self.path else k

    def where(self, k: str | None = None, text: str | None = None) -> Where:
        """Location of the table or of one of its keys."""
        return self.loc.where(self.file, self.key(k) if k else self.path, text)

    def error(self, k: str | None, problem: str, fix: str = "", cls=ModelFileError) -> ModelFileError:
        return cls(problem, self.where(k), fix=fix)

    def has(self, k: str) -> bool:
        return k in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def raw(self, k: str, default=None, *, required: bool = False, what: str = ""):
        self._used.add(k)
        if k not in self.data:
            if required:
                raise self.error(None, f"missing key '{k}'" + (f" ({what})" if what else ""),
                                 fix=f"add {k} = ... under [{self.path}]")
            return default
        return self.data[k]

    def sub(self, k: str, *, required: bool = False, what: str = "") -> "Table | None":
        v = self.raw(k, None, required=required, what=what)
        return None if v is None else Table(v, self.key(k), self.file, self.loc)

    def string(self, k: str, default: str | None = None, *, required: bool = False, what: str = "") -> str | None:
        v = self.raw(k, default, required=required, what=what)
        if v is not None and not isinstance(v, str):
            raise self.error(k, f"must be a string; got {type(v).__name__} {v!r}", fix=f'write {k} = "..."')
        return v

    def name(self, k: str, default=None, *, required: bool = False, what: str = "") -> str | None:
        v = self.string(k, default, required=required, what=what)
        if v is not None and not is_name(v):
            raise self.error(k, f"{v!r} is not a valid name", fix=name_rule())
        return v

    def names(self, k: str, default=(), *, required: bool = False) -> tuple[str, ...]:
        v = self.raw(k, None, required=required)
        if v is None:
            return tuple(default)
        if not isinstance(v, list) or not all(is_name(x) for x in v):
            raise self.error(k, f"must be a list of names; got {v!r}", fix=name_rule())
        return tuple(v)

    def boolean(self, k: str, default: bool = False) -> bool:
        v = self.raw(k, default)
        if not isinstance(v, bool):
            raise self.error(k, f"must be true or false; got {v!r}")
        return v

    def number(self, k: str, default=None, *, required: bool = False, positive: bool = False) -> float | None:
        v = self.raw(k, default, required=required)
        if v is None:
            return None
        return check_number(v, self, k, positive)

    def done(self) -> None:
        """Refuse keys that were never read (typos)."""
        for k in self.data:
            if k not in self._used:
                close = difflib.get_close_matches(k, sorted(self._used), n=1)
                raise self.error(k, f"unknown key '{k}' in [{self.path}]",
                                 fix=(f"did you mean '{close[0]}'? " if close else "")
                                 + f"known keys here: {', '.join(sorted(self._used))}")


def name_rule() -> str:
    return ("a name is letters and digits with single underscores inside ([A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*), "
            f"not a keyword ({', '.join(KEYWORDS)})")


def check_number(v, table: Table, k: str, positive: bool = False) -> float:
    """A finite float (``positive``: > 0), else a located :class:`ModelFileParameterError`."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise table.error(k, f"must be a number; got {type(v).__name__} {v!r}", cls=ModelFileParameterError)
    v = float(v)
    if not math.isfinite(v):
        raise table.error(k, f"must be finite; got {v}", fix="write a finite number", cls=ModelFileParameterError)
    if positive and not v > 0:
        raise table.error(k, f"must be positive; got {v:g}", fix="write a value > 0", cls=ModelFileParameterError)
    return v
