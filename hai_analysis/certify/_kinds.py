"""The registry of certificate kinds: one place that knows every kind of certificate file.

Each :class:`CertificateKind` names its file format (kind, format version, JSON schema) and the class that
reads it.  :func:`load_certificate`, the CLI's kind list and :func:`kind_of_file` read this registry; a new
kind of certificate (e.g. the population certificates of a later method) registers itself once with
:func:`register_kind`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .._errors import CertificateError
from .linear._certificate import FORMAT_VERSION, LINEAR_SCHEMA, Certificate
from ._json_file import load_json
from ._sg_certificate import SG_FORMAT_VERSION, SG_KIND, SG_SCHEMA, SmallGainCertificate
from ._tt_certificate import TT_FORMAT_VERSION, TT_KIND, TT_SCHEMA, TwoTimerCertificate

__all__ = ["CertificateKind", "KINDS", "CERTIFICATE_KINDS", "register_kind", "kind_of_file", "read_certificate", "load_certificate"]


@dataclass(frozen=True)
class CertificateKind:
    """One kind of certificate file.

    Attributes
    ----------
    name : str
        The value of the file's ``kind`` key.
    format_version : str
        The only ``format_version`` this toolkit reads for the kind.
    schema : str
        File name of its JSON schema in ``hai_analysis/schemas``.
    cls : type
        The certificate class; ``cls.from_dict`` builds it from checked data.
    description : str
        One line for listings.
    """

    name: str
    format_version: str
    schema: str
    cls: type
    description: str

    def read(self, data: dict):
        """Build the certificate: ``cls.from_dict`` checks the format version, the keys and the kind's schema.

        Raises
        ------
        CertificateError
            Naming the failed check (format version, missing key, schema path, ...).
        """
        return self.cls.from_dict(data)


#: Every registered kind by name, in listing order.
KINDS: dict[str, CertificateKind] = {}


def register_kind(kind: CertificateKind) -> CertificateKind:
    """Add ``kind`` to :data:`KINDS` (a name may be registered once)."""
    if kind.name in KINDS:
        raise ValueError(f"certificate kind {kind.name!r} is already registered")
    KINDS[kind.name] = kind
    return kind


register_kind(CertificateKind(SG_KIND, SG_FORMAT_VERSION, SG_SCHEMA, SmallGainCertificate,
                              "two samplers, one Lyapunov function per block and the small-gain theorem"))
register_kind(CertificateKind(TT_KIND, TT_FORMAT_VERSION, TT_SCHEMA, TwoTimerCertificate,
                              "two samplers, one Lyapunov function of both timers"))
for _method, _text in (("closed-form", "one sampler, the closed-form bound through the H-infinity gain"),
                       ("tight", "one sampler, a piecewise-linear P(eta) on the timer"),
                       ("lifted", "one sampler, the lifted (sampled-data) bound")):
    register_kind(CertificateKind(f"linear-{_method}", FORMAT_VERSION, LINEAR_SCHEMA, Certificate, _text))


#: Names of the kinds registered here (a kind registered later is in :data:`KINDS`, not in this tuple).
CERTIFICATE_KINDS = tuple(KINDS)


def kind_of_file(data: dict) -> CertificateKind:
    """The registered kind of certificate data: its ``kind`` key, or for linear files written before the key
    existed, ``linear-<method>``.

    Raises
    ------
    CertificateError
        For an unknown kind (listing the kinds) or data that names none.
    """
    names = ", ".join(KINDS)
    if not isinstance(data, dict):
        raise CertificateError("a certificate must be a JSON object")
    if "kind" in data:
        kind = data["kind"]
        if not isinstance(kind, str) or kind not in KINDS:
            raise CertificateError(f"unknown certificate kind {kind!r:.60}; kinds: {names}")
        return KINDS[kind]
    if "method" in data:
        name = f"linear-{data['method']}" if isinstance(data["method"], str) else None
        if name not in KINDS or KINDS[name].cls is not Certificate:
            raise CertificateError(f"unknown linear method {data['method']!r:.60}; kinds: {names}")
        return KINDS[name]
    raise CertificateError(f"not a certificate: neither 'kind' nor 'method' is given (kinds: {names})")


def read_certificate(data: dict):
    """Build the certificate of the registered kind of ``data`` (schema and format checked)."""
    return kind_of_file(data).read(data)


def load_certificate(path: str | Path):
    """Read and validate any certificate file: its kind from the registry, its schema, then its class.

    Returns
    -------
    SmallGainCertificate, TwoTimerCertificate or Certificate

    Raises
    ------
    CertificateError
        Naming the file and the problem (unreadable, unknown kind, wrong format version, schema violation,
        missing keys, a kind that disagrees with its content, ...).
    """
    data = load_json(path)
    try:
        return read_certificate(data)
    except CertificateError as exc:
        raise CertificateError(f"{path}: {exc}") from None
