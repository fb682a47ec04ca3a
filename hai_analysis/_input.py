"""The one input layer: every data file the toolkit reads (loop files, certificates, sweep specs) goes through here.

Before parsing, a file's size is checked against :data:`MAX_FILE_BYTES`
(:data:`MAX_TOML_BYTES` for TOML, whose parser is pure Python) and a TOML
file is scanned for dotted keys deeper than :data:`MAX_DEPTH` (``tomllib``
takes quadratic time and memory in the number of parts of one key).  While
parsing, JSON ``NaN``/``Infinity`` are refused and duplicate keys marked
(JSON readers would silently keep the last; TOML refuses them itself).
After parsing, one pass refuses nesting deeper than :data:`MAX_DEPTH` (a
parser's ``RecursionError`` on a deeper file becomes the same error), the
duplicate keys, and numbers that are not finite or beyond the float range.
Every error is the caller's typed error
(:class:`~hai_analysis._errors.ParameterError` by default,
:class:`~hai_analysis._errors.CertificateError` for certificates) and names
the file, the key path where it applies and the fix.  Strict types of the
values (a number is a number, never a string or a boolean) are checked by
each reader, with :func:`is_number`.
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import HaiError, ParameterError

__all__ = ["MAX_FILE_BYTES", "MAX_TOML_BYTES", "MAX_DEPTH", "MAX_HORIZON", "MAX_TAU", "input_error", "key_path",
           "is_number", "read_text", "load_json", "load_toml", "load_data"]

#: Largest JSON file read (bytes): far above any certificate (the largest shipped one is 22 kB).
MAX_FILE_BYTES = 50 * 1024 ** 2
#: Largest TOML file read (bytes): loop files and sweep specs need a few kB.
MAX_TOML_BYTES = 5 * 1024 ** 2
#: Deepest nesting of arrays and tables (and most parts of one dotted TOML key); files need at most 7.
MAX_DEPTH = 32

#: Longest simulated time accepted by a command or a sweep (s): a 4000 s run of the paper's example took
#: 27 s (measured), so a run at this cap takes about a minute.
MAX_HORIZON = 1e4
#: Largest minimum inter-sample time accepted (s), when no horizon bounds it (``--set`` of a tau parameter).
MAX_TAU = MAX_HORIZON

_MB = 1024 ** 2
# strings (replaced by a placeholder) and comments (removed) of a TOML text, left to right
_TOML_STRINGS = re.compile(r'"""(?:\\.|[^\\])*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:\\.|[^"\\\n])*"|\'[^\'\n]*\'|#[^\n]*')
# characters that may appear inside one dotted key (bare-key characters, blanks, dots)
_KEY_CHARS = np.zeros(256, dtype=bool)
for _c in b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_- \t.":
    _KEY_CHARS[_c] = True


def input_error(path, problem: str, fix: str, *, error: type[HaiError] = ParameterError, key: str | None = None,
                expected: str | None = None) -> HaiError:
    """An error ``"<file>: <problem> (at <key>); expected <what>. Fix: <fix>"`` of the type ``error``.

    Parameters
    ----------
    path : path or None
        The file (left out when None).
    problem, fix : str
        What is wrong and how to fix it.
    error : type
        The typed error to build (a subclass of :class:`~hai_analysis._errors.HaiError`).
    key : str, optional
        Key path where the problem is, e.g. ``A[0][1]`` or ``sweep.tau.num``.
    expected : str, optional
        What the file should be, e.g. ``"a certificate"``.

    Returns
    -------
    HaiError
    """
    where = f" (at {key})" if key else ""
    what = f"; expected {expected}" if expected else ""
    head = f"{path}: " if path is not None else ""
    return error(f"{head}{problem.rstrip('.')}{where}{what}. Fix: {fix}")


def key_path(parts) -> str:
    """Key path of nested keys and indices: ``("sweep", "tau", 0)`` -> ``sweep.tau[0]``.

    Parameters
    ----------
    parts : iterable of str or int

    Returns
    -------
    str
    """
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "the top level"


#: A decimal number as written on a command line: digits, one optional point, an optional exponent; no
#: underscores (Python's ``float("1_0")`` is 10), no ``nan``/``inf``, no hex.
_DECIMAL = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")


def strict_number(text: str, *, integer: bool = False) -> float | int | None:
    """The number ``text`` spells in plain decimal notation (finite), or None.

    ``float()`` and ``int()`` accept more than a person means by a number: ``1_0`` (10), ``nan``, ``inf``,
    ``infinity``, surrounding whitespace.  Command-line values and overrides go through here instead.
    """
    t = str(text).strip()
    if integer:
        return int(t) if _INTEGER.fullmatch(t) and len(t.lstrip("+-").lstrip("0")) <= 18 else None
    if not _DECIMAL.fullmatch(t):
        return None
    value = float(t)
    return value if np.isfinite(value) else None


