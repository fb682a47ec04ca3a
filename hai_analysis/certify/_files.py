"""One reader for every certificate file: :func:`load_certificate` dispatches on the stored kind."""

from __future__ import annotations

from pathlib import Path

from .._errors import CertificateError
from ._certificate import Certificate
from ._json_file import load_json
from ._sg_certificate import SG_KIND, SmallGainCertificate
from ._tt_certificate import TT_KIND, TwoTimerCertificate

__all__ = ["load_certificate", "CERTIFICATE_KINDS"]

#: Kinds of certificate files: the two-block small-gain certificate, the two-timer certificate and the
#: linear-loop methods.
CERTIFICATE_KINDS = (SG_KIND, TT_KIND, "linear-closed-form", "linear-tight", "linear-lifted")


def load_certificate(path: str | Path):
    """Read and validate any certificate file.

    Returns
    -------
    SmallGainCertificate, TwoTimerCertificate or Certificate

    Raises
    ------
    CertificateError
        Naming the file and the problem (unreadable, wrong kind, wrong format version, missing keys, ...).
    """
    data = load_json(path)
    try:
        if data.get("kind") == SG_KIND:
            return SmallGainCertificate.from_dict(data)
        if data.get("kind") == TT_KIND:
            return TwoTimerCertificate.from_dict(data)
        if "kind" in data:
            raise CertificateError(f"unknown certificate kind {data['kind']!r}; kinds: {', '.join(CERTIFICATE_KINDS)}")
        if "method" in data:
            return Certificate.from_dict(data)
        raise CertificateError(f"not a certificate: neither 'kind' nor 'method' is given (kinds: "
                               f"{', '.join(CERTIFICATE_KINDS)})")
    except CertificateError as exc:
        raise CertificateError(f"{path}: {exc}") from None
