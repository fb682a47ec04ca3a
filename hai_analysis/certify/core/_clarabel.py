"""Direct Clarabel solves of SDPs assembled in numpy/scipy, with cvxpy's status map.

The tight and lifted methods assemble their LMIs once as sparse data ``min q'x  s.t.  b - A x in K``
(``K`` a product of :class:`clarabel.PSDTriangleConeT` in Clarabel's ``svec`` form: upper triangle by
columns, off-diagonal entries times ``sqrt 2``) and call Clarabel without cvxpy's canonicalisation, which
took most of the time of a lifted solve (18 of 26 s on a 5-state corpus loop).

A solve is only a candidate: callers recompute every margin in numpy.  The Clarabel status goes through
:data:`CLARABEL_STATUS_TO_CVXPY` and then :data:`~hai_analysis.certify.core._status.CVXPY_STATUS_TABLE`, so
statuses map exactly as for a cvxpy solve (inaccurate never certifies).
"""

from __future__ import annotations

import time

import clarabel
import cvxpy.settings as cps
import numpy as np
import scipy.sparse as sp

from ._status import CVXPY_STATUS_TABLE, CertificateStatus, SolveOutcome, describe_settings, worth_retrying

__all__ = ["CLARABEL_STATUS_TO_CVXPY", "DIRECT_SOLVE_METHOD", "SQRT2", "svec_index", "svec_pairs", "svec_rows",
           "solve_clarabel", "solve_once", "RETRY_SETTINGS"]

#: Clarabel status name -> cvxpy status (the map of cvxpy's own Clarabel interface, cvxpy 1.9).
CLARABEL_STATUS_TO_CVXPY: dict[str, str] = {
    "Solved": cps.OPTIMAL,
    "PrimalInfeasible": cps.INFEASIBLE,
    "DualInfeasible": cps.UNBOUNDED,
    "AlmostSolved": cps.OPTIMAL_INACCURATE,
    "AlmostPrimalInfeasible": cps.INFEASIBLE_INACCURATE,
    "AlmostDualInfeasible": cps.UNBOUNDED_INACCURATE,
    "MaxIterations": cps.USER_LIMIT,
    "MaxTime": cps.USER_LIMIT,
    "NumericalError": cps.SOLVER_ERROR,
    "InsufficientProgress": cps.SOLVER_ERROR,
    "Unsolved": cps.SOLVER_ERROR,
}
#: Clarabel's sparse LDL' for the KKT system: faer's supernodal factorisation.  Measured on the shared 2-core
#: machine (December 2026): 8-state corpus loops 24-26 s per bisection against 50-69 s with the default
#: (qdldl), the same tau*; the 30-state loop's 2-segment solve 40-60 s against more than 7 minutes.
DIRECT_SOLVE_METHOD = "faer"
SQRT2 = float(np.sqrt(2.0))
#: Settings tried in turn when a solve ends inaccurate or fails (the solver discipline of issue 8): Clarabel's
#: defaults here (faer), then without its Ruiz equilibration (on the lifted SDPs near their feasibility
#: limit the equilibrated problem stalled just short of the 1e-8 tolerances, ``AlmostSolved``, while the
#: unequilibrated one met them), then qdldl's factorisation instead of faer's.  Tolerances are never
#: loosened: a retry is accepted only when it reports ``Solved``, and its point is rechecked by the caller.
#: Which outcomes are retried: :func:`~hai_analysis.certify.core._status.worth_retrying`.
RETRY_SETTINGS: tuple[dict, ...] = ({}, {"equilibrate_enable": False},
                                    {"equilibrate_enable": False, "direct_solve_method": "qdldl"})


def svec_index(d: int) -> np.ndarray:
    """``idx[i, j]`` = position of entry ``(min(i,j), max(i,j))`` in Clarabel's svec of a ``d x d`` matrix."""
    rows, cols, _ = svec_pairs(d)
    idx = np.empty((d, d), dtype=np.int64)
    idx[rows, cols] = idx[cols, rows] = np.arange(rows.size)
    return idx