def is_number(value: Any) -> bool:
    """True for a real number that is not a boolean (``int``, ``float``, numpy integers and floats)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def read_text(path, *, expected: str, error: type[HaiError] = ParameterError, limit: int = MAX_FILE_BYTES) -> str:
    """Read a UTF-8 text file after checking that it exists, is a file and is at most ``limit`` bytes.

    Parameters
    ----------
    path : path
    expected : str
        What the file should be (named in every message).
    error : type
        Typed error raised on any failure.
    limit : int
        Largest size accepted, in bytes.

    Returns
    -------
    str

    Raises
    ------
    HaiError
        Of type ``error``: missing, a folder, too large, unreadable or not UTF-8.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise input_error(path, "no such file", "check the path", error=error, expected=expected) from None
    except OSError as exc:
        raise input_error(path, f"cannot be read ({exc.strerror})", "check the path and its permissions",
                          error=error, expected=expected) from None
    if not os.path.isfile(p):
        raise input_error(path, "is a folder, not a file", "give the path of the file itself", error=error,
                          expected=expected)
    if st.st_size > limit:
        raise input_error(path, f"the file has {st.st_size / _MB:.1f} MB, above the limit of {limit / _MB:g} MB",
                          "give a smaller file (this limit is hai_analysis._input's size limit)", error=error,
                          expected=expected)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise input_error(path, f"cannot be read ({exc.strerror})", "check the path and its permissions",
                          error=error, expected=expected) from None
    if len(raw) > limit:      # the file grew after stat
        raise input_error(path, f"the file is above the limit of {limit / _MB:g} MB", "give a smaller file",
                          error=error, expected=expected)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise input_error(path, f"is not UTF-8 text (byte {exc.start} cannot be decoded)",
                          "give a text file saved as UTF-8 (is this a binary file?)", error=error,
                          expected=expected) from None


class _Duplicate(dict):
    """A JSON object in which a key was given twice (marked by the parser, reported by :func:`_walk`)."""

    duplicate: str = ""


def _pairs(pairs):
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    seen: set = set()
    dup = next(k for k, _ in pairs if k in seen or seen.add(k))
    marked = _Duplicate(out)
    marked.duplicate = dup
    return marked


class _BadNumber(ValueError):
    pass


def _constant(name: str):
    raise _BadNumber(f"{name} is not a JSON number")


_BIG = 2 ** 1023          # integers beyond the float range cannot become numbers of a matrix or a certificate


