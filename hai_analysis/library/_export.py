"""Built-in models as model files: ``hai-analysis models export NAME``.

Each built-in model has a model-file twin shipped with the package
(``hai_analysis/library/model_files/<name>.toml``, also linked from
``examples/models/``) that compiles to the *same* closed loop: the same
fingerprint, i.e. the same serialised CasADi functions (tests).  Exporting
writes that file, with parameter overrides written into the parameter
tables, and checks before returning that the text loads and compiles to the
built-in model with those parameter values (same fingerprint); otherwise it
raises.  Settings that change the graph (e.g. the number of agents) are not
exported: the twin is the default configuration.
"""

from __future__ import annotations

import re
from importlib import resources
from typing import Mapping

from .._errors import ModelDefinitionError, ParameterError

__all__ = ["exportable_models", "export_model", "model_file_text"]

_PACKAGE = "hai_analysis.library"
_FOLDER = "model_files"


def exportable_models() -> tuple[str, ...]:
    """Names of the built-in models that have a shipped model-file twin."""
    folder = resources.files(_PACKAGE) / _FOLDER
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def model_file_text(name: str) -> str:
    """The shipped model file of the built-in model ``name``, unchanged.

    Raises
    ------
    ParameterError
        If ``name`` has no shipped model file.
    """
    if name not in exportable_models():
        raise ParameterError(f"no model file is shipped for {name!r}; exportable models: "
                             f"{', '.join(exportable_models())}")
    return (resources.files(_PACKAGE) / _FOLDER / f"{name}.toml").read_text(encoding="utf-8")


def _set_value(text: str, name: str, value: float) -> str:
    """Replace the value of the scalar parameter ``name`` in a model file's text."""
    lines = text.splitlines(keepends=True)
    header = re.compile(r"^\s*\[parameters\." + re.escape(name) + r"\]\s*(#.*)?$")
    value_line = re.compile(r"^(\s*value\s*=\s*)([^#\n]*?)(\s*(#.*)?)$")
    short = re.compile(r"^(\s*" + re.escape(name) + r"\s*=\s*)([^#\n{\[]*?)(\s*(#.*)?)$")
    section = None
    for k, line in enumerate(lines):
        s = line.rstrip("\n")
        if s.lstrip().startswith("["):
            section = "own" if header.match(s) else ("params" if s.strip() == "[parameters]" else None)
            continue
        m = value_line.match(s) if section == "own" else (short.match(s) if section == "params" else None)
        if m:
            lines[k] = f"{m.group(1)}{float(value)!r}{m.group(3)}" + ("\n" if line.endswith("\n") else "")
            return "".join(lines)
    raise ParameterError(f"parameter {name!r} has no scalar value entry in the model file")


def export_model(name: str, params: Mapping[str, float] | None = None) -> str:
    """Text of a model file that compiles to the built-in model ``name`` with parameter overrides ``params``.

    Parameters
    ----------
    name : str
        A built-in model with a shipped model file (:func:`exportable_models`).
    params : mapping, optional
        Parameter overrides (names of the model's parameters), written into
        the parameter tables.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    ParameterError
        Unknown model or parameter, or a non-finite value.
    ModelDefinitionError
        If the text does not compile to the built-in model (a defect of the
        shipped file; never written).

    Examples
    --------
    >>> text = export_model("linear_hai", {"k_x": 5.0})
    >>> "value = 5.0" in text
    True
    """
    from ..modelfile import loads_model
    from ._models import MODELS

    text = model_file_text(name)
    spec = MODELS[name]
    loop = spec.build(spec.config_type())
    overrides = dict(params or {})
    for key, value in overrides.items():
        if key not in loop.params.names:
            raise ParameterError(f"{name} has no parameter {key!r}; parameters: {', '.join(loop.params.names)}")
        text = _set_value(text, key, float(value))
    built = loads_model(text, path=f"<export of {name}>").loop
    if built.fingerprint() != loop.fingerprint(overrides or None):
        raise ModelDefinitionError(f"the shipped model file of {name} does not compile to the built-in model "
                                   "(fingerprints differ); this is a defect of the package, please report it")
    return text
