"""Output folders of resumable runs (sweeps, validations): a lock, stale temporary files, cleanup.

A resumable run keeps its finished pieces (part files) in ``out / "parts-<digest>"`` and holds
:data:`LOCK_NAME` in ``out`` while it runs (:func:`folder_lock`), so two runs never write into one
folder and a resumed run may delete what a killed one left half-written
(:func:`remove_stale_temporaries`: the temporary files of :func:`hai_analysis._atomic.atomic_write`).
The lock is an advisory ``flock`` on the lock file: the operating system releases it when its
process ends, even on ``SIGKILL``, so a killed run never blocks its resume.
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from .._errors import ParameterError

__all__ = ["PartFileWarning", "LOCK_NAME", "PARTS_PREFIX", "folder_lock", "remove_stale_temporaries", "remove_if_empty",
           "remove_parts", "EXIT_INTERRUPTED"]

class PartFileWarning(RuntimeWarning):
    """Unreadable part files (a killed run's leftovers) were deleted on resume; their work runs again."""


#: The lock file a running sweep or validation holds in its output folder (removed when it ends).
LOCK_NAME = ".hai-analysis.lock"
#: Part files of a run live in ``out_dir / (PARTS_PREFIX + digest)``.
PARTS_PREFIX = "parts-"
#: Exit status of a command interrupted by SIGINT (Ctrl-C): 128 + 2, the shell's convention.
EXIT_INTERRUPTED = 130


def _flock(fd: int) -> bool:
    try:
        import fcntl
    except ImportError:             # pragma: no cover - not on POSIX: no lock
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


@contextmanager
def folder_lock(out: str | os.PathLike[str], what: str = "run") -> Iterator[Path]:
    """Hold :data:`LOCK_NAME` in the folder ``out`` (which must exist) for the duration of the block.

    Parameters
    ----------
    out : path
        The output folder.
    what : str
        What runs (named in the refusal).

    Yields
    ------
    pathlib.Path
        The lock file; it is removed when the block ends.

    Raises
    ------
    ParameterError
        Another process holds the lock.
    """
    path = Path(out) / LOCK_NAME
    while True:
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
        if not _flock(fd):
            os.close(fd)
            raise ParameterError(f"another {what} is writing into {Path(out)} (it holds {path}); nothing was "
                                 f"written. Fix: wait for it to finish, or choose another --out")
        try:                        # the file may have been removed (and re-created) by its last holder
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield path
    finally:
        try:
            path.unlink()
        except FileNotFoundError:   # pragma: no cover - removed by hand
            pass
        os.close(fd)


def remove_stale_temporaries(folder: Path, names: Iterable[str] | None = None) -> list[str]:
    """Delete the temporary files :func:`~hai_analysis._atomic.atomic_write` left in ``folder`` when killed.

    Call it only while holding :func:`folder_lock` on the output folder (no other run writes there).

    Parameters
    ----------
    folder : pathlib.Path
        Where to look (nothing happens if it does not exist).
    names : iterable of str, optional
        Only the temporaries of these target names (``.<name>.*.tmp``); default: every ``.*.tmp`` file.

    Returns
    -------
    list of str
        The names deleted.
    """
    if not folder.is_dir():
        return []
    wanted = None if names is None else tuple(f".{n}." for n in names)
    removed = []
    for p in folder.iterdir():
        if p.name.startswith(".") and p.name.endswith(".tmp") and p.is_file() and (
                wanted is None or p.name.startswith(wanted)):
            p.unlink()
            removed.append(p.name)
    return removed


def remove_if_empty(folders: Iterable[Path]) -> None:
    """Remove each of ``folders`` that is empty, in order (so list children before their parents)."""
    for folder in folders:
        try:
            folder.rmdir()          # only succeeds on an empty folder
        except OSError:
            pass


def remove_parts(parts_dir: Path) -> None:
    """Delete a folder of part files once the outputs it led to are published."""
    shutil.rmtree(parts_dir, ignore_errors=True)

