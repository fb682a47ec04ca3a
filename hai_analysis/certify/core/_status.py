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
           "solver_record", "NumericalError", "worth_retrying", "CVXPY_RETRY_SETTINGS"]

#: Solver used for every SDP of the certificate engine.
SDP_SOLVER = "CLARABEL"
#: Threads of every Clarabel solve through cvxpy (:func:`solve_problem`: the small-gain blocks, the two-timer
#: and closed-form/tight LMIs).  One: on these SDPs (many small PSD cones) a second thread costs more CPU than
#: it saves wall time (a 6x6 two-timer solve of linear_hai: 4.7 s CPU and wall with one thread, 7.3-7.8 s CPU
#: and 5.4-6.0 s wall with two), and parallel test workers or Dask processes already use the cores.  The SDPs
#: assembled for Clarabel directly (:mod:`hai_analysis.certify.core._clarabel`: lifted and tight, large dense
#: cones) keep Clarabel's default, as measured in ``benchmarks/loop_size.json``.
CLARABEL_THREADS = 1
#: A recomputed LMI margin must exceed this, relative to ||M||_2 of the asserted matrix (no absolute floor:
#: the test is invariant under scaling ``M -> c M``; eigvalsh's backward error is ~n eps ||M||, far below).
LMI_SAFETY_REL = 1e-9


