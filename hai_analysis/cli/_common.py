"""Shared pieces of the command line: exit codes, error exit, output."""

from __future__ import annotations

import json
import logging
import re
import sys
import time
import traceback

import click

__all__ = ["EXIT_NEGATIVE", "EXIT_BAD_INPUT", "EXIT_INTERNAL", "fail", "emit", "exit_status", "quiet_option",
           "progress_bar", "HaiGroup", "internal_error", "set_output_level"]

#: A run that ended early, a certificate not obtained, a verification or validation that failed.
EXIT_NEGATIVE = 1
#: Bad input: the message names the problem and the fix.
EXIT_BAD_INPUT = 2
#: Internal error on valid input: a numerical routine failed (a certificate with status
#: ``numerical_error``, or :class:`hai_analysis.certify.core._status.NumericalError`), or an unexpected exception
#: escaped a command (a bug; :class:`HaiGroup`); not the user's fault, and the message asks for a report.
EXIT_INTERNAL = 3


#: ``--debug`` / ``--verbose`` of the current invocation (set by :func:`set_output_level`).
_LEVEL = {"debug": False, "verbose": False}
#: Logger of the package; ``--verbose`` shows its INFO records on standard error, ``--debug`` its DEBUG ones.
LOG = logging.getLogger("hai_analysis")
_HANDLER: logging.Handler | None = None


def set_output_level(verbose: bool, debug: bool) -> None:
    """Apply ``--verbose`` / ``--debug``: log records of ``hai_analysis`` on standard error, tracebacks on errors.

    Parameters
    ----------
    verbose : bool
        Show INFO records (what a command does, and how long it took).
    debug : bool
        Show DEBUG records too, and the traceback of every error (user errors and internal ones).
    """
    global _HANDLER
    _LEVEL.update(debug=bool(debug), verbose=bool(verbose or debug))
    if _HANDLER is not None:
        LOG.removeHandler(_HANDLER)
        _HANDLER = None
    if verbose or debug:
        _HANDLER = logging.StreamHandler(sys.stderr)
        _HANDLER.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        LOG.addHandler(_HANDLER)
        LOG.setLevel(logging.DEBUG if debug else logging.INFO)
    else:
        LOG.setLevel(logging.WARNING)


def _traceback(exc: BaseException) -> None:
    if _LEVEL["debug"]:
        say("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip(), err=True)


def internal_error(exc: BaseException) -> None:
    """Report an unexpected exception (a bug, not bad input) and exit with :data:`EXIT_INTERNAL`.

    The message names the exception and asks for a report; with ``--debug`` the traceback comes first.

    Parameters
    ----------
    exc : BaseException
        The exception that escaped a command.
    """
    _traceback(exc)
    hint = (" (the run ran out of memory: a size limit is missing for this input)"
            if isinstance(exc, MemoryError) else "")
    how = "" if _LEVEL["debug"] else "; run it again as `hai-analysis --debug ...` to see the traceback"
    say(f"internal error: {type(exc).__name__}: {exc}{hint}. This is a bug in hai-analysis, not a problem "
               f"with the input: please report it with the command line and its input files{how}.", err=True)
    sys.exit(EXIT_INTERNAL)


class HaiGroup(click.Group):
    """The command group: ``--verbose`` / ``--debug`` apply to every command, and an exception that escapes a
    command (a bug) exits with :data:`EXIT_INTERNAL` and a message asking for a report, not a bare traceback."""

    def invoke(self, ctx: click.Context):
        start = time.perf_counter()
        try:
            result = super().invoke(ctx)
        except click.exceptions.ClickException as exc:
            exc.message = printable(exc.message)        # usage errors quote names and paths from files
            raise
        except KeyboardInterrupt:
            # Ctrl-C in a command that does not say more itself (validate and sweep say what they kept): exit
            # 130 like a shell, not click's "Aborted!" with 1, which the exit-code contract reads as a negative
            # outcome.  Outputs are published atomically at the end, so an interrupted run wrote none.
            from ..validate import EXIT_INTERRUPTED

            say(f"interrupted: {ctx.invoked_subcommand or ctx.info_name} stopped before publishing any output",
                err=True)
            sys.exit(EXIT_INTERRUPTED)
        except (click.exceptions.Exit, click.exceptions.Abort, SystemExit, GeneratorExit):
            raise
        except Exception as exc:       # noqa: BLE001 - the point: nothing escapes as a bare traceback
            internal_error(exc)
        LOG.info("%s done in %.1f s", ctx.invoked_subcommand or ctx.info_name, time.perf_counter() - start)
        return result


def fail(exc: Exception) -> None:
    """Print ``error: <message>`` on standard error and exit with :data:`EXIT_BAD_INPUT`.

    A numerical failure on valid input (:class:`hai_analysis.certify.core._status.NumericalError`) is not the
    user's fault: it exits with :data:`EXIT_INTERNAL` and asks for a report instead. With ``--debug`` the
    traceback is printed first.
    """
    from ..certify import NumericalError

    _traceback(exc)
    if isinstance(exc, (NumericalError, ArithmeticError)):
        say(f"internal error: {exc}. This is a numerical failure on valid input, not a problem with it; "
                   "please report it with the command and the input files.", err=True)
        sys.exit(EXIT_INTERNAL)
    say(f"error: {exc}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def exit_status(certified: bool, status_value: str) -> int:
    """Exit code of a certification outcome: 0 certified, 3 a numerical failure, 1 otherwise."""
    if certified:
        return 0
    return EXIT_INTERNAL if status_value == "numerical_error" else EXIT_NEGATIVE


class OutPath(click.Path):
    """The path of an ``--out`` option: like :class:`click.Path`, and an empty value is refused (it would name the
    working folder, and every command's outputs would land beside the user's own files)."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and not value.strip():
            self.fail("an empty path names the working folder; give a file or folder name (e.g. out/run)", param, ctx)
        return super().convert(value, param, ctx)


def quiet_option(fn):
    """The ``--quiet`` flag of a long command (its progress bar on standard error)."""
    return click.option("--quiet", is_flag=True, help="No progress bar.")(fn)


def progress_bar(desc: str, quiet: bool, as_json: bool, unit: str = "step"):
    """The command's progress bar: never with ``--quiet`` or ``--json`` (see :mod:`hai_analysis._progress`)."""
    from .._progress import Progress

    return Progress(desc, unit=unit, disable=quiet or as_json)


#: Control characters a file's strings could use to drive a terminal (ESC sequences, BEL, backspace, C1 codes):
#: everything in C0 but newline and tab, DEL and C1.  Carriage return is included (it overwrites a line).
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text) -> str:
    """``text`` with every terminal control character escaped (``\\x1b``, ``\\x07``, ...); newlines and tabs kept.

    Every string the commands print may hold names, descriptions or reasons read from files, so every line
    goes through here (:func:`say`)."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", str(text))


def say(text, err: bool = False) -> None:
    """``click.echo`` of :func:`printable` text (the only way the commands print)."""
    click.echo(printable(text), err=err)


def emit(data: dict, as_json: bool, text: str) -> None:
    """Print ``data`` as JSON (control characters are escaped by JSON itself) or ``text``."""
    say(json.dumps(data, indent=1, default=float) if as_json else text)
