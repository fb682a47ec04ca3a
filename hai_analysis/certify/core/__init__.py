"""The engine's kernel: outcomes, solver calls, margins, claims, exact arithmetic and proofs.

Everything here is independent of the certificate methods: a method states its matrix inequalities once
as claims (:mod:`._claims`), and the search, the floating-point recheck and the exact verifier all read
that list (:func:`sdp_constraints` or, for SDPs assembled without cvxpy, :func:`conic_data`;
:func:`float_margins`, :func:`exact_proofs`, :func:`judge`).
"""

from ._affine import AFFINE, AffineMatrix
from ._claims import (EXACT, FLOAT, SDP, Algebra, Bound, ClaimProof, MatrixClaim, ScalarClaim, exact_proofs,
                      float_margins, judge, sdp_constraints)
from ._conic import ConicData, ConicLine, conic_data
from ._report import MATRIX_TOL, Check, VerificationReport, stated_margins_check
from ._exact import EXACT_LDL_MAX_ROWS, UNIT_ROUNDOFF, ExactMatrix, PDProof, verified_positive_definite
from ._status import (CVXPY_STATUS_TABLE, LMI_SAFETY_REL, CertificateStatus, Margin, NumericalError, SolveOutcome,
                      margin_of, solve_problem)

__all__ = ["ExactMatrix", "PDProof", "verified_positive_definite", "UNIT_ROUNDOFF", "EXACT_LDL_MAX_ROWS", "Algebra", "FLOAT", "SDP",
           "EXACT", "AFFINE", "AffineMatrix", "Bound", "ConicData", "ConicLine", "conic_data", "Check", "VerificationReport", "MATRIX_TOL", "stated_margins_check", "MatrixClaim", "ScalarClaim", "ClaimProof", "sdp_constraints", "float_margins", "exact_proofs",
           "judge", "CVXPY_STATUS_TABLE", "LMI_SAFETY_REL", "CertificateStatus", "Margin", "NumericalError",
           "SolveOutcome", "margin_of", "solve_problem"]
