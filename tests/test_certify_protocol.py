"""One certificate protocol: load_certificate for every kind, and verify rejects every kind of tampering.

For the two-block kind (linear_hai), the closed-form and the tight linear kind (tabuada2007 as a ClosedLoop):
an edited number, an edited matrix, a tampered region, a certificate for another model and a wrong format
version are each rejected with a message naming the check.  Also: no model-name branch and no literal tau_p
outside the example's own modules.
"""

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from hai_analysis._errors import CertificateError
from hai_analysis.certify import CertifySettings, certify, load_certificate
from hai_analysis.library import MODELS, builtin_problem, verify_builtin

PACKAGE = Path(__file__).resolve().parent.parent / "hai_analysis"
# the example's own modules, and each model's own definition (where it names its parameters)
EXAMPLE_MODULES = re.compile(r"(library/_search_rescue[^/]*|reporting/_paper_[^/]*|library/_hover_trust)\.py$")


def _cert(name, **settings):
    spec = MODELS[name]
    loop, problem = builtin_problem(spec, spec.config_type())
    return certify(loop, problem, CertifySettings(front=False, **settings))


@pytest.fixture(scope="module")
def certs():
    return {"two-block": _cert("linear_hai"), "closed-form": _cert("tabuada2007", linear_method="closed-form"),
            "tight": _cert("tabuada2007", linear_method="tight")}


def _failed(cert) -> set[str]:
    rep = verify_builtin(cert)
    assert not rep.accepted
    return {c.name for c in rep.failed}


def test_every_kind_round_trips_through_load_certificate(certs, tmp_path):
    for kind, cert in certs.items():
        assert cert.certified, kind
        again = load_certificate(cert.save(tmp_path / f"{kind}.json"))
        assert type(again) is type(cert) and again.to_dict() == json.loads(json.dumps(cert.to_dict()))
        assert verify_builtin(again).accepted


def test_two_block_edited_number_matrix_region_model(certs):
    c = certs["two-block"]
    beta = {**c.blocks["plant"], "beta": c.blocks["plant"]["beta"] * 0.5}
    assert "plant: matrix inequalities (eigenvalues)" in _failed(dataclasses.replace(c, blocks={**c.blocks,
                                                                                                 "plant": beta}))
    P = [np.asarray(M) for M in c.blocks["commander"]["P"]]
    P[2] = P[2] * 0.6
    cmd = {**c.blocks["commander"], "P": P}
    assert "commander: matrix inequalities (eigenvalues)" in _failed(dataclasses.replace(
        c, blocks={**c.blocks, "commander": cmd}))
    assert "region of attraction estimate inside the region" in _failed(dataclasses.replace(
        c, region={**c.region, "sublevel": 10 * c.region["sublevel"]}))
    model = json.loads(json.dumps(c.model))
    model["parameters"]["k_x"] = 5.0
    assert "fingerprint" in _failed(dataclasses.replace(c, model=model))
    assert "rebuild model" in _failed(dataclasses.replace(c, model={**c.model, "name": "no_such_model"}))


@pytest.mark.parametrize("kind", ["closed-form", "tight"])
def test_linear_kinds_edited_number_matrix_model(certs, kind):
    c = certs[kind]
    failed = _failed(dataclasses.replace(c, tau_star=c.tau_star * 1.5))
    assert failed and all(isinstance(n, str) for n in failed)
    key = "P" if kind == "closed-form" else "P_grid"
    P = np.asarray(c.lyapunov[key], float) * (-1.0)
    assert _failed(dataclasses.replace(c, lyapunov={**c.lyapunov, key: P.tolist()}))
    other = json.loads(json.dumps(c.model))
    other["parameters"]["tau"] = 0.3
    assert "fingerprint" in _failed(dataclasses.replace(c, model=other))


def test_region_claim_of_a_linear_kind_is_the_tau_claim(certs):
    """A linear certificate's region is the whole state space; its claim to tamper with is tau* (above)."""
    assert certs["tight"].taus["plant"] == certs["tight"].tau_star


@pytest.mark.parametrize("kind", ["two-block", "closed-form", "tight"])
def test_wrong_format_version_is_refused(certs, kind, tmp_path):
    data = certs[kind].to_dict()
    data["format_version"] = "0.9"
    p = tmp_path / "old.json"
    p.write_text(json.dumps(data))
    with pytest.raises(CertificateError, match="format_version"):
        load_certificate(p)


def test_unknown_kind_is_refused(tmp_path):
    p = tmp_path / "k.json"
    p.write_text(json.dumps({"kind": "mystery"}))
    with pytest.raises(CertificateError, match="unknown certificate kind"):
        load_certificate(p)


def test_no_model_name_branches_or_literal_tau_p_outside_the_example():
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if EXAMPLE_MODULES.search(rel):
            continue
        text = path.read_text(encoding="utf-8")
        for pattern in ('== "search_and_rescue"', "== 'search_and_rescue'", '"tau_p"', '"tau_c"', "'tau_p'",
                        "'tau_c'"):
            if pattern in text:
                offenders.append(f"{rel}: {pattern}")
    assert not offenders, offenders
