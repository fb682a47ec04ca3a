"""Part files of a validation: finished batches of arcs, kept so that an interrupted validation resumes.

A validation simulates its arcs in order; every :data:`ARC_BATCH` arcs the batch is written
as ``<parts_dir>/arcs-<first>.json`` (atomically: whole or absent).  A rerun with the same
certificate and options loads the batches it finds and simulates the rest.  The arcs of a
seeded validation are a fixed sequence (arc ``k`` uses the generator after the draws of
arcs ``0 .. k-1``), so a loaded batch only replays its arcs' draws, which costs nothing,
and the report equals the uninterrupted one.  JSON keeps every float exactly (``repr``
round trip; ``inf`` and ``nan`` as ``Infinity`` and ``NaN``); it is data, never evaluated.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import fields
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ._outdir import PARTS_PREFIX, PartFileWarning, remove_stale_temporaries
from ._validation_report import ArcResult

__all__ = ["ARC_BATCH", "ArcParts", "PartFileWarning", "validation_digest"]

#: Arcs per part file.
ARC_BATCH = 10
_ARRAYS = ("t", "U", "sample_t")


def validation_digest(cert, **options) -> str:
    """Hash of a certificate and the validation options: part files are kept under it.

    Parameters
    ----------
    cert : SmallGainCertificate or Certificate
        The certificate (its :meth:`to_dict` is hashed).
    **options
        Everything else the arcs depend on (runs, seed, horizon, patterns, the loop's fingerprint, ...).

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    from .. import __version__

    blob = json.dumps({"certificate": cert.to_dict(), "options": options, "version": __version__},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__}")


def _to_json(arc: ArcResult) -> dict:
    return {f.name: getattr(arc, f.name) for f in fields(arc)}


def _from_json(data: dict) -> ArcResult:
    for name in _ARRAYS:
        data[name] = np.asarray(data[name], dtype=float)
    return ArcResult(**data)


class ArcParts:
    """The part files of one validation in ``folder`` (``None``: keep nothing).

    Parameters
    ----------
    folder : path or None
        ``out / (PARTS_PREFIX + digest)``; created at the first batch written.
    digest : str
        Recorded in every part and checked on load.
    """

    def __init__(self, folder, digest: str = "") -> None:
        self.folder = None if folder is None else Path(folder)
        self.digest = digest
        self.discarded: list[str] = []
        self.loaded = 0
        if self.folder is not None:
            remove_stale_temporaries(self.folder)

    def _path(self, first: int) -> Path:
        return self.folder / f"arcs-{first:07d}.json"

    def load(self, first: int, count: int, patterns: list[str] | None = None) -> list[ArcResult] | None:
        """The batch of ``count`` arcs from ``first``, if a readable part holds it; else ``None``.

        ``patterns``, if given, are the arcs' expected sampling patterns.  An unreadable or
        inconsistent part is deleted and reported (:class:`PartFileWarning`).
        """
        if self.folder is None:
            return None
        path = self._path(first)
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data["digest"] != self.digest or data["first"] != first or len(data["arcs"]) != count:
                raise ValueError("the part belongs to another validation")
            arcs = [_from_json(a) for a in data["arcs"]]
            if [a.arc for a in arcs] != list(range(first, first + count)):
                raise ValueError("arcs out of order")
            if patterns is not None and [a.pattern for a in arcs] != list(patterns):
                raise ValueError("arcs of other sampling patterns")
        except Exception:                  # truncated, corrupt or foreign: simulate the batch again
            path.unlink()
            self.discarded.append(path.name)
            warnings.warn(f"discarded the unreadable part file {path.name} in {self.folder}; its arcs are "
                          "simulated again", PartFileWarning, stacklevel=3)
            return None
        self.loaded += count
        return arcs

    def save(self, first: int, arcs: list[ArcResult]) -> None:
        """Write the batch of ``arcs`` starting at arc ``first`` (atomically)."""
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"digest": self.digest, "first": first, "arcs": [_to_json(a) for a in arcs]},
                          default=_plain)
        atomic_write(self._path(first), lambda fh: fh.write(text), binary=False)


def parts_folder(out_dir, digest: str) -> Path:
    """``out_dir / (PARTS_PREFIX + digest)``."""
    return Path(out_dir) / (PARTS_PREFIX + digest)
