"""Shared pieces of the command line: exit codes, error exit, output."""

from __future__ import annotations

import json
import sys

import click

__all__ = ["EXIT_NEGATIVE", "EXIT_BAD_INPUT", "fail", "emit"]

#: A run that ended early, a certificate not obtained, a verification or validation that failed.
EXIT_NEGATIVE = 1
#: Bad input: the message names the problem and the fix.
EXIT_BAD_INPUT = 2


def fail(exc: Exception) -> None:
    """Print ``error: <message>`` on standard error and exit with :data:`EXIT_BAD_INPUT`."""
    click.echo(f"error: {exc}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def emit(data: dict, as_json: bool, text: str) -> None:
    """Print ``data`` as JSON or ``text``."""
    click.echo(json.dumps(data, indent=1, default=float) if as_json else text)
