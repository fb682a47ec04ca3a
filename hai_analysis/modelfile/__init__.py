"""Models as data: a declarative TOML model format with a whitelist expression parser.

A model file describes a whole closed loop (the five blocks, the interface
protocols, the two trigger rules, ``kappa``, missions, certification hints);
:func:`load_model` turns it into a :class:`~hai_analysis.loop.ClosedLoop`
without executing anything from the file: expressions are parsed by a lark
grammar straight into CasADi SX graphs.  Format and grammar:
``docs/model_files.md``.
"""

from ._errors import ExpressionSyntaxError, ModelFileDimensionError, ModelFileError, ModelFileParameterError, Where
from ._expression import build_expression
from ._functions import FUNCTIONS
from ._grammar import GRAMMAR
from ._load import Mission, ModelFile, load_model, loads_model
from ._parse import parse_expression
from ._report import check_model

__all__ = ["ExpressionSyntaxError", "FUNCTIONS", "GRAMMAR", "Mission", "ModelFile", "ModelFileDimensionError",
           "ModelFileError", "ModelFileParameterError", "Where", "build_expression", "check_model", "load_model",
           "loads_model", "parse_expression"]
