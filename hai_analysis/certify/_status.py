"""Closed vocabulary of certification outcomes and the cvxpy-status table."""

from __future__ import annotations

import enum
import warnings
from importlib.metadata import PackageNotFoundError, version
from dataclasses import dataclass

import cvxpy as cp
import cvxpy.settings as cps
import numpy as np

__all__ = ["CertificateStatus", "SolveOutcome", "solve_problem", "CVXPY_STATUS_TABLE", "Margin", "margin_of",
           "solver_record"]

#: Solver used for every SDP of the certificate engine.
SDP_SOLVER = "CLARABEL"
#: A recomputed LMI margin must exceed this, relative to max(1, ||M||_2) of the asserted matrix.
LMI_SAFETY_REL = 1e-9


class CertificateStatus(enum.Enum):
    """Outcome of a certification attempt.

    CERTIFIED
        Solve optimal **and** every recomputed margin on the right side of the safety margin.
    NOT_CERTIFIED
        Infeasible, or a recomputed margin fails, or the problem is infeasible by construction.
    SOLVER_INACCURATE
        The solver stopped with an inaccurate answer; never a certificate.
    SOLVER_ERROR
        The solver failed or returned a status not in the table.
    """

    CERTIFIED = "certified"
    NOT_CERTIFIED = "not_certified"
    SOLVER_INACCURATE = "solver_inaccurate"
    SOLVER_ERROR = "solver_error"


#: Every cvxpy status mapped explicitly; ``optimal`` only means "candidate" (margins decide).
CVXPY_STATUS_TABLE: dict[str, CertificateStatus] = {
    cps.OPTIMAL: CertificateStatus.CERTIFIED,
    cps.OPTIMAL_INACCURATE: CertificateStatus.SOLVER_INACCURATE,
    cps.INFEASIBLE: CertificateStatus.NOT_CERTIFIED,
    cps.INFEASIBLE_INACCURATE: CertificateStatus.SOLVER_INACCURATE,
    cps.UNBOUNDED: CertificateStatus.SOLVER_ERROR,
    cps.UNBOUNDED_INACCURATE: CertificateStatus.SOLVER_ERROR,
    cps.INFEASIBLE_OR_UNBOUNDED: CertificateStatus.NOT_CERTIFIED,
    cps.USER_LIMIT: CertificateStatus.SOLVER_INACCURATE,
    cps.SOLVER_ERROR: CertificateStatus.SOLVER_ERROR,
}


@dataclass(frozen=True)
class SolveOutcome:
    """Mapped result of one SDP solve (``status`` CERTIFIED means "optimal; check margins")."""

    status: CertificateStatus
    reason: str
    cvxpy_status: str | None
    solve_time: float


def solve_problem(problem: cp.Problem, block: str) -> SolveOutcome:
    """Solve with Clarabel and map the status through :data:`CVXPY_STATUS_TABLE`.

    ``cvxpy.error.SolverError`` becomes SOLVER_ERROR with the message (a
    feasibility SDP may fail this way instead of reporting infeasibility);
    an unknown status becomes SOLVER_ERROR.
    """
    try:
        with warnings.catch_warnings():       # "may be inaccurate" is handled by the status table
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=SDP_SOLVER)
    except cp.error.SolverError as exc:
        return SolveOutcome(CertificateStatus.SOLVER_ERROR,
                            f"{block}: Clarabel raised SolverError ({exc}); possibly infeasible", None, 0.0)
    raw = problem.status
    status = CVXPY_STATUS_TABLE.get(raw, CertificateStatus.SOLVER_ERROR)
    time_s = float(problem.solver_stats.solve_time or 0.0) if problem.solver_stats else 0.0
    if status is CertificateStatus.CERTIFIED:
        reason = f"{block}: solver optimal (margins still to be checked)"
    elif raw in CVXPY_STATUS_TABLE:
        reason = f"{block}: solver status '{raw}'"
    else:
        reason = f"{block}: unknown solver status '{raw}'"
    return SolveOutcome(status, reason, raw, time_s)


@dataclass(frozen=True)
class Margin:
    """Recomputed margin of one asserted inequality ``M > 0`` (``M`` stated positive side).

    ``value`` is ``lambda_min(M)``; the inequality is accepted when
    ``value > required``.  ``strict=False`` marks a non-strict claim
    ``M >= 0`` whose ``required`` is 0 (exactly zero blocks by construction).
    """

    name: str
    value: float
    required: float

    @property
    def ok(self) -> bool:
        """Whether the recomputed value exceeds the required margin."""
        return bool(self.value > self.required)

    def to_dict(self) -> dict:
        """``{"name", "value", "required"}``."""
        return {"name": self.name, "value": self.value, "required": self.required}


def margin_of(name: str, M: np.ndarray, rel: float = LMI_SAFETY_REL) -> Margin:
    """Margin of the claim ``M > 0`` (symmetrised) with the safety margin ``rel * max(1, ||M||)``."""
    S = 0.5 * (M + M.T)
    return Margin(name, float(np.linalg.eigvalsh(S)[0]), rel * max(1.0, float(np.linalg.norm(S, 2))))


def solver_record() -> dict:
    """Name and versions of the SDP solver stack (stored in every certificate)."""
    def v(pkg):
        try:
            return version(pkg)
        except PackageNotFoundError:
            return "unknown"
    return {"name": SDP_SOLVER, "version": v("clarabel"), "cvxpy": v("cvxpy")}
