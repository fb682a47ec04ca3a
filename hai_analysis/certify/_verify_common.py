"""Checks shared by the verifiers of the two-sampler kinds (small gain, two timers)."""

from __future__ import annotations

import numpy as np

from ._problem import CertificationProblem, CertifySettings
from .core import MATRIX_TOL, Check, judge, stated_margins_check
from .core._report import check

__all__ = ["MATRIX_TOL", "FALSIFICATION_TOL", "check", "close", "start_checks", "exact_check", "stated_margins_check",
           "stated_region_check", "stated_sandwich_check"]

#: Slack of every falsification inequality on the nonlinear model (relative to ``max(1, V)``): the small-gain
#: blocks' ``V' + aV - beta|xi_j|^2`` and the two-timer ``U' + aU``.
FALSIFICATION_TOL = 1e-7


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


def _differs(stored, fresh, path: str = ""):
    """The first entry (a dotted path) where ``stored`` differs from ``fresh``: numbers within :func:`close`,
    mappings by their keys in ``fresh`` (a key absent from ``stored`` is not a statement), the rest equal."""
    if isinstance(fresh, dict):
        if not isinstance(stored, dict):
            return path or "(top)"
        for k, v in fresh.items():
            if k in stored:
                bad = _differs(stored[k], v, f"{path}.{k}" if path else str(k))
                if bad is not None:
                    return bad
        return None
    try:
        a, b = np.asarray(stored, float), np.asarray(fresh, float)
    except (TypeError, ValueError):
        return None if stored == fresh else path
    return None if close(a, b) else path


def stated_region_check(stored: dict, recomputed: dict) -> Check:
    """The region entries ``verify`` recomputes from the model (bounds, distances, scales) as the certificate
    states them: the claims are rechecked with the recomputed ones, so a stored value that differs is a false
    statement (an edited file), not a weaker claim."""
    bad = _differs(stored, recomputed)
    return check("stated region is the recomputed one", bad is None,
                 f"{len(recomputed)} region entries recomputed from the model agree" if bad is None
                 else f"stored region entry '{bad}' differs from the one recomputed from the model",
                 None if bad is None else {"entry": bad})


def stated_sandwich_check(name: str, rec: dict, P) -> Check:
    """A block's stated sandwich constants ``mu = min_k lambda_min(P_k)`` and ``nu = max_k lambda_max(P_k)``
    against the eigenvalues of its stored matrices (the gains use the recomputed ``mu``)."""
    lo = float(min(np.linalg.eigvalsh(M)[0] for M in P))
    hi = float(max(np.linalg.eigvalsh(M)[-1] for M in P))
    for key, fresh in (("mu", lo), ("nu", hi)):
        if key in rec and not abs(float(rec[key]) - fresh) <= MATRIX_TOL * max(1.0, abs(fresh)):
            return check(f"{name}: stated sandwich constants", False,
                         f"stored {key} {float(rec[key]):.9g}; the stored P give {fresh:.9g}", {key: float(rec[key])})
    return check(f"{name}: stated sandwich constants", True, f"mu = {lo:.6g}, nu = {hi:.6g} as stated")
