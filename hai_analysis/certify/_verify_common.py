"""Checks shared by the verifiers of the two-sampler kinds (small gain, two timers)."""

from __future__ import annotations

import json

import numpy as np

from ._problem import CertificationProblem, CertifySettings
from ._verify import Check
from .core import judge

__all__ = ["MATRIX_TOL", "FALSIFICATION_TOL", "check", "close", "start_checks", "exact_check"]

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