def svec_pairs(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, weights)`` of the svec entries in order: ``svec(M) = M[..., rows, cols] * weights``."""
    cols, rows = np.triu_indices(d)[::-1]            # column-major upper triangle: (i, j) with i <= j
    order = np.lexsort((rows, cols))
    rows, cols = rows[order], cols[order]
    return rows, cols, np.where(rows == cols, 1.0, SQRT2)


def svec_rows(d: int) -> sp.csr_matrix:
    """Sparse ``S`` with ``S vec(M) = svec(M)`` for symmetric ``M`` (column-major ``vec``)."""
    rows, cols, w = svec_pairs(d)
    return sp.csr_matrix((w, (np.arange(rows.size), rows + cols * d)), shape=(rows.size, d * d))


def solve_clarabel(P, q, A, b, cones, block: str, retries: tuple[dict, ...] = RETRY_SETTINGS
                   ) -> tuple[SolveOutcome, np.ndarray | None]:
    """Solve with each entry of ``retries`` in turn (:func:`solve_once`) until one is neither inaccurate
    nor failed.

    Returns that attempt's outcome and point; if every attempt was worth retrying, the first one
    that returned a point (an inaccurate point may guide a refinement, never certify), else the last.
    The reason names every attempt when there was more than one; the time is the total.
    """
    attempts = []
    for settings in retries:
        out, x = solve_once(P, q, A, b, cones, block, settings)
        attempts.append((settings, out, x))
        if not worth_retrying(out):
            break
    total = sum(o.solve_time for _, o, _ in attempts)
    final = attempts[-1]
    if worth_retrying(final[1]):
        final = next((a for a in attempts if a[2] is not None), final)
    _, out, x = final
    reason = out.reason
    if len(attempts) > 1:
        reason += " (Clarabel attempts: " + "; ".join(
            f"{o.cvxpy_status or 'error'} with {describe_settings(st)}" for st, o, _ in attempts) + ")"
    return SolveOutcome(out.status, reason, out.cvxpy_status, total), x


def solve_once(P, q, A, b, cones, block: str, settings: dict | None = None
               ) -> tuple[SolveOutcome, np.ndarray | None]:
    """Solve ``min 0.5 x'Px + q'x`` s.t. ``b - A x in cones``; ``(outcome, x)``, ``x`` when optimal or
    ``optimal_inaccurate`` (the latter may guide, never certify), else None.

    ``settings`` overrides fields of :class:`clarabel.DefaultSettings` (default: quiet, faer).  An exception
    raised by Clarabel (Rust panics surface as pyo3 ``PanicException``, a ``BaseException``) becomes
    SOLVER_ERROR with its message; ``KeyboardInterrupt`` and ``SystemExit`` propagate.
    """
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    opts.direct_solve_method = DIRECT_SOLVE_METHOD
    for key, value in (settings or {}).items():
        setattr(opts, key, value)
    t0 = time.perf_counter()
    try:
        solver = clarabel.DefaultSolver(P, q, A, b, cones, opts)
        sol = solver.solve()
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return SolveOutcome(CertificateStatus.SOLVER_ERROR, f"{block}: Clarabel raised {type(exc).__name__} "
                            f"({exc})", None, time.perf_counter() - t0), None
    raw = CLARABEL_STATUS_TO_CVXPY.get(str(sol.status), None)
    status = CVXPY_STATUS_TABLE.get(raw, CertificateStatus.SOLVER_ERROR)
    solve_time = float(getattr(sol, "solve_time", 0.0) or 0.0)
    x = None if sol.x is None else np.asarray(sol.x, dtype=float)
    if status is CertificateStatus.CERTIFIED:
        return SolveOutcome(status, f"{block}: solver optimal (margins still to be checked)", raw, solve_time), x
    reason = (f"{block}: solver status '{raw}'" if raw is not None
              else f"{block}: unknown solver status '{sol.status}'")
    return SolveOutcome(status, reason, raw, solve_time), (x if raw == cps.OPTIMAL_INACCURATE else None)
