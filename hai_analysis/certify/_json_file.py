"""Reading and writing certificate files: atomic JSON out, validated JSON in."""

from __future__ import annotations

import json
from pathlib import Path

from .. import _input
from .._atomic import atomic_write
from .._errors import CertificateError

__all__ = ["save_json", "load_json", "check_keys"]


def save_json(data: dict, path: str | Path) -> Path:
    """Write ``data`` as JSON atomically (temp file + ``os.replace``), creating the folder; NaN is refused."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(text), binary=False)


#: What a certificate file is, as named in the messages of :func:`load_json`.
CERTIFICATE_FILE = "a certificate (a JSON object written by `hai-analysis certify --out`)"
_LOOP_KEYS = {"A", "B", "K"}


def load_json(path: str | Path) -> dict:
    """Read a certificate's JSON object from ``path`` through the input layer (:mod:`hai_analysis._input`).

    Parameters
    ----------
    path : path

    Returns
    -------
    dict

    Raises
    ------
    CertificateError
        Naming the file and the fix: unreadable, too large, not JSON, nested too deep, a duplicate key, not a
        JSON object, or a loop file given in place of a certificate.
    """
    data = _input.load_json(path, expected=CERTIFICATE_FILE, error=CertificateError)
    if _LOOP_KEYS <= set(data) and "kind" not in data and "method" not in data:
        raise _input.input_error(path, "this is a loop file (keys A, B, K), not a certificate",
                                 "give the certificate first and the loop file second, as MODEL",
                                 error=CertificateError, expected=CERTIFICATE_FILE)
    return data


def check_keys(data: dict, required, version: str, optional=()) -> None:
    """``format_version`` must equal ``version``; every required key present, no key outside required + optional."""
    if not isinstance(data, dict):
        raise CertificateError("a certificate must be a JSON object")
    if data.get("format_version") != version:
        raise CertificateError(f"format_version {data.get('format_version')!r} is not supported (expected "
                               f"{version!r}); re-create the certificate with this version of hai_analysis")
    missing = [k for k in required if k not in data]
    if missing:
        raise CertificateError(f"certificate lacks required key(s) {missing}. Fix: give a complete certificate "
                               "file as written by `hai-analysis certify --out` (and the right kind for the model)")
    unknown = set(data) - set(required) - set(optional)
    if unknown:
        raise CertificateError(f"unknown key(s) {sorted(unknown)} in certificate. Fix: remove them; a certificate "
                               "file is written by `hai-analysis certify --out` and not edited by hand")
