"""The JSON schemas of the certificate kinds, checked on every load (``hai_analysis/schemas/*.schema.json``)."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from .._errors import CertificateError

__all__ = ["SCHEMA_DIR", "schema_path", "check_schema"]

#: Folder of the shipped schemas (package data).
SCHEMA_DIR = Path(__file__).resolve().parent.parent / "schemas"
#: How many schema violations a message lists before "and N more".
MAX_LISTED = 3


def schema_path(name: str) -> Path:
    """Path of the shipped schema file ``name`` (e.g. ``"two-timer.schema.json"``)."""
    return SCHEMA_DIR / name


@lru_cache(maxsize=None)
def _validator(name: str):
    from jsonschema import Draft202012Validator

    schema = json.loads(schema_path(name).read_text())
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def _where(error) -> str:
    return "/" + "/".join(str(p) for p in error.absolute_path)


def check_schema(data: dict, name: str) -> None:
    """Refuse ``data`` unless it matches the shipped schema ``name``.

    Raises
    ------
    CertificateError
        ``does not match its schema (NAME): at /blocks/plant/tau: 'x' is not of type 'number'; ...`` (the first
        few violations, deepest first), with the fix.
    """
    errors = sorted(_validator(name).iter_errors(data), key=lambda e: (-len(e.absolute_path), _where(e)))
    if not errors:
        return
    listed = "; ".join(f"at {_where(e)}: {e.message[:160]}" for e in errors[:MAX_LISTED])
    more = f"; and {len(errors) - MAX_LISTED} more" if len(errors) > MAX_LISTED else ""
    raise CertificateError(f"does not match its schema ({name}): {listed}{more}. Fix: re-create the certificate "
                           "with `hai-analysis certify --out`; certificate files are not edited by hand")
