"""What every model configuration shares: checked field replacement."""

from __future__ import annotations

from dataclasses import replace

from .._errors import ParameterError

__all__ = ["replace_checked"]


def replace_checked(config, overrides: dict):
    """A copy of the frozen dataclass ``config`` with fields replaced; an unknown name raises :class:`ParameterError`."""
    fields = config.__dataclass_fields__
    unknown = set(overrides) - set(fields)
    if unknown:
        raise ParameterError(f"unknown setting(s) {sorted(unknown)}; known: {', '.join(fields)}")
    return replace(config, **overrides)
