"""Atomic file writes: a reader never sees a partial file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO, Any, Callable

__all__ = ["atomic_write"]

#: Permissions of written files (``mkstemp`` creates them owner-only).
FILE_MODE = 0o644


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[Any]], None], *, binary: bool = True) -> Path:
    """Write ``path`` through ``write(fh)`` on a temporary file in the same folder, then :func:`os.replace`.

    Parameters
    ----------
    path : path
        Target file; its folder must exist.
    write : callable
        Called with the open temporary file.
    binary : bool
        Open the temporary file in binary (default) or UTF-8 text mode.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> atomic_write("x.txt", lambda fh: fh.write("hi"), binary=False)  # doctest: +SKIP
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as fh:
            write(fh)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
