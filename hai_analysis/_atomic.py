"""Atomic writes: a reader never sees a partial file, and a run's output folder is written all or nothing."""

from __future__ import annotations

import os
import stat
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Callable, Iterator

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


# --- all-or-nothing output folders -------------------------------------------------------------

__all__ += ["check_out_folder", "check_out_file", "staged_folder", "check_not_another_run", "RUN_OUTPUTS"]

#: Permissions of a published output folder (``mkdtemp`` creates it owner-only).
FOLDER_MODE = 0o755


def _existing_ancestor(path: Path) -> Path:
    for p in (path, *path.parents):
        if os.path.lexists(p):
            return p
    return Path(path.anchor or ".")          # pragma: no cover - the root always exists


def _refuse(problem: str, fix: str):
    from ._errors import ParameterError

    return ParameterError(f"{problem}; nothing was written. Fix: {fix}")


def _check_parent(path: Path, option: str) -> None:
    base = _existing_ancestor(path.parent)
    if not base.is_dir():
        raise _refuse(f"{option} {path} cannot be created: {base} is a file, not a folder",
                      f"give an {option} whose parent folders are folders (or can be created)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise _refuse(f"{option} {path} cannot be created: the folder {base} is not writable",
                      f"choose another {option} or make {base} writable")


def check_out_folder(out: str | os.PathLike[str], names=(), option: str = "--out") -> None:
    """Refuse, before any work, an output folder that cannot receive a run's outputs.

    Parameters
    ----------
    out : path
        The output folder (it may not exist yet).
    names : iterable of str
        Files the run will write into ``out``: none of them may be an existing folder.
    option : str
        Name of the option given (used in the messages).

    Raises
    ------
    ParameterError
        ``out`` is a file or lies under a file, its nearest existing folder is not writable, or one of
        ``names`` is a folder in ``out``.
    """
    out = Path(os.path.abspath(out))
    if os.path.lexists(out) and not out.is_dir():
        raise _refuse(f"{option} {out} is a file, not a folder", f"give a folder as {option}")
    _check_parent(out, option)
    _check_not_locked(out, option)
    if out.is_dir():
        if not os.access(out, os.W_OK | os.X_OK):
            raise _refuse(f"{option} {out} is not writable", f"choose another {option} or make it writable")
        for name in names:
            if (out / name).is_dir():
                raise _refuse(f"{out / name} is a folder, where this run writes a file",
                              f"move it away or choose another {option}")
            _check_regular(out / name, option)


def _check_regular(path: Path, option: str) -> None:
    """Refuse an existing output that is not a regular file (a device, FIFO or socket; also behind a symlink):
    writing would replace the node (``/dev/null`` as root) or block, and ``--force`` does not change that."""
    if not os.path.lexists(path):
        return
    try:
        mode = os.stat(path).st_mode
    except OSError:                 # a dangling symlink: replaced by the new file like any file
        return
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise _refuse(f"{option} {path} is not a regular file (a device, FIFO or socket)",
                      f"give the path of a regular file or folder as {option}")


#: The data files by which each command's output folder is recognised (its figures are not listed).
RUN_OUTPUTS = {
    "simulate": ("arc.npz", "summary.json"),
    "paper": ("report.json",),
    "validate": ("arcs.csv", "validation.json"),
    "sweep": ("runs.parquet", "spec.json"),
    "boundary": ("boundary.csv",),
}


def check_not_another_run(out: str | os.PathLike[str], command: str, *, force: bool, option: str = "--out") -> None:
    """Refuse, before any work, an output folder that holds the outputs of another command (unless ``force``).

    Running the same command again into its own folder replaces its outputs (and resumes where it can);
    files that no command writes are left alone and do not count.

    Parameters
    ----------
    out : path
        The output folder (it may not exist yet).
    command : str
        The command about to write there (a key of :data:`RUN_OUTPUTS`).
    force : bool
        Write beside the other run's outputs anyway.
    option : str
        Name of the option given (used in the messages).

    Raises
    ------
    ParameterError
        ``out`` holds a data file of another command, naming the files and the fix.
    """
    out = Path(os.path.abspath(out))
    if force or not out.is_dir():
        return
    own = set(RUN_OUTPUTS[command])
    found = sorted(f"{name} ({other})" for other, names in RUN_OUTPUTS.items() if other != command
                   for name in names if name not in own and (out / name).exists())
    if found:
        raise _refuse(f"{option} {out} holds the outputs of another run: {', '.join(found)}",
                      f"choose another {option}, or give --force to write the {command} outputs beside them")


