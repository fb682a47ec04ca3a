"""The two-block small-gain certificate and its versioned JSON format.

A :class:`SmallGainCertificate` records everything a reader needs to
recheck the claim without the SDP solver: the model (a record that rebuilds
it from data, never code) and its fingerprint, the set the offsets are
taken from (an equilibrium with its residual, or a named manifold), the
region and how the remainder bounds on it were obtained, the reduction
(dense, or a model hook), the linear blocks and how their states sit in the
offset coordinates, every Lyapunov matrix ``P_i(eta_k)``, the constants
``a_i``, ``beta_i``, multipliers, the gains ``chi_p``, ``chi_c``, ``rho``, the
certified decay rate of ``U``, the trigger forms, the certified tau of each
sampler by name, the trade-off front, the search settings, the solver and
the recomputed margins.  A negative outcome is stored the same way, with
``status`` and ``reason`` (and a witness) instead of matrices.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._errors import CertificateError
from ._json_file import check_keys, load_json, save_json
from ._schema import check_schema
from .core._status import CertificateStatus, Margin

__all__ = ["SmallGainCertificate", "SG_FORMAT_VERSION", "SG_KIND", "SG_REQUIRED_KEYS", "SG_SCHEMA"]

SG_FORMAT_VERSION = "2.0"
SG_KIND = "two-block-small-gain"
SG_SCHEMA = "small-gain.schema.json"
SG_REQUIRED_KEYS = ("format_version", "kind", "status", "reason", "model", "fingerprint", "operating_point", "mode",
                    "region", "taus", "blocks", "reduction", "small_gain", "front", "extras", "witness", "margins",
                    "settings", "solver", "timings")
#: Keys a two-sampler file may have beyond its required ones (written only when not empty).
OPTIONAL_KEYS = ("search", "methods_tried")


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
BLOCK_KEYS = ("state_names", "F", "N", "J", "uncertain", "tau", "a", "beta", "P", "lambda", "trigger", "coordinates")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _check_certified_structure(data: dict) -> None:
    """Refuse a certified file whose blocks, gains or region are incomplete (clear CertificateError)."""
    blocks = data.get("blocks")
    if not isinstance(blocks, dict) or not {"plant", "commander"} <= set(blocks):
        raise CertificateError("a certified certificate needs blocks 'plant' and 'commander'")
    for name in ("plant", "commander"):
        b = blocks[name]
        missing = [k for k in BLOCK_KEYS if not isinstance(b, dict) or k not in b]
        if missing:
            raise CertificateError(f"block '{name}' lacks key(s) {missing}")
        if not isinstance(b["P"], list) or len(b["P"]) < 2:
            raise CertificateError(f"block '{name}': P must be a list of at least two matrices")
        if (not isinstance(b["uncertain"], list) or not isinstance(b["lambda"], list)
                or len(b["uncertain"]) != len(b["lambda"])):
            raise CertificateError(f"block '{name}': one multiplier per uncertain input is needed")
        for k in ("tau", "a", "beta"):
            if not _number(b[k]) or (k != "beta" and not b[k] > 0):
                raise CertificateError(f"block '{name}': '{k}' must be a positive number")
        c = b["coordinates"]
        if not isinstance(c, dict) or not {"q_index", "lift"} <= set(c):
            raise CertificateError(f"block '{name}': coordinates need q_index and lift")
    sg = data.get("small_gain")
    if not isinstance(sg, dict) or not {"c_p", "c_c", "rho", "product", "kappa"} <= set(sg):
        raise CertificateError("small_gain needs c_p, c_c, rho, product and kappa")
    region = data.get("region")
    if not isinstance(region, dict) or not {"radius", "sublevel", "norm", "components"} <= set(region):
        raise CertificateError("region needs radius, norm, components and sublevel")
    taus = data.get("taus")
    if not isinstance(taus, dict) or set(taus) != {"plant", "commander"} or not all(
            _number(v) and v > 0 for v in taus.values()):
        raise CertificateError("'taus' must give a positive number for samplers 'plant' and 'commander'")


def read_head(data, kind: str, required, version: str, schema: str) -> tuple[CertificateStatus, tuple[Margin, ...]]:
    """Kind, format version, keys and JSON schema of a two-sampler certificate file, then its status, margins
    and model.

    Raises
    ------
    CertificateError
        Naming what is wrong and the fix.
    """
    if not isinstance(data, dict) or data.get("kind") != kind:
        raise CertificateError(f"kind {data.get('kind') if isinstance(data, dict) else None!r} is not {kind!r}")
    check_keys(data, required, version, optional=OPTIONAL_KEYS)
    check_schema(data, schema)
    try:
        status = CertificateStatus(data["status"])
        margins = tuple(Margin(str(m["name"]), float(m["value"]), float(m["required"])) for m in data["margins"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CertificateError(f"bad status or margins: {exc}") from None
    if not isinstance(data["model"], dict) or not isinstance(data["model"].get("name"), str):
        raise CertificateError("'model' must be an object with the model's 'name'")
    return status, margins


def read_search(data: dict) -> dict:
    """The optional ``search`` record of a two-sampler file (``{}`` for files written before it existed).

    ``{"tau_hi", "tau_at_ceiling", "front_at_ceiling"}``: the end of the search bracket, whether the common
    ``tau*`` is that end (a lower bound: larger taus were not tried), and the ``tau_p`` of the front points
    whose ``tau_c`` is that end.

    Raises
    ------
    CertificateError
        For a record of another shape.
    """
    rec = data.get("search", {})
    ok = isinstance(rec, dict) and (not rec or (
        set(rec) == {"tau_hi", "tau_at_ceiling", "front_at_ceiling"} and _number(rec["tau_hi"])
        and isinstance(rec["tau_at_ceiling"], bool) and isinstance(rec["front_at_ceiling"], list)
        and all(_number(v) for v in rec["front_at_ceiling"])))
    if not ok:
        raise CertificateError("'search' must be an object {tau_hi: number, tau_at_ceiling: true/false, "
                               "front_at_ceiling: [tau_p, ...]}; re-create the certificate")
    return dict(rec)


#: Keys of one entry of a certificate's ``methods_tried`` (``--method auto``).
METHOD_TRIED_KEYS = ("method", "status", "taus", "reason", "seconds")


def read_methods_tried(data: dict) -> list:
    """The optional ``methods_tried`` list of a two-sampler file (``[]`` when absent): one entry per method
    ``--method auto`` tried or left out, ``{method, status, taus, reason, seconds}``.

    Raises
    ------
    CertificateError
        For a list of another shape.
    """
    rows = data.get("methods_tried", [])
    ok = isinstance(rows, list) and all(
        isinstance(r, dict) and set(r) == set(METHOD_TRIED_KEYS) and isinstance(r["method"], str)
        and isinstance(r["status"], str) and isinstance(r["reason"], str)
        and (r["taus"] is None or (isinstance(r["taus"], dict) and all(_number(v) for v in r["taus"].values())))
        and (r["seconds"] is None or _number(r["seconds"])) for r in rows)
    if not ok:
        raise CertificateError("'methods_tried' must be a list of objects {method, status, taus, reason, seconds}; "
                               "re-create the certificate")
    return list(rows)


class TwoSamplerFile:
    """What every two-sampler certificate file offers: status, the taus by sampler, save and load, and the
    text of its bounds with the ones that reached the search ceiling marked ``>=``."""

    def tau_text(self, value: float) -> str:
        """The relation and value: ``= 1.018``, or ``>= 8`` when the common tau reached the search ceiling."""
        return f"{'>=' if self.search.get('tau_at_ceiling') else '='} {value:.4g}"

    def methods_text(self) -> str:
        """``methods tried: small-gain not_certified (...); two-timer certified`` (empty without ``--method auto``)."""
        if not self.methods_tried:
            return ""
        parts = [f"{r['method']} {r['status']}" + (f" ({r['reason']})" if r["reason"] and r["reason"] != self.reason
                                                   else " (the reason above)" if r["reason"] else "")
                 for r in self.methods_tried]
        return "\n  methods tried: " + "; ".join(parts)

    def front_text(self) -> str:
        """The front as ``(0.1, >= 8), (0.5, 2.31), ...``: ``>=`` where ``tau_c`` is the search ceiling."""
        top = {round(float(v), 12) for v in self.search.get("front_at_ceiling", [])}
        return ", ".join(f"({tp:g}, {'>= ' if round(float(tp), 12) in top else ''}{tc:.4g})"
                         for tp, tc in self.front) or "none"

    @property
    def certified(self) -> bool:
        """Whether the status is CERTIFIED."""
        return self.status is CertificateStatus.CERTIFIED

    @property
    def tau_p_star(self) -> float | None:
        """Certified tau of the plant sampler (``taus["plant"]``)."""
        return self.taus.get("plant")

    @property
    def tau_c_star(self) -> float | None:
        """Certified tau of the commander sampler (``taus["commander"]``)."""
        return self.taus.get("commander")

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically."""
        return save_json(self.to_dict(), path)

    @classmethod
    def load(cls, path: str | Path):
        """Read and validate a certificate file of this kind."""
        data = load_json(path)
        try:
            return cls.from_dict(data)
        except CertificateError as exc:
            raise CertificateError(f"{path}: {exc}") from None


