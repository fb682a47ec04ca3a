"""Units of the block coordinates (BlockCoordinates.scale) and the example's mean radial offset.

The small-gain bound ``V_i' <= -a_i V_i + beta_i |xi_j|^2`` measures the other block in its own
units, so ``c_p c_c`` depends on them while the loop does not.  In the symmetry reduction's unit
coordinates the commander's coupling into ``rho`` grows as ``sqrt(n_a)``; in the mean radial offset
it does not.  Tolerances are stated where they are used.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hai_analysis._errors import ParameterError
from hai_analysis.certify import BlockCoordinates, CertifySettings, SmallGainCertificate, certify
from hai_analysis.certify._pipeline import prepare_blocks, region_level, sublevel
from hai_analysis.certify._rescale import rescale_blocks
from hai_analysis.certify._two_block import LinearBlock, UncertainInput, best_block, small_gain
from hai_analysis.library import SearchRescueConfig
from hai_analysis.library._certify_builtin import verify_builtin
from hai_analysis.library._search_rescue_problem import LEGACY_RADIAL, search_and_rescue_problem

#: Rounding of a change of units (relative).
UNITS_TOL = 1e-12


# ------------------------------------------------------------------ BlockCoordinates.scale
def test_scaled_coordinates_multiply_each_state_and_round_trip():
    lift = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])       # r = (y0, y2); y1 is the decoupled remainder
    coords = BlockCoordinates((4, 5, 6), lift, decoupled=1, scale=(0.5, 2.0, 3.0))
    y = np.array([[1.0, -2.0, 4.0]])
    np.testing.assert_allclose(coords.xi(y), [[0.5, 4.0, 12.0]], rtol=UNITS_TOL)
    import casadi as ca

    sym = np.asarray(ca.Function("xi", [], [coords.xi_sym(ca.DM(y.T))])()["o0"]).ravel()
    np.testing.assert_allclose(sym, [0.5, 4.0, 12.0], rtol=UNITS_TOL)
    back = BlockCoordinates.from_dict(json.loads(json.dumps(coords.to_dict())))
    assert back.scale == coords.scale and back.decoupled == 1
    assert "scale" not in BlockCoordinates((0, 1), np.eye(2)).to_dict()   # unscaled records keep their form


@pytest.mark.parametrize("scale", [(1.0,), (1.0, 0.0), (1.0, float("nan")), (1.0, -2.0)])
def test_a_bad_scale_is_refused(scale):
    with pytest.raises(ParameterError, match="coordinate scale must be 2 positive finite numbers"):
        BlockCoordinates((0, 1), np.eye(2), scale=scale)


def test_the_sublevel_keeps_the_region_in_scaled_units():
    """|x| <= |xi| / c: the level is (c r)^2."""
    region = {"radius": 0.1, "bounds": "plant block", "coordinate_scale": 0.25}
    assert region_level(region) == pytest.approx((0.025) ** 2, rel=UNITS_TOL)
    assert sublevel(region, 3.0) == region_level(region)
    assert region_level({"radius": 0.1}) == pytest.approx(0.01, rel=UNITS_TOL)


# ------------------------------------------------------------------ rescale_blocks
def _pair():
    rng = np.random.default_rng(4)
    p = LinearBlock("plant", rng.normal(size=(3, 3)) - 3 * np.eye(3), rng.normal(size=(3, 2)), np.diag([1.0, 1.0, 0.0]),
                    ("a", "b", "e"), (UncertainInput("u", rng.normal(size=(3, 1)), rng.normal(size=(2, 5)), 0.1),))
    c = LinearBlock("commander", rng.normal(size=(2, 2)) - 3 * np.eye(2), rng.normal(size=(2, 3)), np.diag([1.0, 0.0]),
                    ("x", "e"), (UncertainInput("v", rng.normal(size=(2, 1)), rng.normal(size=(1, 5)), 0.2),))
    return p, c


def test_rescaling_is_the_same_system_in_other_units():
    """The joined flow matrix is similar (D M D^-1), and remainders see the same signals."""
    p, c = _pair()
    dp, dc = np.array([0.1, 2.0, 1.0]), np.array([5.0, 1.0])
    ps, cs = rescale_blocks(p, c, dp, dc)
    M = np.block([[p.F, p.N], [c.N, c.F]])
    Ms = np.block([[ps.F, ps.N], [cs.N, cs.F]])
    D = np.diag(np.r_[dp, dc])
    np.testing.assert_allclose(Ms, D @ M @ np.linalg.inv(D), rtol=UNITS_TOL, atol=UNITS_TOL)
    xi = np.random.default_rng(1).normal(size=5)
    pairs = ((p.uncertain[0], ps.uncertain[0], np.r_[dp, dc]), (c.uncertain[0], cs.uncertain[0], np.r_[dc, dp]))
    for u, us, d in pairs:
        np.testing.assert_allclose(us.G @ (d * xi), u.G @ xi, rtol=UNITS_TOL)
    np.testing.assert_allclose(ps.uncertain[0].E, dp[:, None] * p.uncertain[0].E, rtol=UNITS_TOL)
    assert ps.J is p.J and cs.J is c.J


def test_rescaling_refuses_a_wrong_scale():
    p, c = _pair()
    with pytest.raises(ParameterError, match="plant scale must be 3 positive finite numbers"):
        rescale_blocks(p, c, [1.0, 2.0])


# ------------------------------------------------------------------ the example in mean radial units
@pytest.fixture(scope="module")
def blocks_10():
    out = {}
    for radial in ("mean", "unit"):
        loop, prob = search_and_rescue_problem(radial=radial)
        out[radial] = prepare_blocks(loop, prob, CertifySettings(), 0.0)[1]
    return out


def test_the_mean_offset_is_the_unit_offset_divided_by_sqrt_n(blocks_10):
    c = 1 / np.sqrt(10)
    unit, mean = blocks_10["unit"], blocks_10["mean"]
    assert mean.coordinates["plant"].scale == pytest.approx((c, c, 1.0), rel=UNITS_TOL)
    assert unit.coordinates["plant"].scale is None and "coordinate_scale" not in unit.region
    assert mean.region["coordinate_scale"] == pytest.approx(c, rel=UNITS_TOL)
    np.testing.assert_allclose(mean.plant.N[0], c * unit.plant.N[0], rtol=UNITS_TOL, atol=1e-15)
    np.testing.assert_allclose(mean.commander.N[:, 0], unit.commander.N[:, 0] / c, rtol=UNITS_TOL, atol=1e-15)


@pytest.mark.parametrize("n_agents, mean_below, unit_above", [(10, 0.2, 0.6), (100, 0.2, 6.0)])
def test_the_small_gain_product_does_not_grow_with_the_swarm_in_mean_units(n_agents, mean_below, unit_above):
    """At tau = 0.5 s: 0.18 (10 agents) and 0.14 (100) in mean units, 0.67 and 6.6 in unit ones (measured)."""
    products = {}
    for radial in ("mean", "unit"):
        loop, prob = search_and_rescue_problem(SearchRescueConfig(n_agents=n_agents), radial=radial)
        data = prepare_blocks(loop, prob, CertifySettings(), 0.0)[1]
        products[radial] = small_gain(best_block(data.plant, 0.5), best_block(data.commander, 0.5)).product
    assert products["mean"] < mean_below < unit_above < products["unit"]


@pytest.fixture(scope="module")
def mean_certificate():
    loop, prob = search_and_rescue_problem()
    return certify(loop, prob, CertifySettings(front=False))


def test_the_mean_units_certify_a_larger_tau_and_verify(mean_certificate):
    """tau* = 1.018 s in mean units against 0.620 s in unit ones (legacy certificates); 0.998 s before the
    two-sampler searches took the retry list of Clarabel settings (a step that ended inaccurate)."""
    cert = mean_certificate
    assert cert.certified and cert.model["options"]["radial"] == "mean"
    assert cert.taus["plant"] == pytest.approx(1.018, abs=2e-3)
    assert cert.region["sublevel"] == pytest.approx((0.1 / np.sqrt(10)) ** 2, rel=UNITS_TOL)
    report = verify_builtin(cert)
    assert report.accepted, report.message()


def test_a_record_without_the_option_is_rebuilt_in_unit_coordinates(mean_certificate):
    """The stored certificates predate the option: their records rebuild the unit coordinates."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "certificates" / "search_and_rescue"
    legacy = SmallGainCertificate.load(root / "reference.json")
    assert "radial" not in legacy.model["options"] and LEGACY_RADIAL == "unit"
    assert verify_builtin(legacy).accepted
    # the new certificate relabelled as legacy (option removed) no longer matches its model
    model = json.loads(json.dumps(mean_certificate.model))
    del model["options"]["radial"]
    report = verify_builtin(dataclasses.replace(mean_certificate, model=model))
    assert not report.accepted and "plant: blocks match the model" in report.message()


