"""Errors of model files: every one names the file, the key path and, inside an expression, line and column.

All are :class:`~hai_analysis.ModelDefinitionError` (a ``ValueError``), so a
caller that knows only the package's errors catches them; a dimension
mismatch is also a :class:`~hai_analysis.ModelDimensionError` and a bad
parameter value also a :class:`~hai_analysis.ParameterError`.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._errors import ModelDefinitionError, ModelDimensionError, ParameterError

__all__ = ["Where", "ModelFileError", "ExpressionSyntaxError", "ModelFileDimensionError",
           "ModelFileParameterError"]


@dataclass(frozen=True)
class Where:
    """Where a piece of text comes from.

    Attributes
    ----------
    file : str, optional
        File name (``"<string>"`` for text).
    key : str, optional
        Key path in the file, e.g. ``blocks.dynamics.f_a``.
    text : str, optional
        The expression text (for the caret display).
    file_line, file_column : int, optional
        Where the key's value (for an expression: its first character) is in the file (1-based),
        when it could be located.  Expression line ``k`` is file line ``file_line + k - 1``.
    """

    file: str | None = None
    key: str | None = None
    text: str | None = None
    file_line: int | None = None
    file_column: int | None = None


class ModelFileError(ModelDefinitionError):
    """A model file or expression is not accepted.

    Attributes
    ----------
    where : Where
        File, key path and expression text.
    line, column : int or None
        1-based position inside the expression.
    problem, expected, fix : str
        What is wrong, what was expected there, and how to fix it.
    """

    def __init__(self, problem: str, where: Where | None = None, pos: tuple[int, int] | None = None, *,
                 expected: str = "", fix: str = "") -> None:
        self.where = where or Where()
        self.line, self.column = pos if pos is not None else (None, None)
        self.problem, self.expected, self.fix = problem, expected, fix
        super().__init__(self._format())

    @property
    def file(self) -> str | None:
        """File name."""
        return self.where.file

    @property
    def key(self) -> str | None:
        """Key path in the file."""
        return self.where.key

    def _position(self) -> str:
        """``file:line:column`` of the error in the file, as far as it is known."""
        w = self.where
        line, col = w.file_line, w.file_column
        if line is not None and self.line is not None and w.text is not None:
            line = line + self.line - 1
            col = (col + self.column - 1 if col is not None else None) if self.line == 1 else self.column
        head = w.file or "<expression>"
        if line is not None:
            head += f":{line}" + (f":{col}" if col is not None else "")
        return head

    def _format(self) -> str:
        w = self.where
        parts = [self._position() + ":"]
        if w.key:
            parts.append(f" {w.key}:")
        parts.append(f" {self.problem}")
        if self.line is not None:
            parts.append(f" (expression line {self.line}, column {self.column})")
        msg = "".join(parts)
        if self.line is not None and w.text is not None:
            lines = w.text.split("\n")
            if 1 <= self.line <= len(lines):
                src = lines[self.line - 1]
                msg += "\n    " + src + "\n    " + " " * max(self.column - 1, 0) + "^"
        if self.expected:
            msg += f"\n  Expected: {self.expected}"
        if self.fix:
            msg += f"\n  Fix: {self.fix}"
        return msg


class ExpressionSyntaxError(ModelFileError):
    """An expression does not follow the grammar of ``docs/model_files.md``."""


class ModelFileDimensionError(ModelFileError, ModelDimensionError):
    """Dimensions in a model file do not agree (both sides are reported)."""


class ModelFileParameterError(ModelFileError, ParameterError):
    """A parameter or size of a model file has a value that is not accepted."""
