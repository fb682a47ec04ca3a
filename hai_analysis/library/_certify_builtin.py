"""Certification problems of built-in models, and models rebuilt from a certificate's record.

:func:`builtin_problem` gives the loop and the
:class:`~hai_analysis.certify.CertificationProblem` of a registered model:
its ``certification`` hook when it has one, else the general pipeline's
defaults (an equilibrium found by Newton's method from the model's first
mission).  :func:`rebuild` does the same from the ``model`` record stored in
a certificate (data only: a registered name, settings, parameters and
options), so that ``verify`` and ``validate`` work on every built-in model
without branching on its name.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from .._errors import CertificateError, ParameterError
from ..certify import CertificationProblem
from ._registry import MODELS, BuiltinModel
from ._swarm_terms import LEGACY_ASSEMBLY

__all__ = ["builtin_problem", "rebuild", "model_record", "verify_builtin"]


def _tuples(v):
    if isinstance(v, list):
        return tuple(_tuples(x) for x in v)
    return v


def model_record(spec: BuiltinModel, config, loop, params, options: Mapping | None = None) -> dict:
    """The data that rebuilds a built-in model: name, settings, parameter values and certify options."""
    settings = {k: (list(map(list, v)) if isinstance(v, tuple) and v and isinstance(v[0], tuple)
                    else list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(config).items()}
    return {"name": spec.name, "source": "builtin", "settings": settings, "options": dict(options or {}),
            "parameters": dict(zip(loop.params.names, map(float, params)))}


def builtin_problem(spec: BuiltinModel, config, params: Mapping[str, float] | None = None,
                    options: Mapping | None = None, *, mode: str = "design", taus=None, region_radius=None):
    """``(loop, CertificationProblem)`` of a built-in model.

    Parameters
    ----------
    spec : BuiltinModel
    config : dataclass
        The model's configuration.
    params : mapping, optional
        Parameter overrides.
    options : mapping, optional
        Options of the model's certification hook (:attr:`BuiltinModel.certify_options`).
    mode : {"design", "check"}
    taus : mapping, optional
        ``{sampler name: tau}`` to certify exactly.
    region_radius : float, optional
        Region radius (default: the hook's or the pipeline's).
    """
    options = dict(options or {})
    unknown = set(options) - set(spec.certify_options)
    if unknown:
        raise ParameterError(f"{spec.name} has no certify option(s) {sorted(unknown)}; options: "
                             f"{', '.join(spec.certify_options) or 'none'}")
    kw = {} if region_radius is None else {"region_radius": float(region_radius)}
    if spec.certification is not None:
        return spec.certification(config, dict(params or {}), options, mode=mode, taus=taus, **kw)
    loop = spec.build(config)
    p = loop.param_values(params)
    guess = spec.initial_state(loop, spec.missions[0], p)
    record = model_record(spec, config, loop, p, {**options, **kw})     # the radius is part of what is certified
    problem = CertificationProblem(guess=guess, mode=mode, taus=taus, params=dict(zip(loop.params.names, p)),
                                   model=record, **kw)
    return loop, problem


def rebuild(record: Mapping, *, mode: str = "design", region_radius=None, model_file=None):
    """``(spec, loop, problem)`` from a certificate's model record.

    Parameters
    ----------
    record : mapping
        The certificate's ``model`` record.
    mode : {"design", "check"}
    region_radius : float, optional
        Override of the stored radius.
    model_file : path, optional
        The model file, for a certificate of a model file (default: the path stored in the record).

    Raises
    ------
    CertificateError
        If the record names no built-in model or its settings do not build one, or a model file is
        missing or differs from the one certified (SHA-256).
    """
    name = record.get("name") if isinstance(record, Mapping) else None
    if isinstance(record, Mapping) and record.get("source") == "file":
        return _rebuild_file(record, mode, region_radius, model_file)
    if record.get("source") != "builtin" or name not in MODELS:
        raise CertificateError(f"the certificate is for model {name!r}, which is not a built-in model "
                               f"({', '.join(MODELS)}); verify it from Python with the loop it was made for")
    spec = MODELS[name]
    try:
        settings = {k: _tuples(v) for k, v in dict(record.get("settings", {})).items()}
        if "assembly" in getattr(spec.config_type, "__dataclass_fields__", {}):
            settings.setdefault("assembly", LEGACY_ASSEMBLY)   # a record from before the setting
        config = spec.config_type(**settings)
        options = dict(record.get("options") or {})
        for key, value in spec.legacy_options.items():
            options.setdefault(key, value)            # a record from before the option
        stored_radius = options.get("region_radius") if "region_radius" in spec.certify_options \
            else options.pop("region_radius", None)
        loop, problem = builtin_problem(spec, config, record.get("parameters"), options, mode=mode,
                                        region_radius=region_radius if region_radius is not None else stored_radius)
    except (TypeError, ValueError, ParameterError) as exc:
        raise CertificateError(f"the certificate's model record does not rebuild {name}: {exc}") from None
    return spec, loop, problem


def verify_builtin(cert, *, seed: int = 0, model_file=None):
    """:func:`~hai_analysis.certify.verify_certificate` of a certificate of a built-in model, rebuilt from its record.

    A record that does not rebuild a model is a rejection with its reason, not an exception.
    """
    from ..certify import Check, VerificationReport, verify_certificate

    record = getattr(cert, "model", None) or {}
    try:
        _spec, loop, problem = rebuild(record, mode=cert.mode, model_file=model_file)
    except CertificateError as exc:
        return VerificationReport((Check("rebuild model", False, str(exc)),))
    return verify_certificate(cert, loop, problem, seed=seed)


def _rebuild_file(record, mode, region_radius, model_file):
    from pathlib import Path

    from ._file_models import file_model

    path = Path(model_file or record.get("path", ""))
    if not path.is_file():
        raise CertificateError(f"the certificate is for the model file {record.get('path')!r}, which is not there; "
                               "give the model file")
    spec = file_model(path)
    import hashlib

    digest = hashlib.sha256(path.read_text(encoding="utf-8").encode()).hexdigest()
    if digest != record.get("sha256"):
        raise CertificateError(f"{path} is not the model file the certificate was made for (SHA-256 differs); "
                               "certify the edited file again")
    options = dict(record.get("options") or {})
    radius = region_radius if region_radius is not None else options.get("region_radius")
    loop, problem = builtin_problem(spec, spec.config_type(), record.get("parameters"), options, mode=mode,
                                    region_radius=radius)
    return spec, loop, problem
