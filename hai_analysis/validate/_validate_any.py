"""Validate a certificate of any kind: dispatch on the kind, rebuild the model from the record."""

from __future__ import annotations

from .._errors import ParameterError

__all__ = ["validate_any"]


def validate_any(cert, linear_loop=None, *, runs: int = 1000, seed: int = 0, horizon: float | None = None):
    """:func:`validate_certificate` (two samplers) or :func:`validate_linear_certificate` (one sampler).

    Parameters
    ----------
    cert : SmallGainCertificate or Certificate
    linear_loop : LinearLoop, optional
        For a certificate of a loop given as matrices.  A one-sampler
        certificate of a built-in :class:`ClosedLoop` is validated on the
        linear loop extracted from the rebuilt model.
    runs, seed, horizon :
        As in :func:`validate_certificate` (``horizon`` applies to two samplers only).

    Returns
    -------
    ValidationReport
    """
    from ._cert_validation import VALIDATION_HORIZON, validate_certificate
    from ._linear_validation import validate_linear_certificate

    if getattr(cert, "kind", "") == "two-block-small-gain":
        return validate_certificate(cert, runs=runs, seed=seed, horizon=horizon or VALIDATION_HORIZON)
    if linear_loop is None:
        if not cert.model:
            raise ParameterError("a certificate of a loop file needs the loop file to be validated")
        from ..certify import BlockContext, CertifySettings
        from ..certify._dense import dense_blocks
        from ..certify._linear_extract import linear_loop_of
        from ..certify._pipeline import equilibrium_of
        from ..library import rebuild
        from ..loop import offset_coordinates

        _spec, loop, problem = rebuild(cert.model)
        p = loop.param_values(problem.params)
        op = equilibrium_of(loop, problem, p)
        data = dense_blocks(BlockContext(loop, offset_coordinates(loop, op), p, problem.region_radius,
                                         CertifySettings()))
        linear_loop = linear_loop_of(loop, op, p, data.plant)
    return validate_linear_certificate(cert, linear_loop, runs=runs, seed=seed)
