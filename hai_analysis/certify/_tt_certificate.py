"""The two-timer certificate (one ``U = xi' P(eta_p, eta_c) xi`` of the whole loop) and its JSON format.

Like :class:`~hai_analysis.certify.SmallGainCertificate` it records what a
reader needs to recheck the claim without the solver: the model record and
fingerprint, the set, the region and its sublevel, how the blocks were
obtained, the joined system (:class:`~hai_analysis.certify._two_timer.TwoTimerSystem`),
the block coordinates in ``q``, the grid of vertex matrices ``P_ij``, the
multipliers per triangle, the certified decay rate, the certified taus, the
``(tau_p, tau_c)`` front and every recomputed margin.  See
:mod:`hai_analysis.certify._two_timer` for what is claimed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import numpy as np

from .._errors import CertificateError
from ._sg_certificate import OPTIONAL_KEYS, TwoSamplerFile, _number, _plain, read_head, read_methods_tried, read_search
from .core._status import CertificateStatus, Margin
from ._two_timer import TwoTimerSystem

__all__ = ["TwoTimerCertificate", "TT_KIND", "TT_FORMAT_VERSION", "TT_REQUIRED_KEYS", "TT_SCHEMA"]

TT_FORMAT_VERSION = "1.0"
TT_KIND = "two-timer"
TT_SCHEMA = "two-timer.schema.json"
TT_REQUIRED_KEYS = ("format_version", "kind", "status", "reason", "model", "fingerprint", "operating_point", "mode",
                    "region", "taus", "system", "coordinates", "timers", "segments", "P", "lambda", "decay_rate",
                    "reduction", "front", "extras", "witness", "margins", "settings", "solver", "timings")
#: Keys of the joined system.
SYSTEM_KEYS = ("F", "E", "G", "delta", "J_p", "J_c", "decoupled", "state_names", "n_plant")


def system_from_dict(d: dict) -> TwoTimerSystem:
    """Rebuild the stored :class:`TwoTimerSystem` (arrays as float arrays)."""
    try:
        return TwoTimerSystem(np.asarray(d["F"], float), tuple(np.asarray(e, float) for e in d["E"]),
                              tuple(np.asarray(g, float) for g in d["G"]), tuple(float(x) for x in d["delta"]),
                              np.asarray(d["J_p"], float), np.asarray(d["J_c"], float),
                              tuple(int(i) for i in d["decoupled"]), tuple(str(s) for s in d["state_names"]),
                              int(d["n_plant"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise CertificateError(f"'system' is not a readable joined system: {exc}") from None


def system_to_dict(s: TwoTimerSystem) -> dict:
    """JSON-ready record of a :class:`TwoTimerSystem`."""
    return {"F": s.F, "E": list(s.E), "G": list(s.G), "delta": list(s.delta), "J_p": s.J_p, "J_c": s.J_c,
            "decoupled": list(s.decoupled), "state_names": list(s.state_names), "n_plant": s.n_plant}


def _check_certified(data: dict) -> None:
    """Refuse a certified file whose grid, system or taus are incomplete or inconsistent."""
    sysd = data["system"]
    if not isinstance(sysd, dict) or any(k not in sysd for k in SYSTEM_KEYS):
        raise CertificateError(f"'system' needs {list(SYSTEM_KEYS)}")
    for key in ("F", "E"):
        if not isinstance(sysd[key], list):
            raise CertificateError(f"'system.{key}' must be a list (of matrix rows, of matrices); got "
                                   f"{type(sysd[key]).__name__}")
    seg = data["segments"]
    if not (isinstance(seg, list) and len(seg) == 2 and all(isinstance(s, int) and s >= 1 for s in seg)):
        raise CertificateError("'segments' must be two positive integers [N_p, N_c]")
    try:
        P = np.asarray(data["P"], float)
        lam = np.asarray(data["lambda"], float)
    except (TypeError, ValueError) as exc:
        raise CertificateError(f"'P' or 'lambda' is not a numeric array: {exc}") from None
    n = len(sysd["F"])
    if P.shape != (seg[0] + 1, seg[1] + 1, n, n):
        raise CertificateError(f"'P' must have shape ({seg[0] + 1}, {seg[1] + 1}, {n}, {n}); got {P.shape}")
    if lam.ndim != 2 or lam.shape[0] != 2 * seg[0] * seg[1] or lam.shape[1] != len(sysd["E"]):
        raise CertificateError(f"'lambda' must have one row per triangle ({2 * seg[0] * seg[1]}) and one column per "
                               f"remainder ({len(sysd['E'])}); got shape {lam.shape}")
    taus = data["taus"]
    if not isinstance(taus, dict) or set(taus) != {"plant", "commander"} or not all(
            _number(v) and v > 0 for v in taus.values()):
        raise CertificateError("'taus' must give a positive number for samplers 'plant' and 'commander'")
    if not (_number(data["decay_rate"]) and data["decay_rate"] > 0):
        raise CertificateError("'decay_rate' must be a positive number")
    region = data["region"]
    if not isinstance(region, dict) or not {"radius", "sublevel", "norm", "components"} <= set(region):
        raise CertificateError("region needs radius, norm, components and sublevel")
    coords = data["coordinates"]
    if not isinstance(coords, dict) or not {"plant", "commander"} <= set(coords):
        raise CertificateError("'coordinates' needs the blocks 'plant' and 'commander'")


@dataclass(frozen=True)
class TwoTimerCertificate(TwoSamplerFile):
    """Outcome of :func:`~hai_analysis.certify.certify_two_timer`.

    Attributes
    ----------
    status : CertificateStatus
    reason : str
    model, fingerprint, operating_point, mode, region, reduction, extras, witness, settings, solver, timings
        As in :class:`~hai_analysis.certify.SmallGainCertificate`; ``region["sublevel"]`` is ``r^2``
        (``U >= |xi|^2``).
    taus : dict
        Certified maximum inter-sample interval of each sampler: every sampling with plant intervals in
        ``(0, taus["plant"]]`` and commander intervals in ``(0, taus["commander"]]``.
    system : dict
        The joined system (``F``, ``E``, ``G``, ``delta``, ``J_p``, ``J_c``, ``decoupled``, ``state_names``,
        ``n_plant``).
    coordinates : dict
        ``{"plant", "commander"}``: each block's ``BlockCoordinates`` record (``q_index``, ``lift``, ``decoupled``).
    timers : dict
        ``{"plant", "commander"}``: the timer's index in ``q``.
    segments : list
        ``[N_p, N_c]``.
    P : list
        Vertex matrices, shape ``(N_p+1, N_c+1, n, n)``.
    lambda : list
        Multipliers, one row per triangle (order of :func:`~hai_analysis.certify._two_timer.triangles`).
    decay_rate : float
        ``a``: ``U(t) <= exp(-a t) U(0)``.
    front : list
        ``[tau_p, tau_c_max]`` pairs (``tau_c_max`` by bisection, at the front's decay rate).
    margins : tuple of Margin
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
    mode: str = "design"
    region: dict = field(default_factory=dict)
    taus: dict = field(default_factory=dict)
    system: dict = field(default_factory=dict)
    coordinates: dict = field(default_factory=dict)
    timers: dict = field(default_factory=dict)
    segments: list = field(default_factory=list)
    P: list = field(default_factory=list)
    lam: list = field(default_factory=list)
    decay_rate: float = 0.0
    reduction: str = ""
    front: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)
    witness: dict | None = None
    margins: tuple[Margin, ...] = ()
    settings: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    methods_tried: list = field(default_factory=list)
    format_version: str = TT_FORMAT_VERSION
    kind: str = TT_KIND

    def joined_system(self) -> TwoTimerSystem:
        """The stored joined system as a :class:`TwoTimerSystem`."""
        return system_from_dict(self.system)

    def to_dict(self) -> dict:
        """JSON-ready dictionary (arrays as nested lists)."""
        d = {k: _plain(v) for k, v in asdict(self).items() if k not in ("status", "margins", "lam")
             and not (k in OPTIONAL_KEYS and not v)}       # written only when set: older files round-trip exactly
        d["lambda"] = _plain(self.lam)
        d["status"] = self.status.value
        d["margins"] = [m.to_dict() for m in self.margins]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "TwoTimerCertificate":
        """Validate format version, kind and keys (clear :class:`CertificateError`), then build."""
        status, margins = read_head(data, TT_KIND, TT_REQUIRED_KEYS, TT_FORMAT_VERSION, TT_SCHEMA)
        if status is CertificateStatus.CERTIFIED:
            _check_certified(data)
        kw = {k: data[k] for k in TT_REQUIRED_KEYS if k not in ("status", "margins", "lambda")}
        return cls(status=status, margins=margins, lam=data["lambda"], search=read_search(data),
                   methods_tried=read_methods_tried(data), **kw)

    def summary(self) -> str:
        """Short human-readable statement of the claim (or of why there is none)."""
        head = (f"{self.model.get('name')}: {self.status.value} (two timers) relative to "
                f"{self.operating_point.get('label')}")
        if not self.certified:
            return f"{head}\n  reason: {self.reason}{self.methods_text()}"
        reg = self.region
        ceiling = " (the search ceiling: a lower bound)" if self.search.get("tau_at_ceiling") else ""
        return (f"{head}\n  every sampling with plant intervals in (0, {self.tau_p_star:.4g}] s and commander "
                f"intervals in (0, {self.tau_c_star:.4g}] s{ceiling}; U = xi' P(eta_p, eta_c) xi decays at least at "
                f"{self.decay_rate:.3g}/s (grid {self.segments[0]}x{self.segments[1]}, reduction {self.reduction})\n"
                f"  region: {reg['norm']} norm of {len(reg['components'])} offset components <= {reg['radius']:g}; "
                f"attraction estimate U <= {reg['sublevel']:.4g}" + self.methods_text())
