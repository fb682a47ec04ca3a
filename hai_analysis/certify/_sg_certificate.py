"""The two-block small-gain certificate and its versioned JSON format.

A :class:`SmallGainCertificate` records everything a reader needs to
recheck the claim without the SDP solver: the model (a built-in model name
with its settings and parameter values, never code) and its fingerprint,
the manifold the offsets are taken from, the region and the bounds used on
it, the reduced linear blocks, every Lyapunov matrix ``P_i(eta_k)``, the
constants ``a_i``, ``beta_i``, multipliers, the gains ``chi_p``, ``chi_c``,
``rho``, the trigger forms, ``tau_p*``, ``tau_c*``, the trade-off front, the
solver and the recomputed margins.  A negative outcome is stored the same
way, with ``status`` and ``reason`` (and a witness) instead of matrices.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._errors import CertificateError
from ._json_file import check_keys, load_json, save_json
from ._status import CertificateStatus, Margin

__all__ = ["SmallGainCertificate", "SG_FORMAT_VERSION", "SG_KIND", "SG_REQUIRED_KEYS"]

SG_FORMAT_VERSION = "1.0"
SG_KIND = "two-block-small-gain"
SG_REQUIRED_KEYS = ("format_version", "kind", "status", "reason", "model", "fingerprint", "manifold", "mode",
                    "region", "tau_p_star", "tau_c_star", "blocks", "small_gain", "front", "residual_bound",
                    "witness", "margins", "solver", "timings")


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


#: Keys every block of a certified certificate must have.
BLOCK_KEYS = ("state_names", "F", "N", "J", "uncertain", "tau", "a", "beta", "P", "lambda", "trigger")


def _check_certified_structure(data: dict) -> None:
    """Refuse a certified file whose blocks, gains or region are incomplete (clear CertificateError)."""
    blocks = data.get("blocks")
    if not isinstance(blocks, dict) or not {"plant", "commander", "basis"} <= set(blocks):
        raise CertificateError("a certified certificate needs blocks 'plant', 'commander' and 'basis'")
    for name in ("plant", "commander"):
        b = blocks[name]
        missing = [k for k in BLOCK_KEYS if not isinstance(b, dict) or k not in b]
        if missing:
            raise CertificateError(f"block '{name}' lacks key(s) {missing}")
        if not isinstance(b["P"], list) or len(b["P"]) < 2:
            raise CertificateError(f"block '{name}': P must be a list of at least two matrices")
        if not isinstance(b["uncertain"], list) or len(b["uncertain"]) != len(b["lambda"]):
            raise CertificateError(f"block '{name}': one multiplier per uncertain input is needed")
        for k in ("tau", "a", "beta"):
            if not isinstance(b[k], (int, float)) or not b[k] > 0 and k != "beta":
                raise CertificateError(f"block '{name}': '{k}' must be a positive number")
    sg = data.get("small_gain")
    if not isinstance(sg, dict) or not {"c_p", "c_c", "rho", "product"} <= set(sg):
        raise CertificateError("small_gain needs c_p, c_c, rho and product")
    region = data.get("region")
    if not isinstance(region, dict) or not {"radius", "sublevel"} <= set(region):
        raise CertificateError("region needs radius and sublevel")
    for k in ("tau_p_star", "tau_c_star"):
        if not isinstance(data.get(k), (int, float)) or not data[k] > 0:
            raise CertificateError(f"'{k}' must be a positive number in a certified certificate")


@dataclass(frozen=True)
class SmallGainCertificate:
    """Outcome of :func:`~hai_analysis.library.certify_search_and_rescue` (or any two-block search).

    Attributes
    ----------
    status : CertificateStatus
    reason : str
        Which block and which condition decided the status.
    model : dict
        ``{"name", "settings", "parameters"}``: data that rebuilds the model.
    fingerprint : str
        SHA-256 of the compiled model (CasADi serialisation) and its parameters.
    manifold : dict
        ``{"kind", "label"}``: the set ``X*`` the certificate is relative to.
    mode : {"design", "check"}
    region : dict
        ``{"radius", "norm", "hessian_bound", "min_distance", "sublevel"}`` where the
        bounds hold and the estimate ``{U <= sublevel}`` of the region of attraction.
    tau_p_star, tau_c_star : float or None
        Certified minimum inter-sample times.
    blocks : dict
        Per block: ``F``, ``N``, ``J``, ``uncertain``, ``a``, ``beta``, ``P`` (grid), ``lambda``,
        ``trigger`` (``Gamma``), ``tau``, ``state_names``.
    small_gain : dict
        ``c_p``, ``c_c``, ``rho``, ``product``.
    front : list
        ``[tau_p, tau_c_max]`` pairs of the trade-off front (may be empty).
    residual_bound : dict
        Ultimate bound on the tracking residual relative to the manifold.
    witness : dict or None
        Where a negative outcome's condition fails.
    margins : tuple of Margin
    solver, timings : dict
    """

    status: CertificateStatus
    reason: str
    model: dict
    fingerprint: str
    manifold: dict
    mode: str
    region: dict = field(default_factory=dict)
    tau_p_star: float | None = None
    tau_c_star: float | None = None
    blocks: dict = field(default_factory=dict)
    small_gain: dict = field(default_factory=dict)
    front: list = field(default_factory=list)
    residual_bound: dict = field(default_factory=dict)
    witness: dict | None = None
    margins: tuple[Margin, ...] = ()
    solver: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    format_version: str = SG_FORMAT_VERSION
    kind: str = SG_KIND

    @property
    def certified(self) -> bool:
        """Whether the status is CERTIFIED."""
        return self.status is CertificateStatus.CERTIFIED

    def to_dict(self) -> dict:
        """JSON-ready dictionary (arrays as nested lists)."""
        d = {k: _plain(v) for k, v in asdict(self).items() if k not in ("status", "margins")}
        d["status"] = self.status.value
        d["margins"] = [m.to_dict() for m in self.margins]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "SmallGainCertificate":
        """Validate format version, kind and keys (clear :class:`CertificateError`), then build."""
        if not isinstance(data, dict) or data.get("kind") != SG_KIND:
            raise CertificateError(f"kind {data.get('kind') if isinstance(data, dict) else None!r} is not {SG_KIND!r}")
        check_keys(data, SG_REQUIRED_KEYS, SG_FORMAT_VERSION)
        try:
            status = CertificateStatus(data["status"])
            margins = tuple(Margin(str(m["name"]), float(m["value"]), float(m["required"])) for m in data["margins"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CertificateError(f"bad status or margins: {exc}") from None
        if status is CertificateStatus.CERTIFIED:
            _check_certified_structure(data)
        kw = {k: data[k] for k in SG_REQUIRED_KEYS if k not in ("status", "margins")}
        return cls(status=status, margins=margins, **kw)

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically."""
        return save_json(self.to_dict(), path)

    @classmethod
    def load(cls, path: str | Path) -> "SmallGainCertificate":
        """Read and validate a certificate file."""
        data = load_json(path)
        try:
            return cls.from_dict(data)
        except CertificateError as exc:
            raise CertificateError(f"{path}: {exc}") from None

    def summary(self) -> str:
        """Short human-readable statement of the claim (or of why there is none)."""
        head = f"{self.model.get('name')}: {self.status.value} relative to {self.manifold.get('label')}"
        if not self.certified:
            return f"{head}\n  reason: {self.reason}"
        rb = self.residual_bound.get("bound")
        return (f"{head}\n  tau_p* = {self.tau_p_star:.4g} s, tau_c* = {self.tau_c_star:.4g} s "
                f"(mode {self.mode}); small gain c_p c_c = {self.small_gain['product']:.4g} < 1\n"
                f"  region |x_p| <= {self.region['radius']:g} km, attraction estimate U <= {self.region['sublevel']:.4g}\n"
                f"  ultimate tracking-residual bound {rb:.4g} km")
