"""Certificates: the check value end to end, save/load, schema, verify and tampering."""

import json

import numpy as np
import pytest

from hai_analysis._errors import CertificateError
from hai_analysis.certify import (FORMAT_VERSION, SCHEMA_PATH, Certificate, LinearLoop, certify_linear,
                                  classic_loops, verify)
from hai_analysis.certify.linear._certificate import REQUIRED_KEYS

CHECK_TOL = 1e-4
LOOP = classic_loops()["tabuada2007"]


@pytest.fixture(scope="module")
def certs():
    return {m: certify_linear(LOOP, m) for m in ("closed-form", "tight")}


def test_check_value_certificate(certs):
    c = certs["closed-form"]
    assert c.certified
    assert abs(c.constants["gamma"] - 7.25616) < CHECK_TOL
    assert abs(c.constants["L"] - 4.12311) < CHECK_TOL
    assert abs(c.tau_star - 0.16186) < CHECK_TOL
    assert abs(c.tau_periodic_exact - 0.595) < 1e-3


def test_tight_beats_closed_form_and_stays_below_exact(certs):
    t, c = certs["tight"], certs["closed-form"]
    assert t.certified
    assert c.tau_star < t.tau_star <= t.tau_periodic_exact


@pytest.mark.parametrize("method", ["closed-form", "tight"])
def test_verify_accepts_and_roundtrips(certs, tmp_path, method):
    path = certs[method].save(tmp_path / "c.json")
    loaded = Certificate.load(path)
    assert loaded == certs[method]
    report = verify(loaded, LOOP)
    assert report.accepted, report.message()
    assert any(ch.name.endswith("[exact]") for ch in report.checks)


def test_schema_matches_format():
    schema = json.loads(SCHEMA_PATH.read_text())
    assert tuple(schema["required"]) == REQUIRED_KEYS
    assert schema["properties"]["format_version"]["const"] == FORMAT_VERSION


def test_load_rejects_bad_version_and_missing_keys(certs, tmp_path):
    d = certs["closed-form"].to_dict()
    p = tmp_path / "c.json"
    p.write_text(json.dumps({**d, "format_version": "0.1"}))
    with pytest.raises(CertificateError, match="format_version"):
        Certificate.load(p)
    d.pop("margins")
    p.write_text(json.dumps(d))
    with pytest.raises(CertificateError, match="margins"):
        Certificate.load(p)


def _edited(cert, fn):
    d = json.loads(json.dumps(cert.to_dict()))
    fn(d)
    return Certificate.from_dict(d)


def test_edited_gamma_rejected_by_brl(certs):
    bad = _edited(certs["closed-form"], lambda d: d["constants"].__setitem__("gamma", 7.0))
    rep = verify(bad, LOOP)
    assert not rep.accepted
    assert any("BRL" in ch.name for ch in rep.failed)
    assert "witness" in rep.message()


def test_edited_tau_rejected_by_phi_ode(certs):
    bad = _edited(certs["closed-form"], lambda d: d.__setitem__("tau_star", 0.17))
    rep = verify(bad, LOOP)
    assert [ch.name for ch in rep.failed] == ["tau* <= phi-ODE bound"]


def test_edited_lyapunov_entry_rejected(certs):
    def edit(d):
        d["lyapunov"]["P_grid"][3][0][0] *= 0.5
    rep = verify(_edited(certs["tight"], edit), LOOP)
    assert not rep.accepted
    assert any(ch.name.startswith(("flow segment", "jump", "P(")) for ch in rep.failed)


def test_edited_model_entry_rejected(certs):
    rep = verify(_edited(certs["tight"], lambda d: d["loop"]["A"][1].__setitem__(0, -2.5)), LOOP)
    assert "stored model matches fingerprint" in [ch.name for ch in rep.failed]


def test_other_loop_rejected_by_fingerprint(certs):
    other = LinearLoop(LOOP.A, LOOP.B, np.array([[1.0, -4.5]]))
    rep = verify(certs["tight"], other)
    assert [ch.name for ch in rep.failed] == ["fingerprint"]


def test_stretched_tight_tau_rejected(certs):
    bad = _edited(certs["tight"], lambda d: d.__setitem__("tau_star", d["tau_star"] * 1.5))
    assert not verify(bad, LOOP).accepted
