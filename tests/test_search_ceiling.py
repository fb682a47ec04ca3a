"""Fronts and bounds that say what they are (issue 22): each front point's tau_c by its own bisection, and
every value that reached the end of the search bracket marked as a lower bound (``>=``) in the certificate,
its summary and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis._errors import CertificateError
from hai_analysis.certify import SmallGainCertificate, TwoTimerCertificate, load_certificate
from hai_analysis.certify._search import geometric_bisection
from hai_analysis.cli import main

DATA = Path(__file__).resolve().parent / "data"
CERTS = Path(__file__).resolve().parents[1] / "certificates"


class Threshold:
    """A solution that certifies exactly when ``value <= limit``."""

    limit = 3.0

    def __init__(self, value):
        self.value, self.certified = value, value <= self.limit


def test_bisection_below_the_ceiling_ends_within_a_failed_value():
    tried = []
    b = geometric_bisection(lambda v: tried.append(v) or Threshold(v), 1.0, 8.0, 30)
    assert not b.at_ceiling and b.value <= 3.0 and b.value == pytest.approx(3.0, rel=1e-6)
    assert tried[:2] == [1.0, 8.0]                       # lo, then the ceiling, then the bisection
    assert any(v > b.value and not Threshold(v).certified for v in tried)


def test_bisection_that_certifies_the_ceiling_stops_there_and_says_so():
    b = geometric_bisection(Threshold, 1.0, 2.0, 30)
    assert b.at_ceiling and b.value == 2.0 and b.solution.value == 2.0


def test_bisection_whose_lower_end_fails_finds_nothing():
    b = geometric_bisection(Threshold, 4.0, 8.0, 30)
    assert b.value is None and not b.at_ceiling and b.solution.value == 4.0


def test_the_front_is_bisected_per_point_and_the_ceiling_is_marked(tmp_path):
    """The issue's case: --tau-hi 1 --front-grid 0.1,0.5 printed tau* = 0.9884 s and the front (0.1, 0.5),
    (0.5, 0.5), below the common tau, because the grid values were the tau_c candidates."""
    out = tmp_path / "cert.json"
    res = CliRunner().invoke(main, ["certify", "linear_hai", "--tau-hi", "1", "--front-grid", "0.1,0.5", "--out",
                                    str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "tau_p* >= 1 s, tau_c* >= 1 s" in res.output
    cert = load_certificate(out)
    assert isinstance(cert, SmallGainCertificate)
    assert cert.taus == {"plant": 1.0, "commander": 1.0}
    assert cert.search == {"tau_hi": 1.0, "tau_at_ceiling": True, "front_at_ceiling": [0.1, 0.5]}
    assert cert.front == [[0.1, 1.0], [0.5, 1.0]]
    assert cert.front_text() == "(0.1, >= 1), (0.5, >= 1)"


def test_a_front_point_below_the_ceiling_is_a_bisection_result_not_a_grid_value():
    """At tau_p = 1.5 s the largest tau_c of linear_hai is 2.29 s (bisection on [0.05, 8]): below tau_hi = 4."""
    res = CliRunner().invoke(main, ["certify", "linear_hai", "--tau", "1", "--tau-hi", "4", "--front-grid", "1.5",
                                    "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    (tp, tc), = data["front"]
    assert tp == 1.5 and data["search"] == {"tau_hi": 4.0, "tau_at_ceiling": False, "front_at_ceiling": []}
    assert 1.704 < tc < 4.0 and tc not in (1.5, 4.0)              # above the common tau* 1.704 s of linear_hai


@pytest.mark.parametrize("search", [{"tau_hi": "8"}, [], {"tau_hi": 8.0, "tau_at_ceiling": 1, "front_at_ceiling": []},
                                    {"tau_hi": 8.0, "tau_at_ceiling": False, "front_at_ceiling": ["x"]}])
def test_a_malformed_search_record_is_refused_by_name(tmp_path, search):
    data = json.loads((CERTS / "linear_hai" / "design.json").read_text())
    data["search"] = search
    with pytest.raises(CertificateError, match=r"'search' must be an object|schema \(small-gain.schema.json\): at /search"):
        SmallGainCertificate.from_dict(data)


def test_files_written_before_the_search_record_load_without_a_claim_of_ceiling():
    for path, cls in ((CERTS / "linear_hai" / "design.json", SmallGainCertificate),
                      (DATA / "two_timer_fixed_grid.json", TwoTimerCertificate)):
        cert = load_certificate(path)
        assert isinstance(cert, cls) and cert.search == {}
        assert "search" not in cert.to_dict() and "methods_tried" not in cert.to_dict()
        assert type(cert).from_dict(cert.to_dict()) == cert