def test_an_edited_scale_is_rejected(mean_certificate):
    plant = dict(mean_certificate.blocks["plant"])
    coords = dict(plant["coordinates"])
    coords["scale"] = [2.0 * coords["scale"][0], *coords["scale"][1:]]
    plant["coordinates"] = coords
    blocks = {**mean_certificate.blocks, "plant": plant}
    report = verify_builtin(dataclasses.replace(mean_certificate, blocks=blocks))
    assert not report.accepted and "plant: blocks match the model" in report.message()


def test_the_cli_option_selects_the_unit_coordinates(tmp_path):
    """--option radial=unit gives the certificate of the unit coordinates, recorded as such: their tau* is
    0.620 s (legacy certificates), so 0.6 s is certified and 0.7 s is not, which the mean units certify
    (1.018 s, test above).  Requested taus: two checks instead of the minute-long search."""
    from click.testing import CliRunner

    from hai_analysis.cli import main

    out = tmp_path / "unit.json"
    args = ["certify", "search_and_rescue", "--option", "radial=unit", "--method", "small-gain", "--no-front", "--quiet"]
    res = CliRunner().invoke(main, args + ["--tau", "0.6", "--out", str(out)])
    assert res.exit_code == 0, res.output
    cert = SmallGainCertificate.load(out)
    assert cert.model["options"]["radial"] == "unit" and "scale" not in cert.blocks["plant"]["coordinates"]
    assert cert.taus == {"plant": 0.6, "commander": 0.6}
    res = CliRunner().invoke(main, args + ["--tau", "0.7"])
    assert res.exit_code == 1 and "c_p c_c" in res.output, res.output
