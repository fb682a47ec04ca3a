"""LinearLoop construction, file reading, fingerprint, exact periodic limit."""

import json

import numpy as np
import pytest

from hai_analysis._errors import ModelDimensionError, ParameterError
from hai_analysis.certify import LinearLoop, classic_loops, discretised_loop_matrix, exact_periodic_limit


def test_shapes_and_matrices():
    loop = classic_loops()["tabuada2007"]
    F, J = loop.flow_matrix(), loop.jump_matrix()
    assert F.shape == (4, 4) and np.allclose(F[:2, :2], [[0, 1], [-1, -1]])
    assert np.allclose(F[2:], -F[:2])          # e' = -x' for state feedback
    assert np.allclose(J, np.diag([1, 1, 0, 0]))


def test_dimension_errors_name_the_key():
    with pytest.raises(ModelDimensionError, match="'K'"):
        LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4, 0]])
    with pytest.raises(ModelDimensionError, match="'B'"):
        LinearLoop([[0, 1], [-2, 3]], [[0], [1], [2]], [[1, -4]])
    with pytest.raises(ParameterError, match="NaN"):
        LinearLoop([[0, np.nan], [-2, 3]], [[0], [1]], [[1, -4]])


def test_from_file_toml_and_json(tmp_path):
    t = tmp_path / "l.toml"
    t.write_text('name = "t"\nA = [[0, 1], [-2, 3]]\nB = [[0], [1]]\nK = [[1, -4]]\n')
    j = tmp_path / "l.json"
    j.write_text(json.dumps({"A": [[0, 1], [-2, 3]], "B": [[0], [1]], "K": [[1, -4]]}))
    assert LinearLoop.from_file(t).fingerprint() == LinearLoop.from_file(j).fingerprint()
    bad = tmp_path / "b.toml"
    bad.write_text('A = [[0, 1], [-2, 3]]\nB = [[0], [1]]\n')
    with pytest.raises(ParameterError, match="missing key 'K'"):
        LinearLoop.from_file(bad)
    bad.write_text('A = [[0, 1], [-2, 3]]\nB = [[0], [1]]\nK = [[1, -4]]\nGain = 3\n')
    with pytest.raises(ParameterError, match="unknown key"):
        LinearLoop.from_file(bad)


def test_fingerprint_changes_with_any_entry():
    loop = classic_loops()["tabuada2007"]
    A = loop.A.copy()
    A[1, 1] = np.nextafter(A[1, 1], 10)
    assert LinearLoop(A, loop.B, loop.K).fingerprint() != loop.fingerprint()
    assert LinearLoop(loop.A, loop.B, loop.K, name="other").fingerprint() == loop.fingerprint()


@pytest.mark.parametrize("name,limit,tol", [("tabuada2007", 0.595, 1e-3), ("zhang2001", 1.7294, 1e-4)])
def test_exact_periodic_limit_known_values(name, limit, tol):
    loop = classic_loops()[name]
    h = exact_periodic_limit(loop)
    assert abs(h - limit) < tol
    rho = lambda hh: np.max(np.abs(np.linalg.eigvals(discretised_loop_matrix(loop, hh))))
    assert rho(h * (1 - 1e-6)) < 1 <= rho(h * (1 + 1e-6))


def test_discretisation_of_scalar_loop():
    # x' = a x + b k x_k: x_{k+1} = (e^{ah} + (e^{ah} - 1) b k / a) x_k
    a, b, k, h = 0.5, 1.0, -2.0, 0.3
    loop = LinearLoop([[a]], [[b]], [[k]])
    want = np.exp(a * h) + (np.exp(a * h) - 1) * b * k / a
    assert discretised_loop_matrix(loop, h)[0, 0] == pytest.approx(want, rel=1e-12)
    # here Phi = 4 - 3 e^{ah}, which reaches -1 at e^{ah} = 5/3
    assert exact_periodic_limit(loop) == pytest.approx(np.log(5.0 / 3.0) / a, rel=1e-9)


def test_unstable_closed_loop_has_zero_limit():
    assert exact_periodic_limit(LinearLoop([[1.0]], [[1.0]], [[0.5]])) == 0.0