def _walk(data, path, *, error, expected) -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH`, duplicate keys and non-finite numbers, with the key path."""
    if not isinstance(data, (dict, list)):          # a file holding one value (issue 10: was a TypeError here)
        if (type(data) is float and not math.isfinite(data)) or (type(data) is int and not -_BIG <= data <= _BIG):
            raise input_error(path, "the number is not finite (or beyond the float range)", "write finite numbers",
                              error=error, expected=expected)
        return
    stack = [(data, ())]
    while stack:
        node, parts = stack.pop()
        if isinstance(node, _Duplicate):
            raise input_error(path, f"key {node.duplicate!r} is given twice", "keep only one of them (a JSON "
                              "reader would silently use the last)", error=error,
                              key=key_path(parts + (node.duplicate,)), expected=expected)
        if len(parts) >= MAX_DEPTH:
            shown = key_path(parts[:6]) + ("..." if len(parts) > 6 else "")
            raise input_error(path, f"nesting is deeper than {MAX_DEPTH} levels", "flatten the data (it needs only "
                              "a few levels)", error=error, key=shown, expected=expected)
        for k, v in (node.items() if isinstance(node, dict) else enumerate(node)):
            t = type(v)
            if t is float:
                if not math.isfinite(v):
                    raise input_error(path, f"the number {v} is not finite (or beyond the float range)",
                                      "write finite numbers", error=error, key=key_path(parts + (k,)),
                                      expected=expected)
            elif t is int:
                if not -_BIG <= v <= _BIG:
                    raise input_error(path, "an integer is beyond the float range", "write finite numbers",
                                      error=error, key=key_path(parts + (k,)), expected=expected)
            elif t is dict or t is list or t is _Duplicate:
                stack.append((v, parts + (k,)))


def _too_deep(path, *, error, expected) -> HaiError:
    return input_error(path, f"nesting is deeper than {MAX_DEPTH} levels (the parser ran out of stack)",
                       "flatten the data (it needs only a few levels)", error=error, expected=expected)


def _type_check(data, path, want, *, error, expected):
    if want is not None and not isinstance(data, want):
        names = {dict: "an object", list: "an array", str: "a string", int: "a number", float: "a number",
                 bool: "a boolean", type(None): "null"}
        raise input_error(path, f"the top level is {names.get(type(data), type(data).__name__)}, not "
                          f"{names.get(want, want.__name__)}", "give the file of the right kind", error=error,
                          expected=expected)
    return data


def load_json(path, *, expected: str, error: type[HaiError] = ParameterError, want: type | None = dict) -> Any:
    """Read a JSON file through the input layer (size, strict numbers, duplicate keys, depth).

    Parameters
    ----------
    path : path
    expected : str
        What the file should be, e.g. ``"a certificate written by hai-analysis certify --out"``.
    error : type
        Typed error raised on any failure.
    want : type or None
        Type required at the top level (``dict`` by default; None: any).

    Returns
    -------
    object

    Raises
    ------
    HaiError
        Of type ``error``, naming the file, the key path and the fix.

    Examples
    --------
    >>> load_json("certificates/linear/tabuada2007.loop.json", expected="a loop file")["name"]  # doctest: +SKIP
    'tabuada2007'
    """
    text = read_text(path, expected=expected, error=error)
    try:
        data = json.loads(text, object_pairs_hook=_pairs, parse_constant=_constant)
    except RecursionError:
        raise _too_deep(path, error=error, expected=expected) from None
    except json.JSONDecodeError as exc:
        suffix = Path(path).suffix.lower()
        fix = ("correct the syntax there" if suffix == ".json"
               else f"give a JSON file (this one is {suffix or 'not .json'})")
        raise input_error(path, f"not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})", fix,
                          error=error, expected=expected) from None
    except ValueError as exc:        # NaN / Infinity, or an integer of more digits than Python converts
        raise input_error(path, f"not a valid number ({exc})", "write finite decimal numbers such as 0.5 or 1e-3",
                          error=error, expected=expected) from None
    _walk(data, path, error=error, expected=expected)
    return _type_check(data, path, want, error=error, expected=expected)


def _dotted_depth(text: str) -> int:
    """Most dots in one run of key characters outside strings and comments (an upper bound of key parts - 1)."""
    cleaned = _TOML_STRINGS.sub(lambda m: "" if m.group().startswith("#") else "S", text)
    b = np.frombuffer(cleaned.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    if b.size == 0:
        return 0
    breaks = np.flatnonzero(~_KEY_CHARS[b])
    dots = np.concatenate(([0], np.cumsum(b == ord("."), dtype=np.int64)))
    edges = np.concatenate(([0], breaks, [b.size]))
    return int(np.max(dots[edges[1:]] - dots[edges[:-1]]))


def load_toml(path, *, expected: str, error: type[HaiError] = ParameterError) -> dict:
    """Read a TOML file through the input layer (size, dotted-key depth, nesting depth).

    Parameters
    ----------
    path : path
    expected : str
        What the file should be, e.g. ``"a sweep spec (docs/sweeps.md)"``.
    error : type
        Typed error raised on any failure.

    Returns
    -------
    dict

    Raises
    ------
    HaiError
        Of type ``error``, naming the file, the key path and the fix.
    """
    text = read_text(path, expected=expected, error=error, limit=MAX_TOML_BYTES)
    if _dotted_depth(text) >= MAX_DEPTH:
        raise input_error(path, f"a dotted key or table name has more than {MAX_DEPTH} parts",
                          "flatten the data (it needs only a few levels)", error=error, expected=expected)
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise _too_deep(path, error=error, expected=expected) from None
    except tomllib.TOMLDecodeError as exc:
        raise input_error(path, f"not valid TOML ({exc})", "correct the syntax at that line", error=error,
                          expected=expected) from None
    _walk(data, path, error=error, expected=expected)
    return data


def load_data(path, *, expected: str, error: type[HaiError] = ParameterError) -> dict:
    """Read a ``.json`` or ``.toml`` data file (by its suffix) into a dict; see :func:`load_json`, :func:`load_toml`."""
    suffix = Path(path).suffix.lower()
    if suffix == ".toml":
        return load_toml(path, expected=expected, error=error)
    if suffix == ".json":
        return load_json(path, expected=expected, error=error)
    raise input_error(path, f"the suffix {suffix or '(none)'!r} is neither .json nor .toml", "use a .json or "
                      ".toml file", error=error, expected=expected)
