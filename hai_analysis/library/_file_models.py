"""Model files as registry entries: a model written as data goes wherever a built-in model goes.

:func:`file_model` loads a model file (:func:`hai_analysis.modelfile.load_model`: parsed, never
executed) and wraps it in a :class:`BuiltinModel` whose ``build`` returns the file's loop, whose
missions are the file's and whose certification problem uses the file's hints (guess of the operating
point, region radius).  Certificates of such a model record the file's SHA-256; ``rebuild`` accepts
the record only with the same file.  A file that compiles to exactly a registered model (same name and
fingerprint, e.g. ``examples/models/search_and_rescue.toml``) is that model: its certification hooks
(manifold, symmetry reduction) apply, and the certificate records the built-in model.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from .._errors import ParameterError
from ._builtin_model import BuiltinModel

__all__ = ["file_model", "is_model_file", "FileSettings"]


@dataclass(frozen=True)
class FileSettings:
    """A model file has no structural settings: everything is in the file (parameters go through ``--set``)."""

    def with_overrides(self, **overrides) -> "FileSettings":
        """Refuse any setting (a model file is changed by editing it)."""
        if overrides:
            raise ParameterError(f"a model file has no settings ({', '.join(sorted(overrides))}); edit the file, or "
                                 "override parameters with --set NAME=VALUE")
        return self


def is_model_file(path: str | Path) -> bool:
    """Whether ``path`` is a TOML file with a ``[model]`` table (a linear loop file has ``A``, ``B``, ``K``)."""
    p = Path(path)
    if p.suffix.lower() != ".toml" or not p.is_file():
        return False
    try:
        head = p.read_text(encoding="utf-8", errors="replace")[:200_000]
    except OSError:
        return False
    return any(line.strip() == "[model]" for line in head.splitlines())


def _registered_twin(loop) -> BuiltinModel | None:
    """The registered model with a certification hook whose default build has ``loop``'s fingerprint."""
    from ._models import MODELS

    fp = loop.fingerprint()
    for spec in MODELS.values():
        if spec.certification is not None and spec.name == loop.name:
            if spec.build(spec.config_type()).fingerprint() == fp:
                return spec
    return None


def file_model(path: str | Path) -> BuiltinModel:
    """A :class:`BuiltinModel` for the model file at ``path`` (loaded once).

    Raises
    ------
    ModelFileError
        If the file does not load (file, key path, line and column named).
    """
    from ..modelfile import load_model

    mf = load_model(path)
    digest = hashlib.sha256(mf.source.encode()).hexdigest()
    hints = dict(mf.hints or {})

    def certification(config, params, options, *, mode="design", taus=None, region_radius=None):
        from .._errors import ModelDefinitionError
        from ..certify import CertificationProblem
        from ..loop import find_operating_point

        loop = mf.loop
        twin = _registered_twin(loop)
        if twin is not None:        # the same compiled model as a built-in one: its hooks are this model's too
            return twin.certification(twin.config_type(), params, {}, mode=mode, taus=taus,
                                      region_radius=region_radius)
        p = loop.param_values(params)
        radius = region_radius if region_radius is not None else float(hints.get("region_radius", 0.1))
        record = {"name": loop.name, "source": "file", "path": str(Path(path)), "sha256": digest,
                  "settings": {}, "options": {**dict(options), "region_radius": radius},
                  "parameters": dict(zip(loop.params.names, map(float, p)))}
        label = hints.get("label") or "equilibrium found by Newton's method from the file's guess"
        try:        # found here, so that an error names the file and the key
            op = find_operating_point(loop, mf.guess(p), params=p, label=label)
        except ModelDefinitionError as exc:
            raise ModelDefinitionError(f"{path}: [certification] guess: {exc}") from None
        return loop, CertificationProblem(operating_point=op, guess=mf.guess(p), region_radius=radius, mode=mode,
                                          taus=taus, params=dict(zip(loop.params.names, p)), model=record,
                                          label=label)

    return BuiltinModel(mf.loop.name, mf.description or f"model file {path}", FileSettings, lambda cfg: mf.loop,
                        lambda loop, mission, params: mf.initial_state(mission, params), tuple(mf.missions),
                        certification=certification, certify_options=("region_radius",),
                        certifiable="general pipeline defaults: equilibrium from the file's guess, dense blocks")
