"""Built-in models by name, with ``key=value`` overrides from the command line.

A model on the command line is data: the name of a built-in model and
overrides.  An override key is either a *parameter* of the compiled model
(changed per run, e.g. ``k_p=40``, ``tau_c=0.5``) or a *setting* of its
configuration (changes the graph, e.g. ``reference_reading=typeset``,
``n_agents=20``).  Nothing is imported or evaluated from user text.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from .._errors import ParameterError
from .._input import MAX_TAU, strict_number
from ._builtin_model import BuiltinModel
from ._file_models import file_model, is_model_file
from ._models import MODELS

__all__ = ["BuiltinModel", "MODELS", "resolve_model", "parse_overrides"]


def parse_overrides(items) -> dict[str, str]:
    """Parse ``["k=v", ...]`` into a dict of strings.

    Raises
    ------
    ParameterError
        On an item without ``=`` or an empty key, or a key given twice.
    """
    out: dict[str, str] = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ParameterError(f"override {item!r} must look like NAME=VALUE, e.g. k_p=40")
        if key in out:
            raise ParameterError(f"override {key!r} given twice ({out[key]!r} and {value!r}); give it once")
        out[key] = value
    return out


#: What a number on the command line must look like (``_input.strict_number``).
NUMBER_NEEDED = "a number (finite, in decimal notation, e.g. 0.5 or 2e-3)"


def _typed(field: dataclasses.Field, key: str, text: str):
    kind = field.type if isinstance(field.type, type) else str(field.type)
    if kind in (int, "int", float, "float"):
        integer = kind in (int, "int")
        value = strict_number(text, integer=integer)
        if value is None:
            need = "an integer (digits only, e.g. 20)" if integer else NUMBER_NEEDED
            raise ParameterError(f"setting {key!r} needs {need}; got {text!r}")
        return value
    if "tuple" in str(kind):
        raise ParameterError(f"setting {key!r} cannot be given on the command line")
    return text


def resolve_model(name: str, overrides: Mapping[str, str] | None = None):
    """Build a built-in model with overrides.

    Parameters
    ----------
    name : str
        Name of a built-in model (see :data:`MODELS`) or the path of a model file
        (:func:`hai_analysis.modelfile.load_model`; parsed, never executed).
    overrides : mapping of str to str
        ``{key: value}`` from ``--set key=value``.

    Returns
    -------
    tuple
        ``(BuiltinModel, config, ClosedLoop, parameter overrides as floats)``.

    Raises
    ------
    ParameterError
        Unknown model name or key, a value of the wrong type, a non-finite
        parameter, a setting out of its model's range, or a tau parameter
        (by :attr:`loop.samplers.tau_names <hai_analysis.loop.ClosedLoop.samplers>`)
        outside ``(0, MAX_TAU]`` (:data:`hai_analysis._input.MAX_TAU`).
    """
    if name in MODELS:
        model = MODELS[name]
    elif is_model_file(name):
        model = file_model(name)
    else:
        raise ParameterError(f"unknown model {name!r}; built-in models: {', '.join(MODELS)}, or the path of a "
                             "model file (TOML with a [model] table, docs/model_files.md)")
    overrides = dict(overrides or {})
    fields = {f.name: f for f in dataclasses.fields(model.config_type)}
    # parameter names are known only after building; build the default first
    default_loop = model.build(model.config_type())
    settings, params = {}, {}
    for key, text in overrides.items():
        if key in default_loop.params:
            value = strict_number(text)
            if value is None:
                raise ParameterError(f"parameter {key!r} needs {NUMBER_NEEDED}; got {text!r}")
            params[key] = value
        elif key in fields and key not in model.data_settings:
            settings[key] = _typed(fields[key], key, text)
        else:
            raise ParameterError(
                f"{key!r} is neither a parameter nor a setting of {name}. Parameters: "
                f"{', '.join(default_loop.params.names)}. Settings: "
                f"{', '.join(model.settable_settings(default_loop))}")
    config = model.config_type().with_overrides(**settings) if settings else model.config_type()
    loop = model.build(config) if settings else default_loop
    loop.params.values(params)  # validates finiteness
    for tau in loop.samplers.tau_names:
        if tau in params and not 0 < params[tau] <= MAX_TAU:
            raise ParameterError(f"{tau} = {params[tau]:g} is out of range: a minimum inter-sample time must be in "
                                 f"(0, {MAX_TAU:g}] s. Fix: --set {tau}=<a value in that range>")
    return model, config, loop, params
