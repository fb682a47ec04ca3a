"""Small-gain helpers: condition, rho strictly between, U, sandwich."""

import numpy as np
import pytest

from hai_analysis._errors import ParameterError
from hai_analysis.certify import LinearSmallGain, check_sandwich


@pytest.mark.parametrize("a,b", [(0.5, 1.0), (0.1, 9.0), (2.0, 0.4)])
def test_rho_strictly_between_when_small_gain_holds(a, b):
    sg = LinearSmallGain(a, b)
    assert sg.holds
    s = np.geomspace(1e-6, 1e6, 50)
    assert sg.rho_between(s)
    assert np.allclose(sg.rho(s), np.sqrt(a / b) * s)


def test_no_rho_when_small_gain_fails():
    sg = LinearSmallGain(2.0, 0.5)          # a b = 1: chi_p o chi_c = id, not < id
    assert not sg.holds
    with pytest.raises(ParameterError, match="small-gain"):
        sg.rho(1.0)


def test_U_is_max():
    sg = LinearSmallGain(0.25, 1.0)         # rho slope 0.5
    assert sg.U(1.0, 4.0) == 2.0 and sg.U(3.0, 4.0) == 3.0


def test_sandwich_detects_failure_at_large_radius():
    V = lambda z: float(z @ z) if np.linalg.norm(z) < 10 else float(np.linalg.norm(z))
    ok, r = check_sandwich(V, lambda r: 0.5 * r**2, lambda r: 2 * r**2, dim=2)
    assert not ok and r >= 10
    ok, r = check_sandwich(lambda z: float(z @ z), lambda r: 0.5 * r**2, lambda r: 2 * r**2, dim=3)
    assert ok and r is None


def test_bad_gains_raise():
    for a, b in ((-1.0, 1.0), (np.nan, 1.0), (np.inf, 1.0)):
        with pytest.raises(ParameterError, match="slope a"):
            LinearSmallGain(a, b)
    with pytest.raises(ParameterError, match="slope b"):
        LinearSmallGain(1.0, -0.5)


def test_a_zero_commander_gain_takes_twice_the_plant_slope():
    sg = LinearSmallGain(0.3, 0.0)          # chi_c = 0: chi_c^{-1} = inf, any slope above a works
    assert sg.holds and sg.rho_slope == pytest.approx(0.6) and sg.U(0.0, 1.0) == pytest.approx(0.6)
    assert LinearSmallGain(0.0, 0.0).rho_slope == 1.0
    assert LinearSmallGain(3.0, 3.0).mean_slope == 1.0 and not LinearSmallGain(3.0, 3.0).holds
