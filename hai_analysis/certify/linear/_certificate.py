"""The :class:`Certificate` result and its versioned JSON file format."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..._errors import CertificateError
from ..._input import is_number
from .._json_file import check_keys, load_json, save_json
from .._schema import check_schema, schema_path
from ..core._status import CertificateStatus, Margin

__all__ = ["Certificate", "FORMAT_VERSION", "SCHEMA_PATH", "REQUIRED_KEYS"]

#: Version of the JSON format written by :meth:`Certificate.save`.
FORMAT_VERSION = "1.0"
#: JSON Schema of the format.
LINEAR_SCHEMA = "certificate.schema.json"
SCHEMA_PATH = schema_path(LINEAR_SCHEMA)
REQUIRED_KEYS = ("format_version", "method", "status", "reason", "loop", "fingerprint", "tau_star",
                 "tau_periodic_exact", "constants", "lyapunov", "margins", "solver", "timings")
METHODS = ("closed-form", "tight", "lifted")
#: The method of :func:`~._certify.certify_linear` when none is given (0.999 of the exact limit on the corpus).
DEFAULT_LINEAR_METHOD = "lifted"


@dataclass(frozen=True)
class Certificate:
    """A (possibly negative) outcome of :func:`certify_linear`, with everything needed to recheck it.

    Attributes
    ----------
    method : {"closed-form", "tight", "lifted"}
    status : CertificateStatus
    reason : str
        Which block / condition decided the status.
    loop : dict
        ``A, B, K, C, name`` as lists (the model that was certified).
    fingerprint : str
        :meth:`LinearLoop.fingerprint` of that model.
    tau_star : float or None
        Certified minimum inter-sample time (None when not certified).
    tau_periodic_exact : float or None
        First loss of stability of periodic sampling (reference, not a proof).
    constants : dict
        Closed form: ``gamma``, ``L``, ``lam`` (+ cross-checks); tight: ``segments``, ``timer``;
        lifted: ``eps`` (per second), ``p_bar``, ``edges`` (on ``s = sqrt(h / time_unit)``), ``rate``, the
        coordinates ``balance``, ``similarity``, ``balance_right`` (the factors present) and ``time_unit``
        (:class:`~hai_analysis.certify.linear._lifted_coords.LiftedCoordinates`).
    lyapunov : dict
        Closed form: ``{"P": P}``; tight: ``{"P_grid": [P_0, ..., P_N]}``; lifted: ``{"P": P}`` in the
        coordinates ``x_b = S^-1 x``.
    margins : tuple of Margin
        Recomputed ``lambda_min`` of every asserted inequality and the margin it needed.
    solver, timings : dict
        Solver name and versions; wall-clock seconds.
    model : dict or None
        When the loop came from a :class:`~hai_analysis.loop.ClosedLoop`
        (:func:`~hai_analysis.certify.certify`): the record that rebuilds it
        (name, settings, parameters), its fingerprint and the name of the
        sampler's tau parameter.  ``None`` for a loop given as matrices.
    """

    method: str
    status: CertificateStatus
    reason: str
    loop: dict
    fingerprint: str
    tau_star: float | None
    tau_periodic_exact: float | None
    constants: dict
    lyapunov: dict
    margins: tuple[Margin, ...] = ()
    solver: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    format_version: str = FORMAT_VERSION
    model: dict | None = None

    @property
    def certified(self) -> bool:
        """Whether the status is CERTIFIED."""
        return self.status is CertificateStatus.CERTIFIED

    @property
    def kind(self) -> str:
        """Certificate kind: ``"linear-closed-form"``, ``"linear-tight"`` or ``"linear-lifted"``."""
        return f"linear-{self.method}"

    @property
    def mode(self) -> str:
        """Always ``"design"``: a linear certificate searches its tau (the protocol's ``mode``)."""
        return "design"

    @property
    def taus(self) -> dict[str, float | None]:
        """Certified tau by sampler name (one sampler, ``"plant"``)."""
        return {"plant": self.tau_star}

    def summary(self) -> str:
        """Short human-readable statement of the claim (or of why there is none)."""
        name = (self.model or {}).get("name") or self.loop.get("name")
        head = f"{name}: {self.status.value} ({self.method})"
        if not self.certified:
            return f"{head}\n  reason: {self.reason}"
        exact = f"; exact periodic limit {self.tau_periodic_exact:.5g} s" if self.tau_periodic_exact else ""
        return f"{head}\n  tau* = {self.tau_star:.6g} s{exact}\n  {self.reason}"

    def to_dict(self) -> dict:
        """JSON-ready dictionary (status as its value, margins as dicts)."""
        d = asdict(self)
        d["status"] = self.status.value
        d["margins"] = [m.to_dict() for m in self.margins]
        d["kind"] = self.kind
        if d["model"] is None:
            del d["model"]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "Certificate":
        """Validate format version, required keys and the JSON schema, then build (clear :class:`CertificateError`)."""
        check_keys(data, REQUIRED_KEYS, FORMAT_VERSION, optional=("model", "kind"))
        if "model" in data and not (isinstance(data["model"], dict) and isinstance(data["model"].get("name"), str)):
            raise CertificateError("'model' must be an object with the model's 'name'")
        if data["method"] not in METHODS:
            raise CertificateError(f"method must be one of {METHODS}; got {data['method']!r}")
        check_schema(data, LINEAR_SCHEMA)
        if "kind" in data and data["kind"] != f"linear-{data['method']}":
            raise CertificateError(f"kind {data['kind']!r:.60} disagrees with method {data['method']!r} (a "
                                   f"{data['method']} certificate is of kind 'linear-{data['method']}'); the file was "
                                   "relabelled: re-create it with `hai-analysis certify --out`")
        try:
            status = CertificateStatus(data["status"])
        except ValueError:
            raise CertificateError(f"status {data['status']!r} is not one of "
                                   f"{[s.value for s in CertificateStatus]}") from None
        try:
            margins = tuple(Margin(str(m["name"]), float(m["value"]), float(m["required"])) for m in data["margins"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CertificateError(f"margins must be a list of {{name, value, required}}; {exc}") from None
        for key in ("tau_star", "tau_periodic_exact"):      # a boolean is not a number (issue 10)
            if data[key] is not None and not (is_number(data[key]) and math.isfinite(data[key])):
                raise CertificateError(f"'{key}' must be a number or null; got {data[key]!r}")
        if status is CertificateStatus.CERTIFIED and not (data["tau_star"] is not None and data["tau_star"] > 0):
            raise CertificateError(f"a certified certificate needs a positive 'tau_star'; got {data['tau_star']!r}")
        for key in ("loop", "constants", "lyapunov", "solver", "timings"):
            if not isinstance(data[key], dict):
                raise CertificateError(f"'{key}' must be an object; got {type(data[key]).__name__} {data[key]!r:.40}")
        for key in ("reason", "fingerprint"):
            if not isinstance(data[key], str):
                raise CertificateError(f"'{key}' must be a string; got {data[key]!r:.40}")
        kw = {k: data[k] for k in REQUIRED_KEYS if k not in ("status", "margins")}
        return cls(status=status, margins=margins, model=data.get("model"), **kw)

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically (shared :func:`hai_analysis._atomic.atomic_write`: temp file + ``os.replace``)."""
        return save_json(self.to_dict(), path)

    @classmethod
    def load(cls, path: str | Path) -> "Certificate":
        """Read and validate a certificate file.

        Examples
        --------
        >>> import tempfile, os
        >>> from hai_analysis.certify import LinearLoop, certify_linear
        >>> cert = certify_linear(LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]]))
        >>> p = cert.save(os.path.join(tempfile.mkdtemp(), "c.json"))
        >>> Certificate.load(p).tau_star == cert.tau_star
        True
        """
        data = load_json(path)
        try:
            return cls.from_dict(data)
        except CertificateError as exc:
            raise CertificateError(f"{path}: {exc}") from None

    def margins_to_pandas(self):
        """The recomputed margins as a DataFrame (name, value, required, ok)."""
        import pandas as pd

        return pd.DataFrame([{**m.to_dict(), "ok": m.ok} for m in self.margins])