@dataclass(frozen=True)
class SmallGainCertificate(TwoSamplerFile):
    """Outcome of :func:`~hai_analysis.certify.certify` for a two-sampler loop.

    Attributes
    ----------
    status : CertificateStatus
    reason : str
        Which block and which condition decided the status.
    model : dict
        ``{"name", "source", "settings", "parameters", ...}``: data that rebuilds the model.
    fingerprint : str
        :meth:`ClosedLoop.fingerprint` of the model.
    operating_point : dict
        ``{"label", "residual", "time_varying"}``: the set ``A_p x A_c`` the certificate is relative to.
    mode : {"design", "check"}
    region : dict
        ``radius``, ``norm``, ``components``, how the remainder bounds were obtained, and
        ``sublevel``: the estimate ``{U <= sublevel}`` of the region of attraction.
    taus : dict
        Certified minimum inter-sample time by sampler name (``{"plant", "commander"}``).
    blocks : dict
        Per block: ``F``, ``N``, ``J``, ``uncertain``, ``a``, ``beta``, ``P`` (grid), ``lambda``,
        ``trigger`` (``Gamma``), ``tau``, ``state_names``, ``coordinates`` (``q_index``, ``lift``, ``decoupled``).
    reduction : str
        ``"dense"`` or the model hook's reduction.
    small_gain : dict
        ``c_p``, ``c_c``, ``rho``, ``product``, and ``kappa`` (certified decay rate of ``U``).
    front : list
        ``[tau_p, tau_c_max]`` pairs of the trade-off front (may be empty).
    extras : dict
        Model facts (e.g. an ultimate bound on a tracking residual).
    witness : dict or None
        Where a negative outcome's condition fails.
    margins : tuple of Margin
    settings, solver, timings : dict
    search : dict
        ``{"tau_hi", "tau_at_ceiling", "front_at_ceiling"}``: which bounds reached the end of the search
        bracket (lower bounds, printed ``>=``); empty in files written before it existed.
    methods_tried : list
        With ``--method auto`` (:func:`~hai_analysis.certify.certify_auto`): each method tried or left out and its
        outcome; empty otherwise.
    """

    status: CertificateStatus
    reason: str
    model: dict
    fingerprint: str
    operating_point: dict
    mode: str
    region: dict = field(default_factory=dict)
    taus: dict = field(default_factory=dict)
    blocks: dict = field(default_factory=dict)
    reduction: str = ""
    small_gain: dict = field(default_factory=dict)
    front: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)
    witness: dict | None = None
    margins: tuple[Margin, ...] = ()
    settings: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    methods_tried: list = field(default_factory=list)
    format_version: str = SG_FORMAT_VERSION
    kind: str = SG_KIND


    def to_dict(self) -> dict:
        """JSON-ready dictionary (arrays as nested lists)."""
        d = {k: _plain(v) for k, v in asdict(self).items() if k not in ("status", "margins")
             and not (k in OPTIONAL_KEYS and not v)}       # written only when set: older files round-trip exactly
        d["status"] = self.status.value
        d["margins"] = [m.to_dict() for m in self.margins]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "SmallGainCertificate":
        """Validate format version, kind and keys (clear :class:`CertificateError`), then build."""
        status, margins = read_head(data, SG_KIND, SG_REQUIRED_KEYS, SG_FORMAT_VERSION, SG_SCHEMA)
        if status is CertificateStatus.CERTIFIED:
            _check_certified_structure(data)
        kw = {k: data[k] for k in SG_REQUIRED_KEYS if k not in ("status", "margins")}
        return cls(status=status, margins=margins, search=read_search(data), methods_tried=read_methods_tried(data),
                   **kw)


    def summary(self) -> str:
        """Short human-readable statement of the claim (or of why there is none)."""
        head = f"{self.model.get('name')}: {self.status.value} relative to {self.operating_point.get('label')}"
        if not self.certified:
            return f"{head}\n  reason: {self.reason}{self.methods_text()}"
        reg = self.region
        text = (f"{head}\n  tau_p* {self.tau_text(self.tau_p_star)} s, tau_c* {self.tau_text(self.tau_c_star)} s "
                f"(mode {self.mode}, reduction {self.reduction}); small gain c_p c_c = "
                f"{self.small_gain['product']:.4g} < 1; U decays at least at {self.small_gain['kappa']:.3g}/s\n"
                f"  region: {reg['norm']} norm of {len(reg['components'])} offset components <= {reg['radius']:g}; "
                f"attraction estimate U <= {reg['sublevel']:.4g}")
        rb = self.extras.get("residual_bound", {}).get("bound") if isinstance(self.extras, dict) else None
        if rb is not None:
            text += f"\n  ultimate tracking-residual bound {rb:.4g} km"
        return text + self.methods_text()
