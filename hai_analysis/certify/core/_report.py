"""Verification reports: the checks ``verify`` ran, each named, passed or failed with its witness.

Shared by every certificate kind, with the one rule that ties a certificate's stated margins to what
``verify`` recomputed (:func:`stated_margins_check`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

__all__ = ["Check", "VerificationReport", "MATRIX_TOL", "stated_margins_check"]

#: Stored and recomputed numbers (model matrices, stated margins) must agree to this (relative to max(1, |x|)).
MATRIX_TOL = 1e-8
#: A stated margin may differ from the recomputed one by this much more, relative to it: a margin recomputed
#: through an equivalent but differently rounded path (the lifted method's matrix exponentials of a loop in
#: coordinates of condition 1e6, its dense factor scaled by a power of two) moved by 1.4e-4 of itself with
#: OpenBLAS's Haswell kernel and 1.4e-3 with SkylakeX; an edited margin (1 %) stays outside.
STATED_MARGIN_REL = 5e-3


@dataclass(frozen=True)
class Check:
    """One verification check: ``witness`` names the matrix / eigenvalue / pivot that failed."""

    name: str
    passed: bool
    detail: str
    witness: str = ""


@dataclass(frozen=True)
class VerificationReport:
    """All checks of :func:`verify`; ``accepted`` iff every check passed."""

    checks: tuple[Check, ...]

    @property
    def accepted(self) -> bool:
        """Whether every check passed (and there was at least one)."""
        return bool(self.checks) and all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        """The checks that did not pass."""
        return tuple(c for c in self.checks if not c.passed)

    def message(self) -> str:
        """``accepted (n checks)`` or ``rejected:`` followed by every failed check and its witness."""
        if self.accepted:
            return f"accepted ({len(self.checks)} checks)"
        return "rejected: " + "; ".join(f"{c.name}: {c.detail} {c.witness}".strip() for c in self.failed)

    def to_pandas(self):
        """One row per check (name, passed, detail, witness)."""
        import pandas as pd

        return pd.DataFrame([c.__dict__ for c in self.checks])


def check(name: str, passed: bool, detail: str, witness=None) -> Check:
    """A :class:`Check` whose witness (any JSON-able value) is stored as JSON."""
    return Check(name, bool(passed), detail, "" if witness is None else json.dumps(witness, default=float))


def _multiplier_sign(name: str) -> bool:
    """Whether a margin is a multiplier-sign claim (``multiplier ... >= 0``, ``plant: multiplier ... >= 0``)."""
    return "multiplier" in name and name.endswith(">= 0")


def stated_margins_check(stored, recomputed) -> Check:
    """The margins a certificate states against the ones ``verify`` recomputed from its matrices: every stored
    margin must be one of the recomputed claims (by name) with the same value and requirement (to
    :data:`MATRIX_TOL` relative to ``max(1, |value|)`` plus :data:`STATED_MARGIN_REL` of the value).  So a
    stated margin is never a number that was not checked: an edited margin, or one of a claim that is not
    rechecked, is named.

    Multiplier-sign margins (``multiplier ... >= 0``) are stated on the solver's values before they were
    clipped to ``>= 0`` (so that a clearly negative multiplier is refused, not hidden); the file stores the
    clipped multipliers, whose sign the recomputed claims check, so these stated margins cannot be
    recomputed from the file: they are informational, and the report counts them.
    """
    fresh = {m.name: m for m in recomputed}
    solver_side = [m for m in stored if _multiplier_sign(m.name)]
    for m in (m for m in stored if not _multiplier_sign(m.name)):
        other = fresh.get(m.name)
        if other is None:
            return check("stated margins are the recomputed ones", False,
                         f"stored margin '{m.name}' is not a claim that verify rechecks", {"margin": m.name})
        for what, a, b in (("value", m.value, other.value), ("required", m.required, other.required)):
            if not abs(a - b) <= MATRIX_TOL * max(1.0, abs(b)) + STATED_MARGIN_REL * abs(b):
                return check("stated margins are the recomputed ones", False,
                             f"stored margin '{m.name}' states {what} {a:.6g}; recomputed {b:.6g}",
                             {"margin": m.name, "stored": a, "recomputed": b})
    note = (f"; {len(solver_side)} multiplier-sign margins state the solver's values before clipping "
            "(informational; the stored clipped multipliers are checked)" if solver_side else "")
    return check("stated margins are the recomputed ones", True,
                 f"{len(stored) - len(solver_side)} stored margins agree with the recomputed ones{note}")