class NumericalError(ArithmeticError):
    """A numerical routine (linear algebra, a bisection, an ODE) failed or produced a non-finite value.

    Not a :class:`~hai_analysis._errors.HaiError` nor a ``ValueError`` on purpose: it is an internal
    failure on valid input, never "bad input".  :func:`~hai_analysis.certify.certify_linear` turns it
    into a certificate with status :attr:`CertificateStatus.NUMERICAL_ERROR`.
    """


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
    NUMERICAL_ERROR
        A numerical routine outside the SDP solver (H-infinity norm, eigen/linear solves, expm, the phi
        ODE) raised or produced a non-finite value on a valid loop; an internal error, never a certificate
        and never "bad input" (``reason`` names the routine).
    """

    CERTIFIED = "certified"
    NOT_CERTIFIED = "not_certified"
    SOLVER_INACCURATE = "solver_inaccurate"
    SOLVER_ERROR = "solver_error"
    NUMERICAL_ERROR = "numerical_error"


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


#: cvxpy statuses after which a solve is repeated with other solver settings (the solver discipline of
#: issue 8).  ``infeasible_inaccurate`` is not among them: in a bisection near the limit it is the common
#: answer of a solve that is in fact infeasible, and retrying it would triple the cost of every failing step.
RETRY_CVXPY_STATUSES = (cps.OPTIMAL_INACCURATE, cps.USER_LIMIT, cps.SOLVER_ERROR)
#: Clarabel settings tried in turn through cvxpy (whose default factorisation is qdldl): the defaults, then
#: without Ruiz equilibration, then also with faer's factorisation.  Tolerances are never loosened.
CVXPY_RETRY_SETTINGS: tuple[dict, ...] = ({}, {"equilibrate_enable": False},
                                          {"equilibrate_enable": False, "direct_solve_method": "faer"})

#: Settings of the two-sampler searches (small-gain blocks, two timers): the same retry list.  On the
#: example a bisection step of the plant block that ended ``optimal_inaccurate`` with the defaults is
#: solved without equilibration, and the small-gain tau* rises from 0.998 s (one attempt) to 1.018 s.
BLOCK_RETRY_SETTINGS: tuple[dict, ...] = CVXPY_RETRY_SETTINGS


def worth_retrying(outcome: "SolveOutcome") -> bool:
    """Whether another solver setting may turn ``outcome`` into an accurate answer (a failure, an inaccurate
    optimum or an iteration limit; not a clear or inaccurate infeasibility)."""
    return outcome.status is CertificateStatus.SOLVER_ERROR or outcome.cvxpy_status in RETRY_CVXPY_STATUSES


def describe_settings(settings: dict) -> str:
    """``"Clarabel defaults"`` or ``"key=value, ..."``, for reasons that list solve attempts."""
    return "Clarabel defaults" if not settings else ", ".join(f"{k}={v}" for k, v in settings.items())


@dataclass(frozen=True)
class SolveOutcome:
    """Mapped result of one SDP solve (``status`` CERTIFIED means "optimal; check margins")."""

    status: CertificateStatus
    reason: str
    cvxpy_status: str | None
    solve_time: float


def solve_problem(problem: cp.Problem, block: str,
                  retries: tuple[dict, ...] = CVXPY_RETRY_SETTINGS) -> SolveOutcome:
    """Solve with Clarabel and map the status through :data:`CVXPY_STATUS_TABLE`.

    ``cvxpy.error.SolverError`` becomes SOLVER_ERROR with the message (a
    feasibility SDP may fail this way instead of reporting infeasibility);
    an unknown status becomes SOLVER_ERROR.  An outcome :func:`worth_retrying` is solved again with the
    next entry of ``retries`` (Clarabel settings); the last attempt stands (the variables hold its
    values), and its reason lists every attempt.
    """
    attempts = []
    for settings in retries:
        out = _solve_once(problem, block, settings)
        attempts.append((settings, out))
        if not worth_retrying(out):
            break
    if len(attempts) == 1:
        return out
    tried = "; ".join(f"{o.cvxpy_status or 'error'} with {describe_settings(st)}" for st, o in attempts)
    return SolveOutcome(out.status, f"{out.reason} (Clarabel attempts: {tried})", out.cvxpy_status,
                        sum(o.solve_time for _, o in attempts))


def attempts_note(outcome: SolveOutcome) -> str:
    """``" (Clarabel attempts: ...)"`` when :func:`solve_problem` retried, else ``""``: for the reason of a
    result certified after a retry."""
    k = outcome.reason.find(" (Clarabel attempts: ")
    return outcome.reason[k:] if k >= 0 else ""


def _solve_once(problem: cp.Problem, block: str, settings: dict) -> SolveOutcome:
    try:
        with warnings.catch_warnings():       # "may be inaccurate" is handled by the status table
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=SDP_SOLVER, **{"max_threads": CLARABEL_THREADS, **settings})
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

    ``value`` is ``lambda_min`` of ``M`` or of its exact power-of-two Jacobi
    equilibration ``D M D`` (see :func:`margin_of`), and ``required`` the
    safety margin for that same matrix; the inequality is accepted when
    ``value > required``.  With ``rel = 0`` (``required = 0``) this is the
    plain claim ``lambda_min > 0``.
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


def _pow2_jacobi(S: np.ndarray) -> np.ndarray | None:
    """``d`` (powers of two) with ``d_i ~ 1/sqrt(S_ii)``, or None if a diagonal entry is not positive."""
    diag = np.diag(S)
    if diag.size == 0 or not np.all(diag > 0):
        return None
    exps = -np.round(0.5 * np.log2(diag)).astype(int)
    return np.ldexp(1.0, exps)


def margin_of(name: str, M: np.ndarray, rel: float = LMI_SAFETY_REL) -> Margin:
    """Margin of the claim ``M > 0`` (symmetrised ``S``), scale-aware and sound in floating point.

    Two tests, each sound on its own (``eigvalsh`` is backward stable, its error is about
    ``n eps ||X||``, far below ``rel ||X||``):

    * plain: ``lambda_min(S) > rel ||S||_2``;
    * equilibrated: ``E = D S D`` with ``D`` the diagonal of powers of two closest to
      ``diag(S)^(-1/2)`` (so ``E`` is formed **exactly**, and ``E > 0`` iff ``S > 0``):
      ``lambda_min(E) > rel ||E||_2``.

    The test with the larger relative margin is reported.  The equilibrated one makes the check
    invariant under a diagonal change of coordinates (``S -> T' S T``), which is what a badly scaled loop
    needs: its Lyapunov matrices in the loop's own coordinates have condition numbers far beyond
    ``1/rel`` although they are well conditioned in balanced coordinates.  No absolute floor: scaling
    ``M`` by any ``c > 0`` does not change the outcome.  A non-finite ``M`` gives ``value = -inf``.
    """
    M = np.asarray(M, dtype=float)
    S = 0.5 * M + 0.5 * M.T                 # (not 0.5 (M + M'): that overflows for entries near 1e308)
    if S.size == 0:
        return Margin(name, 0.0, 0.0)
    if not np.all(np.isfinite(S)):
        return Margin(name, float("-inf"), 0.0)
    value = float(np.linalg.eigvalsh(S)[0])
    norm = float(np.linalg.norm(S, 2))
    best = Margin(name, value, rel * norm)
    d = _pow2_jacobi(S)
    if d is not None and norm > 0:
        E = S * d[:, None] * d[None, :]
        if np.all(np.isfinite(E)):
            e_norm = float(np.linalg.norm(E, 2))
            e_value = float(np.linalg.eigvalsh(E)[0])
            if e_norm > 0 and e_value / e_norm > value / norm:
                best = Margin(name, e_value, rel * e_norm)
    return best


def solver_record() -> dict:
    """Name and versions of the SDP solver stack (stored in every certificate)."""
    def v(pkg):
        try:
            return version(pkg)
        except PackageNotFoundError:
            return "unknown"
    return {"name": SDP_SOLVER, "version": v("clarabel"), "cvxpy": v("cvxpy")}
