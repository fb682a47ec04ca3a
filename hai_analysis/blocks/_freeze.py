"""Freezing symbolic expressions into named CasADi Functions.

Every block turns the expressions its author wrote into a named
``casadi.Function`` once, at construction; this module does that and
reports stray symbols (an expression using a signal the block does not
receive) as a :class:`~hai_analysis.ModelDefinitionError` naming them.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca

from .._errors import ModelDefinitionError, ModelDimensionError

__all__ = ["freeze", "as_column", "empty", "require_symbol"]


def empty() -> ca.SX:
    """A 0-by-1 SX, the input slot of a signal a block does not have."""
    return ca.SX(0, 1)


def as_column(expr, what: str) -> ca.SX:
    """Return ``expr`` as a dense SX column vector.

    Raises
    ------
    ModelDefinitionError
        If ``expr`` is not a CasADi SX expression or number (MX graphs are not
        accepted: the blocks are compiled as SX for speed and for interval
        analysis).
    """
    if isinstance(expr, ca.MX):
        raise ModelDefinitionError(f"{what} must be built from casadi.SX symbols, not MX")
    try:
        sx = ca.SX(expr)
    except Exception as exc:  # noqa: BLE001 - re-raised with a clear message
        raise ModelDefinitionError(f"{what} must be a CasADi SX expression or a number; got {type(expr).__name__}") from exc
    if sx.size2() != 1:
        if sx.size1() == 1:
            sx = sx.T
        else:
            raise ModelDefinitionError(f"{what} must be a vector; got shape {sx.shape}")
    return ca.densify(sx)


def require_symbol(sym, what: str) -> ca.SX:
    """Check that ``sym`` is a column of purely symbolic SX entries."""
    if not isinstance(sym, ca.SX):
        raise ModelDefinitionError(f"{what} must be a casadi.SX symbol created with SX.sym; got {type(sym).__name__}")
    if sym.size2() != 1:
        raise ModelDimensionError(f"{what} must be a column vector symbol; got shape {sym.shape}")
    if sym.numel() and not sym.is_valid_input():
        raise ModelDefinitionError(f"{what} must consist of symbols only (SX.sym), not expressions")
    return sym


def freeze(
    name: str,
    inputs: Sequence[ca.SX],
    input_names: Sequence[str],
    outputs: Sequence[ca.SX],
    output_names: Sequence[str],
) -> ca.Function:
    """Compile expressions into a named Function, refusing free symbols.

    Parameters
    ----------
    name : str
        Name of the Function (shown in error messages and generated code).
    inputs, input_names : sequences
        Symbolic inputs and their names.
    outputs, output_names : sequences
        Output expressions and their names.

    Returns
    -------
    casadi.Function

    Raises
    ------
    ModelDefinitionError
        If an output depends on a symbol that is not among the inputs.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> freeze("sq", [x], ["x"], [x**2], ["y"])(3.0)
    DM(9)
    """
    args = (name, list(inputs), list(outputs), list(input_names), list(output_names))
    try:
        return ca.Function(*args)           # one build when the expression is closed (the normal case)
    except RuntimeError as err:             # CasADi refuses free symbols; build again only to name them
        fun = ca.Function(*args, {"allow_free": True})
        if not fun.has_free():
            raise
        stray = ", ".join(str(s) for s in fun.free_sx())
        raise ModelDefinitionError(
            f"'{name}' uses symbols that are not among its inputs ({', '.join(input_names)}): {stray}. "
            "Write the expression with the block's own signal symbols, or declare the symbol as a parameter."
        ) from err
