"""Checks shared by the verifiers of the two-sampler kinds (small gain, two timers)."""

from __future__ import annotations

import json

import numpy as np

from ._problem import CertificationProblem, CertifySettings
from .linear._verify import Check
from .core import judge

__all__ = ["MATRIX_TOL", "FALSIFICATION_TOL", "check", "close", "start_checks", "exact_check", "stated_margins_check"]

#: Stored and recomputed model matrices must agree to this (relative to max(1, |M|)).
MATRIX_TOL = 1e-8
#: Slack of every falsification inequality on the nonlinear model (relative to ``max(1, V)``): the small-gain
#: blocks' ``V' + aV - beta|xi_j|^2`` and the two-timer ``U' + aU``.
FALSIFICATION_TOL = 1e-7


def check(name: str, passed: bool, detail: str, witness=None) -> Check:
    """A :class:`Check` whose witness (any JSON-able value) is stored as JSON."""
    return Check(name, bool(passed), detail, "" if witness is None else json.dumps(witness, default=float))


def close(a, b) -> bool:
    """Same shape and entries within :data:`MATRIX_TOL` (relative to ``max(1, |b|)``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(
        np.max(np.abs(a - b), initial=0.0) <= MATRIX_TOL * max(1.0, np.max(np.abs(b), initial=0.0)))


def start_checks(cert, loop, problem, settings):
    """``(problem, settings, [fingerprint check])``: the defaults and the first check of every two-sampler kind."""
    problem = problem or CertificationProblem()
    settings = settings or CertifySettings(**{k: tuple(v) if isinstance(v, list) else v
                                             for k, v in cert.settings.items()})
    fp = loop.fingerprint(problem.params)
    first = check("fingerprint", fp == cert.fingerprint,
                  "the model hashes to the stored fingerprint" if fp == cert.fingerprint
                  else f"fingerprint {fp[:12]}... != stored {cert.fingerprint[:12]}... (another model, or other "
                  "parameter values)")
    return problem, settings, [first]


def exact_check(prefix: str, proofs) -> Check:
    """One check from the exact proofs of every claim: passed only when each claim was proved."""
    bad = judge(proofs)
    n_rows = max((p.rows for p in proofs), default=0)
    return check(f"{prefix}every claim proved exactly (exact rational arithmetic)", bad is None,
                 f"{len(proofs)} claims proved on the exact rational matrices of the stored floats (largest "
                 f"{n_rows} rows)" if bad is None else f"'{bad.name}': {bad.detail}",
                 None if bad is None else {"claim": bad.name})


def _multiplier_sign(name: str) -> bool:
    """Whether a margin is a multiplier-sign claim (``multiplier ... >= 0``, ``plant: multiplier ... >= 0``)."""
    return "multiplier" in name and name.endswith(">= 0")


def stated_margins_check(stored, recomputed) -> Check:
    """The margins a certificate states against the ones ``verify`` recomputed from its matrices: every stored
    margin must be one of the recomputed claims (by name) with the same value and requirement (to
    :data:`MATRIX_TOL` relative to ``max(1, |value|)``).  So a stated margin is never a number that was not
    checked: an edited margin, or one of a claim that is not rechecked, is named.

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
            if not abs(a - b) <= MATRIX_TOL * max(1.0, abs(b)):
                return check("stated margins are the recomputed ones", False,
                             f"stored margin '{m.name}' states {what} {a:.6g}; recomputed {b:.6g}",
                             {"margin": m.name, "stored": a, "recomputed": b})
    note = (f"; {len(solver_side)} multiplier-sign margins state the solver's values before clipping "
            "(informational; the stored clipped multipliers are checked)" if solver_side else "")
    return check("stated margins are the recomputed ones", True,
                 f"{len(stored) - len(solver_side)} stored margins agree with the recomputed ones{note}")
