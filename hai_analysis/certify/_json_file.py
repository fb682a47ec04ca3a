"""Reading and writing certificate files: atomic JSON out, validated JSON in."""

from __future__ import annotations

import json
from pathlib import Path

from .._atomic import atomic_write
from .._errors import CertificateError

__all__ = ["save_json", "load_json", "check_keys"]


def save_json(data: dict, path: str | Path) -> Path:
    """Write ``data`` as JSON atomically (temp file + ``os.replace``), creating the folder; NaN is refused."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(text), binary=False)


def load_json(path: str | Path) -> dict:
    """Read a JSON object from ``path``; any failure is a :class:`CertificateError` naming the file."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CertificateError(f"{path}: cannot read a JSON certificate ({exc})") from None
    if not isinstance(data, dict):
        raise CertificateError(f"{path}: a certificate must be a JSON object")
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
        raise CertificateError(f"certificate lacks required key(s) {missing}")
    unknown = set(data) - set(required) - set(optional)
    if unknown:
        raise CertificateError(f"unknown key(s) {sorted(unknown)} in certificate")
