"""The registry of certificate kinds: every stored file loads through it and matches its kind's JSON schema;
every kind round-trips; relabelled kinds, wrong format versions and values of the wrong type are refused by a
named check.  (Edited numbers, matrices and regions are refused by ``verify``: test_certify_protocol.py,
test_two_timer.py, test_certify_lifted.py, test_exact_claims.py.)"""

import copy
import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from hai_analysis._errors import CertificateError
from hai_analysis.certify import KINDS, Certificate, SmallGainCertificate, TwoTimerCertificate, load_certificate
from hai_analysis.certify.linear._certificate import REQUIRED_KEYS
from hai_analysis.certify._kinds import kind_of_file, read_certificate
from hai_analysis.certify._schema import schema_path
from hai_analysis.certify._sg_certificate import SG_REQUIRED_KEYS
from hai_analysis.certify._tt_certificate import TT_REQUIRED_KEYS

ROOT = Path(__file__).resolve().parent.parent
STORED = sorted(p for folder in ("certificates", "tests/data") for p in (ROOT / folder).rglob("*.json")
                if not p.name.endswith(".loop.json"))
REQUIRED = {Certificate: REQUIRED_KEYS, SmallGainCertificate: SG_REQUIRED_KEYS, TwoTimerCertificate: TT_REQUIRED_KEYS}


def _data(path):
    return json.loads(Path(path).read_text())


def _first(kind: str) -> Path:
    """The first stored certified file of ``kind``."""
    return next(p for p in STORED if kind_of_file(_data(p)).name == kind and _data(p)["status"] == "certified")


def test_the_stored_files_cover_every_kind():
    assert {kind_of_file(_data(p)).name for p in STORED} == set(KINDS)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_each_kind_has_a_valid_schema_that_states_its_format(name):
    kind = KINDS[name]
    schema = json.loads(schema_path(kind.schema).read_text())
    Draft202012Validator.check_schema(schema)
    assert tuple(schema["required"]) == REQUIRED[kind.cls]
    assert schema["properties"]["format_version"]["const"] == kind.format_version
    kinds = schema["properties"]["kind"]
    assert name in kinds.get("enum", [kinds.get("const")])


@pytest.mark.parametrize("path", STORED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_stored_file_matches_its_schema_and_round_trips(path):
    data = _data(path)
    kind = kind_of_file(data)
    errors = list(Draft202012Validator(json.loads(schema_path(kind.schema).read_text())).iter_errors(data))
    assert not errors, [e.message for e in errors[:3]]
    cert = load_certificate(path)
    assert type(cert) is kind.cls and cert.kind == kind.name
    written = json.loads(json.dumps(cert.to_dict()))
    assert written == data and written["kind"] == kind.name   # nothing lost or added; the kind always written
    assert read_certificate(written).to_dict() == cert.to_dict()


@pytest.mark.parametrize("name", ["linear-closed-form", "linear-tight", "linear-lifted"])
def test_a_linear_file_written_before_the_kind_key_still_loads(name):
    data = _data(_first(name))
    del data["kind"]
    cert = read_certificate(data)
    assert cert.kind == name and cert.to_dict()["kind"] == name


@pytest.mark.parametrize("name,other", [("two-block-small-gain", "two-timer"), ("two-timer", "two-block-small-gain"),
                                        ("linear-lifted", "linear-tight"), ("linear-tight", "linear-closed-form")])
def test_a_relabelled_kind_is_refused(name, other, tmp_path):
    data = _data(_first(name))
    data["kind"] = other
    data["format_version"] = KINDS[other].format_version
    path = tmp_path / "relabelled.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CertificateError, match=r"schema|disagrees with method|lacks required") as exc:
        load_certificate(path)
    assert str(path) in str(exc.value)


def test_an_unknown_kind_is_refused_listing_the_kinds(tmp_path):
    data = _data(_first("two-timer"))
    data["kind"] = "sum-of-squares"
    with pytest.raises(CertificateError, match="unknown certificate kind 'sum-of-squares'; kinds: two-block"):
        read_certificate(data)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_a_wrong_format_version_is_refused(name):
    data = _data(_first(name))
    data["format_version"] = "9.9"
    with pytest.raises(CertificateError, match=r"format_version '9.9' is not supported"):
        read_certificate(data)


@pytest.mark.parametrize("name,where,value", [
    ("two-block-small-gain", ("blocks", "plant", "tau"), "1.7"),
    ("two-block-small-gain", ("region", "radius"), [0.1]),
    ("two-block-small-gain", ("small_gain", "product"), None),
    ("two-timer", ("P", 0, 0, 0, 0), "1"),
    ("two-timer", ("segments", 0), 0),
    ("two-timer", ("region", "norm"), "manhattan"),
    ("linear-lifted", ("lyapunov", "P", 0, 0), True),
    ("linear-closed-form", ("tau_star",), "0.1"),
])
def test_a_value_of_the_wrong_type_is_refused_at_its_path(name, where, value):
    data = copy.deepcopy(_data(_first(name)))
    node = data
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    with pytest.raises(CertificateError) as exc:
        read_certificate(data)
    text = str(exc.value)
    assert "schema" in text or where[-1] in text
    if "schema" in text:
        assert "/".join(str(k) for k in where) in text


def test_stated_numbers_that_verify_does_not_recompute_are_refused():
    """An edited small-gain product or stored margin, and a margin of no rechecked claim, are refused by name."""
    import dataclasses

    from hai_analysis.library import verify_builtin

    sg = load_certificate(ROOT / "certificates" / "linear_hai" / "design.json")
    edits = {"stated small-gain product is c_p c_c": dataclasses.replace(sg, small_gain={**sg.small_gain, "product": 0.5}),
             "stated margins are the recomputed ones": dataclasses.replace(
                 sg, margins=(dataclasses.replace(sg.margins[0], value=-1.0),) + sg.margins[1:])}
    for check, cert in edits.items():
        report = verify_builtin(cert)
        assert not report.accepted and check in {c.name for c in report.failed}, check
    made_up = dataclasses.replace(sg, margins=sg.margins + (dataclasses.replace(sg.margins[0], name="made up > 0"),))
    assert "is not a claim that verify rechecks" in verify_builtin(made_up).message()
    tt = load_certificate(ROOT / "certificates" / "search_and_rescue" / "two_timer.json")
    k = next(i for i, m in enumerate(tt.margins) if "flow" in m.name)
    edited = dataclasses.replace(tt, margins=tt.margins[:k] + (dataclasses.replace(tt.margins[k], value=tt.margins[k].value * 2),)
                                 + tt.margins[k + 1:])
    report = verify_builtin(edited)
    assert not report.accepted and "stated margins are the recomputed ones" in {c.name for c in report.failed}
