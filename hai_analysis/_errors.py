"""Typed exceptions of hai_analysis.

Every exception subclasses a builtin so that callers who only know the
builtin still catch it, and every message says how to fix the problem.
"""

from __future__ import annotations

__all__ = [
    "HaiError",
    "ModelDefinitionError",
    "ModelDimensionError",
    "ParameterError",
    "SimulationError",
]


class HaiError(Exception):
    """Base class of every error raised on purpose by hai_analysis."""


class ModelDefinitionError(HaiError, ValueError):
    """A model (subsystem, interface, trigger, closed loop) is ill-defined."""


class ModelDimensionError(ModelDefinitionError):
    """Signal dimensions of connected blocks do not agree."""


class ParameterError(HaiError, ValueError):
    """A parameter name or value is not accepted."""


class SimulationError(HaiError, RuntimeError):
    """A simulation could not be carried out as asked (raised only when ``throw=True``)."""


# --- certificate engine (hai_analysis.certify) -------------------------------------------------

__all__ += ["CertificateError", "VerificationError"]


class CertificateError(HaiError, ValueError):
    """A certificate file or object is malformed (bad format version, missing key, bad value)."""


class VerificationError(HaiError, RuntimeError):
    """A certificate was asked to be verified strictly and a check failed."""
