"""The default method (issue 22, acceptance 4): ``--method auto`` certifies two-sampler models by small gain
and, where small gain does not certify, by the two-timer method; the certificate lists the methods tried.

The two model files of ``tests/data/models`` were written for these tests (nonlinear, tau parameters with
other names than the shipped files'): at ``tau_p = tau_c = 3 s`` small gain fails on both (``c_p c_c`` about
5) and the two-timer method certifies them.  Requested taus keep the test to one two-timer feasibility solve
and its rate search (about a minute each); the full search is the same code path.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis._errors import CertificateError, ParameterError
from hai_analysis.certify import SmallGainCertificate, certify_auto, load_certificate
from hai_analysis.cli import main
from hai_analysis.library import tabuada_loop

DATA = Path(__file__).resolve().parent / "data" / "models"
CERTS = Path(__file__).resolve().parents[1] / "certificates"


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def check_auto_certifies_a_new_model_file_that_small_gain_cannot(name, tmp_path):
    model = DATA / f"{name}.toml"
    out = tmp_path / "cert.json"
    res = _run("certify", model, "--tau-p", 3, "--tau-c", 3, "--no-front", "--json", "--quiet", "--out", out)
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["kind"] == "two-timer" and data["status"] == "certified"
    assert data["taus"] == {"plant": 3.0, "commander": 3.0}
    sg, tt = data["methods_tried"]
    assert sg["method"] == "small-gain" and sg["status"] == "not_certified" and "c_p c_c" in sg["reason"]
    assert tt["method"] == "two-timer" and tt["status"] == "certified" and tt["taus"] == data["taus"]
    res = _run("verify", out, model)
    assert res.exit_code == 0 and "accepted" in res.output, res.output
    res = _run("certify", model, "--method", "small-gain", "--tau-p", 3, "--tau-c", 3, "--no-front", "--quiet")
    assert res.exit_code == 1 and "c_p c_c" in res.output, res.output      # small gain alone: not certified


def test_auto_certifies_a_new_model_file_that_small_gain_cannot(tmp_path):
    check_auto_certifies_a_new_model_file_that_small_gain_cannot("trust_saturation", tmp_path)


def test_auto_keeps_the_small_gain_certificate_when_it_certifies_and_says_what_was_not_run(tmp_path):
    res = _run("certify", "linear_hai", "--tau-p", 0.2, "--tau-c", 0.5, "--no-front", "--json", "--quiet")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["kind"] == "two-block-small-gain"
    assert [r["method"] for r in data["methods_tried"]] == ["small-gain", "two-timer"]
    assert data["methods_tried"][0]["status"] == "certified"
    assert data["methods_tried"][1]["status"] == "not tried" and "--method two-timer" in data["methods_tried"][1]["reason"]


def test_check_mode_leaves_the_two_timer_method_out_with_the_reason():
    res = _run("certify", "search_and_rescue", "--mode", "check", "--json", "--quiet")
    assert res.exit_code == 1, res.output
    data = json.loads(res.output)
    assert data["methods_tried"][1]["status"] == "not tried" and "check mode" in data["methods_tried"][1]["reason"]


def test_an_explicit_method_is_run_alone():
    res = _run("certify", "linear_hai", "--method", "small-gain", "--tau-p", 0.2, "--tau-c", 0.5, "--no-front",
               "--json", "--quiet")
    assert res.exit_code == 0 and "methods_tried" not in json.loads(res.output), res.output


def test_methods_tried_round_trip_and_malformed_records_are_refused():
    data = json.loads((CERTS / "linear_hai" / "design.json").read_text())
    data["methods_tried"] = [{"method": "small-gain", "status": "certified", "taus": {"plant": 1.7, "commander": 1.7},
                              "reason": "", "seconds": 20.0}]
    cert = SmallGainCertificate.from_dict(data)
    assert SmallGainCertificate.from_dict(cert.to_dict()) == cert and "methods tried: small-gain" in cert.summary()
    for bad in ({"method": "x"}, "all", [{"method": 1, "status": "", "taus": None, "reason": "", "seconds": None}]):
        data["methods_tried"] = bad if isinstance(bad, (list, str)) else [bad]
        with pytest.raises(CertificateError, match=r"'methods_tried' must be a list|schema \(small-gain.schema.json\): at /methods_tried"):
            SmallGainCertificate.from_dict(data)
    assert load_certificate(CERTS / "linear_hai" / "design.json").methods_tried == []


def test_certify_auto_refuses_a_one_sampler_loop():
    with pytest.raises(ParameterError, match="certify_auto is for two samplers"):
        certify_auto(tabuada_loop())
