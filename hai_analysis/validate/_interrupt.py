"""Ctrl-C during simulations: never a wrong result, always a ``KeyboardInterrupt``.

The simulator's integrators call back into Python (CasADi callbacks).  A ``KeyboardInterrupt``
raised inside such a callback is caught by CasADi and turned into a failed integration
(``rhs failed: KeyboardInterrupt``): the run would end early and be recorded as a failure (a
failed validation arc, a non-converged sweep run), and the interrupt would be lost.  Inside
:func:`sigint_guard` a SIGINT is remembered (and, by default, not raised inside the
integrator), and :func:`check_interrupted`, called after every simulation and before its
result is used, raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

__all__ = ["sigint_guard", "check_interrupted"]

_interrupted = threading.Event()


@contextmanager
def sigint_guard(*, defer: bool = True) -> Iterator[None]:
    """Remember every SIGINT received in the block; with ``defer``, act on it between simulations.

    Parameters
    ----------
    defer : bool, default True
        ``True`` (the block simulates in this process): the first SIGINT only sets the flag that
        :func:`check_interrupted` turns into ``KeyboardInterrupt`` after the current simulation, so
        no integrator sees it; a second SIGINT raises at once.  ``False`` (the block waits for
        other processes): every SIGINT raises ``KeyboardInterrupt`` at once, and is remembered.

    Notes
    -----
    Only in the main thread and when SIGINT has Python's default handler; otherwise (another
    thread, a handler of the caller's own, an ignored SIGINT) nothing changes, so nested use is
    harmless.
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return

    def handler(signum, frame):
        again = _interrupted.is_set()
        _interrupted.set()
        if again or not defer:
            raise KeyboardInterrupt

    _interrupted.clear()
    signal.signal(signal.SIGINT, handler)
    try:
        yield
        check_interrupted()            # a SIGINT after the last check
    except Exception as exc:
        # A KeyboardInterrupt raised at once (defer=False) may land inside library code that then fails in
        # its own way, e.g. threading's "cannot release un-acquired lock" when it hits a Condition.wait of
        # the Dask client (seen once in CI: reported as an internal error, exit 3).  Once a SIGINT was
        # received, any such failure is the interruption.
        if _interrupted.is_set():
            raise KeyboardInterrupt from exc
        raise
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        _interrupted.clear()


def check_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived in the enclosing :func:`sigint_guard` block."""
    if _interrupted.is_set():
        raise KeyboardInterrupt
