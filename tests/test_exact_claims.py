"""Issue 22 (verification as strong as it says): every claim of a certificate is decided exactly, at every size.

The claims kernel (``hai_analysis.certify.core``) states each family's inequalities once; ``verify`` proves each
of them on the exact rational matrices of the stored floats: a verified Cholesky test (Rump 2006) where the
margin is above floating-point resolution, exact fraction-free elimination (Sylvester's criterion) below it.
The stored no-hooks certificate of the paper's example has a 21-state plant block whose flow claims have 25
rows: beyond the 16-row limit of the earlier rational checker, which reported "all hold exactly" there
while checking nothing.  Here one diagonal entry of one ``P_k`` is moved to where the claim
``P_k - I > 0`` holds by less than one ulp, then one ulp further, where it fails: the first is proved, the
second is rejected with the claim named.
"""

import json
import math
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from hai_analysis.certify._two_block import block_proofs
from hai_analysis.certify.core import EXACT_LDL_MAX_ROWS, ExactMatrix, verified_positive_definite
from hai_analysis.certify.core._exact import integer_leading_minors_positive

ROOT = Path(__file__).resolve().parent.parent
NO_HOOKS = ROOT / "certificates" / "search_and_rescue" / "forced_no_hooks.json"


def _verify_json(path: Path):
    out = subprocess.run([sys.executable, "-m", "hai_analysis.cli", "verify", str(path), "--json"],
                         capture_output=True, text=True)
    return out.returncode, json.loads(out.stdout) if out.stdout.strip().startswith("{") else None


def _last_pivot(M) -> Fraction:
    """Last pivot of the exact LDL' of M (rational elimination): M > 0 iff it and the earlier ones are > 0."""
    A = [[Fraction(float(v)) for v in row] for row in M]
    n = len(A)
    for k in range(n - 1):
        for i in range(k + 1, n):
            f = A[i][k] / A[k][k]
            for j in range(k + 1, n):
                A[i][j] -= f * A[k][j]
    return A[n - 1][n - 1]


@pytest.fixture(scope="module")
def stored():
    return json.loads(NO_HOOKS.read_text())


def test_stored_certificate_with_a_21_state_block_is_proved_claim_by_claim(stored):
    code, rep = _verify_json(NO_HOOKS)
    assert code == 0 and rep["accepted"]
    checks = {c["name"]: c for c in rep["checks"]}
    exact = checks["plant: every claim proved exactly (exact rational arithmetic)"]
    floats = checks["plant: matrix inequalities (eigenvalues)"]
    n_claims = int(floats["detail"].split(" inequalities")[0])
    assert exact["passed"] and exact["detail"].startswith(f"{n_claims} claims proved")
    rows = int(exact["detail"].split("largest ")[1].split(" rows")[0])
    assert len(stored["blocks"]["plant"]["P"][0]) == 21 and rows > 20


def _edited(stored, value: float):
    rec = json.loads(json.dumps(stored))
    P = rec["blocks"]["plant"]["P"]
    P[-1][20][20] = value
    return rec


def test_a_one_ulp_edit_that_breaks_a_claim_is_rejected_and_named(stored, tmp_path):
    rec = stored["blocks"]["plant"]
    PN = np.array(rec["P"][-1], float)
    n = PN.shape[0]
    d = _last_pivot(PN - np.eye(n))                       # P_N - I > 0 holds with this last pivot
    target = Fraction(float(PN[n - 1, n - 1])) - d       # the diagonal entry at which the pivot is exactly 0
    below = float(target)
    if Fraction(below) > target:
        below = math.nextafter(below, -math.inf)
    above = math.nextafter(below, math.inf)               # one ulp apart, on either side of the boundary
    assert Fraction(below) <= target < Fraction(above)
    N = len(rec["P"]) - 1
    claim = f"plant: P_{N} - I > 0"
    results = {}
    for label, value in (("holds", above), ("fails", below)):
        P = [np.array(M, float) for M in rec["P"]]
        P[-1][n - 1, n - 1] = value
        proofs = {p.name: p for p in block_proofs(_block(rec), P, rec["tau"], rec["a"], rec["beta"], rec["lambda"])}
        results[label] = proofs[claim]
    assert results["holds"].proved, results["holds"].detail
    assert not results["fails"].proved and "not positive definite" in results["fails"].detail
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(_edited(stored, below)))
    code, rep = _verify_json(path)
    assert code == 1 and not rep["accepted"]
    failed = [c for c in rep["checks"] if not c["passed"]]
    exact = [c for c in failed if "proved exactly" in c["name"]]
    assert exact and claim in exact[0]["detail"]


def _block(rec):
    from hai_analysis.certify._verify_general import _block_from

    return _block_from(rec, "plant")


def test_exact_elimination_decides_below_the_floating_point_resolution():
    # [[1, 1], [1, 1 + 2^-52]]: positive definite with lambda_min ~ 1e-16, far below what a float test can see
    assert verified_positive_definite(ExactMatrix.from_float([[1.0, 1.0], [1.0, 1.0 + 2.0**-52]])).proved
    assert not verified_positive_definite(ExactMatrix.from_float([[1.0, 1.0], [1.0, 1.0]])).proved
    ok, k = integer_leading_minors_positive(np.array([[2, -1, 0], [-1, 2, -1], [0, -1, 2]], dtype=object))
    assert ok and k == 3
    ok, k = integer_leading_minors_positive(np.array([[1, 2], [2, 1]], dtype=object))
    assert not ok and k == 1
    assert EXACT_LDL_MAX_ROWS >= 100


def test_exact_matrix_arithmetic_is_exact():
    rng = np.random.default_rng(3)
    A, B = rng.standard_normal((4, 3)), rng.standard_normal((3, 5))
    e = ExactMatrix.from_float(A) @ ExactMatrix.from_float(B)
    want = [[sum(Fraction(A[i, k]) * Fraction(B[k, j]) for k in range(3)) for j in range(5)] for i in range(4)]
    assert e.to_fractions() == want
    q = Fraction(7, 3)
    assert (q * ExactMatrix.from_float(A)).to_fractions() == [[q * Fraction(v) for v in row] for row in A]
    s = (ExactMatrix.from_float(A) / 3 + ExactMatrix.from_float(A) / 5).to_fractions()
    assert s == [[Fraction(v) * Fraction(8, 15) for v in row] for row in A]
    f = (ExactMatrix.from_float(A) / 3).to_float()
    assert np.array_equal(f, np.array([[float(Fraction(v) / 3) for v in row] for row in A]))