def check_out_file(path: str | os.PathLike[str], *, force: bool, option: str = "--out") -> None:
    """Refuse, before any work, an output file that exists (unless ``force``) or cannot be written.

    Parameters
    ----------
    path : path
        The file to be written.
    force : bool
        Allow replacing an existing file.
    option : str
        Name of the option given (used in the messages).

    Raises
    ------
    ParameterError
    """
    path = Path(os.path.abspath(path))
    if path.is_dir():
        raise _refuse(f"{option} {path} is a folder", f"give a file name as {option}")
    _check_regular(path, option)
    if os.path.lexists(path) and not force:
        raise _refuse(f"{option} {path} exists", f"pass --force to replace it, or choose another {option}")
    _check_parent(path, option)
    _check_not_locked(path, option)


def _publish(stage: Path, out: Path) -> None:
    """Move every entry of ``stage`` into ``out``: all of them, or (on any failure) none."""
    if not os.path.lexists(out):
        os.chmod(stage, FOLDER_MODE)
        os.rename(stage, out)
        return
    names = sorted(os.listdir(stage))
    for name in names:
        if (out / name).is_dir() and not (stage / name).is_dir():
            raise _refuse(f"{out / name} is a folder, where this run writes a file",
                          "move it away or choose another --out")
    backup = Path(tempfile.mkdtemp(prefix=".old.", dir=out))
    old, new = [], []
    try:
        for name in names:
            if os.path.lexists(out / name):
                os.replace(out / name, backup / name)
                old.append(name)
            os.replace(stage / name, out / name)
            new.append(name)
    except BaseException:
        for name in reversed(new):
            os.replace(out / name, stage / name)
        for name in reversed(old):
            os.replace(backup / name, out / name)
        raise
    finally:
        shutil.rmtree(backup, ignore_errors=True)
    shutil.rmtree(stage, ignore_errors=True)


@contextmanager
def staged_folder(out: str | os.PathLike[str], names=(), option: str = "--out") -> Iterator[Path]:
    """Write a run's outputs into a temporary folder beside ``out``, then move them into ``out`` together.

    On success every file written into the yielded folder replaces its namesake in ``out`` (other files
    in ``out`` stay); on any failure nothing in ``out`` changes, the temporary folder is removed and an
    :class:`OSError` becomes a :class:`~hai_analysis._errors.ParameterError` naming the folder and the fix.
    The lock of ``out`` (:func:`out_lock`) is held meanwhile: another run writing to ``out`` is refused.

    Parameters
    ----------
    out : path
        The output folder (created with its parents if missing).
    names : iterable of str
        Files known in advance (checked by :func:`check_out_folder` first).
    option : str
        Name of the option given (used in the messages).

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Examples
    --------
    >>> with staged_folder("out/run") as tmp:                        # doctest: +SKIP
    ...     (tmp / "summary.json").write_text("{}")
    """
    from contextlib import ExitStack

    out = Path(os.path.abspath(out))
    check_out_folder(out, names, option)
    stack = ExitStack()
    made = [p for p in (out.parent, *out.parent.parents) if not os.path.lexists(p)]
    stage = None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stack.enter_context(out_lock(out, option))      # reentrant: a no-op when the command holds it
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
        yield stage
        _publish(stage, out)
    except BaseException as exc:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        stack.close()
        for p in made:
            try:
                p.rmdir()
            except OSError:
                pass
        if isinstance(exc, OSError):
            raise _refuse(f"cannot write the outputs into {out} ({exc.strerror or exc}"
                          f"{': ' + str(exc.filename) if exc.filename else ''})",
                          f"choose another {option} or make it writable") from exc
        raise
    else:
        stack.close()


# --- one run per output: lock files ------------------------------------------------------------

__all__ += ["out_lock", "lock_path"]

#: A lock file that cannot be read (a writer killed between creating and filling it) is taken as stale
#: once it is older than this (s).
UNREADABLE_LOCK_AGE = 60.0

# lock files held by this process (``out_lock`` is reentrant: a command holds the lock of its ``--out`` for
# the whole run, and :func:`staged_folder` takes it again around the publication)
_HELD: dict[Path, int] = {}


