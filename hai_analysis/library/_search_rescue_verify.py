"""Verification of the example's certificates: the general verifier with the example's problem.

:func:`verify_search_and_rescue` rebuilds the model and its certification
problem from the certificate's record (:func:`._certify_builtin.rebuild`)
and runs :func:`hai_analysis.certify.verify_certificate`: fingerprint,
blocks recomputed by the example's hooks (symmetry reduction, proved
cohesion bound), eigenvalue and exact rational margins, small gain, ``rho``
sandwich, decay rate, attraction estimate and falsification on the
nonlinear model.
"""

from __future__ import annotations

from dataclasses import replace

from ..certify import Check, CertificateStatus, VerificationReport
from ._certify_builtin import verify_builtin

__all__ = ["verify_search_and_rescue", "broken_copy"]


def verify_search_and_rescue(cert, *, seed: int = 0) -> VerificationReport:
    """Recheck a certificate of the example without the SDP solver."""
    if cert.model.get("name") != "search_and_rescue":
        return VerificationReport((Check("model", False, f"certificate is for model {cert.model.get('name')!r}"),))
    return verify_builtin(cert, seed=seed)


def broken_copy(cert, path: str, factor: float = 1.5):
    """A copy with one number edited (for demonstrations and tests): ``blocks.<path>`` scaled by ``factor``."""
    blocks = {k: dict(v) if isinstance(v, dict) else v for k, v in cert.blocks.items()}
    block, key = path.split(".")
    blocks[block][key] = float(blocks[block][key]) * factor
    return replace(cert, blocks=blocks, status=CertificateStatus.CERTIFIED)
