"""What MODEL names on the command line (a built-in model, a model file, a linear loop file), shared by commands."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["not_a_loop_file_certificate", "is_file_model", "is_model_file", "linear", "rebuilt", "model_of",
           "verification"]


def not_a_loop_file_certificate(cert_path, cert, model) -> None:
    """Refuse a linear loop file given as MODEL for a certificate that is not of a loop (built-in, model file)."""
    if hasattr(cert, "loop"):
        return
    named = (cert.model or {}).get("name") if getattr(cert, "model", None) else None
    kind = cert.kind or "unknown kind"
    raise click.UsageError(f"{cert_path} is a certificate of the model {named!r} ({kind}), not of a linear loop "
                           f"file such as {model}. Fix: give {named!r} (or its model file) as MODEL, or leave "
                           "MODEL out (the model is rebuilt from the certificate)")


def is_file_model(model: str) -> bool:
    """A linear loop given as data (A, B, K); a model file (a TOML with a [model] table) is not one."""
    return Path(model).suffix.lower() in (".json", ".toml") and not is_model_file(model)


def is_model_file(model) -> bool:
    """A model file (a TOML with a [model] table) was given."""
    from ..library import is_model_file as _is_model_file

    return model is not None and _is_model_file(model)


def linear(model: str):
    """The linear loop of the loop file ``model`` (a usage error when it does not exist)."""
    from ..certify import LinearLoop

    if not Path(model).is_file():
        raise click.UsageError(f"model file {model!r} does not exist")
    return LinearLoop.from_file(model)


def rebuilt(cert, model_file):
    """``(loop, problem)`` of a certificate of a model file, from that file."""
    from ..library import rebuild

    _spec, loop, problem = rebuild(cert.model, mode=cert.mode, model_file=model_file)
    return loop, problem


def model_of(cert_path, cert, model):
    """What MODEL means for the certificate ``cert``: ``(linear loop or None, model file or None)``.

    Refuses a MODEL that is not the certificate's model: a loop file for a certificate of a model, a built-in
    name other than the recorded one, a model file for a certificate of a built-in model (a model file of the
    certificate's own kind is compared by its SHA-256 when the model is rebuilt).
    """
    if model is not None and is_file_model(model):
        lin = linear(model)
        not_a_loop_file_certificate(cert_path, cert, model)
        return lin, None
    record = cert.model or {}
    named = record.get("name") if cert.model else None
    if named is None:
        raise click.UsageError(f"{cert_path} is a certificate of a loop file: give the loop file as MODEL")
    if is_model_file(model):
        if record.get("source") != "file":
            raise click.UsageError(f"{cert_path} is a certificate of the built-in model {named!r}, not of the model "
                                   f"file {model}. Fix: give {named!r} as MODEL, or leave MODEL out")
        return None, model
    if model is not None and model != named:
        raise click.UsageError(f"{cert_path} is a certificate of {named!r}, not of {model!r}")
    return None, None


def verification(cert_path, cert, model, seed: int = 0):
    """The :class:`~hai_analysis.certify.VerificationReport` of ``cert`` against MODEL (:func:`model_of`)."""
    from ..certify import verify
    from ..library import verify_builtin

    lin, model_file = model_of(cert_path, cert, model)
    if lin is not None:
        return verify(cert, lin)
    return verify_builtin(cert, seed=seed, model_file=model_file)