def lock_path(out: str | os.PathLike[str]) -> Path:
    """The lock file of the output ``out``: ``.<name>.lock`` beside it (``out`` itself may not exist yet).

    Parameters
    ----------
    out : path
        An output folder or file.

    Returns
    -------
    pathlib.Path
    """
    out = Path(os.path.abspath(out))
    return out.parent / f".{out.name}.lock"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # a process of another user
        return True
    return True


def _holder(lock: Path) -> tuple[int | None, str]:
    """``(pid, host)`` written in ``lock``; ``(None, "")`` when it cannot be read."""
    try:
        fields = lock.read_text(encoding="utf-8").split()
        return int(fields[0]), (fields[1] if len(fields) > 1 else "")
    except (OSError, ValueError, IndexError, UnicodeDecodeError):
        return None, ""


def _stale(lock: Path) -> bool:
    """True when the run that wrote ``lock`` has ended (same host, its pid is gone; or unreadable and old)."""
    import socket
    import time

    pid, host = _holder(lock)
    if pid is None:
        try:
            return time.time() - lock.stat().st_mtime > UNREADABLE_LOCK_AGE
        except FileNotFoundError:
            return True
    if host and host != socket.gethostname():
        return False                 # a run on another machine sharing the folder: cannot be checked
    return not _pid_alive(pid)


def _held_error(out: Path, lock: Path, option: str):
    pid, host = _holder(lock)
    who = f"by process {pid}" + (f" on {host}" if host else "") if pid is not None else "(its owner is unknown)"
    return _refuse(f"{option} {out} is being written by another run: the lock file {lock} is held {who}",
                   f"wait for that run to finish, or choose another {option}; if no run is writing there, "
                   f"delete {lock}")


def _check_not_locked(out: Path, option: str) -> None:
    lock = lock_path(out)
    if lock in _HELD or not os.path.lexists(lock):
        return
    if not _stale(lock):
        raise _held_error(out, lock, option)


@contextmanager
def out_lock(out: str | os.PathLike[str], option: str = "--out") -> Iterator[Path]:
    """Hold the lock file of the output ``out`` (see :func:`lock_path`) while the block runs.

    The lock file is created with ``O_CREAT | O_EXCL`` (atomic: of two runs, exactly one gets it) and holds
    the process id and host name; it is removed when the block ends, also on failure. A lock whose process
    has ended (same host, no such pid) is stale: it is removed and taken. The lock is reentrant within one
    process. The folder of the lock file (``out``'s parent) is created if missing, and removed again at the
    end if it is still empty (the run failed before writing).

    Parameters
    ----------
    out : path
        The output folder or file to be written.
    option : str
        Name of the option given (used in the messages).

    Yields
    ------
    pathlib.Path
        The lock file.

    Raises
    ------
    ParameterError
        Another live run holds the lock (the message names the lock file, the process and the fix), or the
        lock file cannot be created.

    Examples
    --------
    >>> with out_lock("out/run"):                                     # doctest: +SKIP
    ...     ...                                                        # write out/run
    """
    import socket

    out = Path(os.path.abspath(out))
    lock = lock_path(out)
    if lock in _HELD:
        _HELD[lock] += 1
        try:
            yield lock
        finally:
            _HELD[lock] -= 1
        return
    made = [p for p in (lock.parent, *lock.parent.parents) if not os.path.lexists(p)]
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _refuse(f"{option} {out} cannot be created ({exc.strerror or exc})",
                      f"choose another {option} or make its parent writable") from exc
    for attempt in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            if attempt == 0 and _stale(lock):
                try:
                    os.unlink(lock)       # a run that ended without removing it
                except FileNotFoundError:
                    pass
                continue
            _remove_empty(made)
            raise _held_error(out, lock, option) from None
        except OSError as exc:
            _remove_empty(made)
            raise _refuse(f"cannot create the lock file {lock} ({exc.strerror or exc})",
                          f"choose another {option} or make {lock.parent} writable") from exc
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(f"{os.getpid()} {socket.gethostname()}\n")
        _HELD[lock] = 1
        yield lock
    finally:
        _HELD.pop(lock, None)
        try:
            os.unlink(lock)
        except FileNotFoundError:
            pass
        _remove_empty(made)          # folders made for the lock, when the run wrote nothing into them


def _remove_empty(folders) -> None:
    for p in folders:
        try:
            p.rmdir()
        except OSError:
            break
