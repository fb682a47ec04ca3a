"""Validate a certificate of any kind: dispatch on the kind, rebuild the model from the record."""

from __future__ import annotations

from .._errors import ParameterError

__all__ = ["validate_any", "validation_parts"]


def validation_parts(cert, resume_dir, *, runs: int, seed: int = 0, horizon: float | None = None, linear_loop=None,
                     model_file=None):
    """The part files of a validation in ``resume_dir`` (see :func:`validate_any`): resume from them.

    Parameters
    ----------
    cert : SmallGainCertificate or Certificate
    resume_dir : path
        The output folder; the parts live in ``resume_dir / "parts-<digest>"``, the digest a hash of
        the certificate, the options and the model they are validated on.
    runs, seed, horizon, linear_loop, model_file :
        As given to :func:`validate_any`.

    Returns
    -------
    ArcParts
    """
    import hashlib
    from pathlib import Path

    from ._arc_parts import ArcParts, parts_folder, validation_digest
    from ._cert_validation import VALIDATION_HORIZON

    kind = cert.kind
    horizon = (float(horizon or VALIDATION_HORIZON) if kind == "two-block-small-gain"
               else float(horizon) if kind == "two-timer" and horizon else None)     # two-timer: None = its default
    options = {"runs": int(runs), "seed": int(seed), "horizon": horizon,
               "loop": linear_loop.fingerprint() if linear_loop is not None else None,
               "model_file": hashlib.sha256(Path(model_file).read_bytes()).hexdigest() if model_file else None}
    digest = validation_digest(cert, **options)
    return ArcParts(parts_folder(resume_dir, digest), digest)


def validate_any(cert, linear_loop=None, *, runs: int = 1000, seed: int = 0, horizon: float | None = None,
                 model_file=None, progress=None, parts=None, announce=None):
    """:func:`validate_certificate` (two samplers) or :func:`validate_linear_certificate` (one sampler).

    Parameters
    ----------
    cert : SmallGainCertificate, TwoTimerCertificate or Certificate
    model_file : path, optional
        The model file of a certificate of a model file (default: the path in its record).
    linear_loop : LinearLoop, optional
        For a certificate of a loop given as matrices.  A one-sampler
        certificate of a built-in :class:`ClosedLoop` is validated on the
        linear loop extracted from the rebuilt model.
    runs, seed, horizon :
        As in :func:`validate_certificate` (``horizon`` applies to two samplers only; ``None``: the
        kind's default, 8 s for small gain, ``max(8 s, 5 tau*)`` for two timers).
    progress : callable, optional
        Told one step per arc (see :func:`validate_certificate`).  Default: silent.
    parts : ArcParts, optional
        Finished batches of arcs are kept there and found again, so an interrupted
        validation resumes (:func:`validation_parts`).  Default: nothing is kept.
    announce : callable, optional
        Called with the cost estimate of the arcs still to simulate, before the first one.

    Returns
    -------
    ValidationReport
    """
    from ._cert_validation import VALIDATION_HORIZON, validate_certificate
    from ._linear_validation import validate_linear_certificate

    loop = problem = None
    if model_file is not None:
        from ..library import rebuild

        _spec, loop, problem = rebuild(cert.model, mode=cert.mode, model_file=model_file)
    if cert.kind == "two-timer":
        from ._tt_validation import validate_two_timer

        return validate_two_timer(cert, loop, problem, runs=runs, seed=seed, horizon=horizon, progress=progress,
                                  parts=parts, announce=announce)
    if cert.kind == "two-block-small-gain":
        return validate_certificate(cert, loop, problem, runs=runs, seed=seed, horizon=horizon or VALIDATION_HORIZON,
                                    progress=progress, parts=parts, announce=announce)
    if linear_loop is None:
        if not cert.model:
            raise ParameterError("a certificate of a loop file needs the loop file to be validated")
        from ..certify import linear_loop_from
        from ..library import rebuild

        if loop is None:
            _spec, loop, problem = rebuild(cert.model)
        linear_loop = linear_loop_from(loop, problem)
    return validate_linear_certificate(cert, linear_loop, runs=runs, seed=seed, progress=progress, parts=parts,
                                       announce=announce)
