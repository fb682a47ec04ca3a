"""What a certificate is about (:class:`CertificationProblem`) and how it is searched (:class:`CertifySettings`).

The general pipeline (:func:`~hai_analysis.certify.certify`) takes a closed
loop, a problem and settings.  The *problem* states the set the certificate
is relative to (an equilibrium found by the toolkit, or a given point or
time-varying manifold), the region on which it holds, and the model's own
knowledge as hooks; the *settings* tune the search and never change what is
claimed.  Every default is documented here, once.

A model hook (:attr:`CertificationProblem.blocks`) replaces the generic
construction of the two linear blocks: it receives a
:class:`BlockContext` and returns :class:`BlockData` (a symmetry reduction,
a tighter remainder bound proved for the model, ...).  Without it the
toolkit linearises the whole loop (dense blocks) and bounds the remainder of
the linearisation on the region by interval arithmetic on the CasADi graph
(:mod:`hai_analysis.certify._dense`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .._errors import ParameterError
from .linear._certificate import DEFAULT_LINEAR_METHOD

__all__ = ["CertifySettings", "CertificationProblem", "BlockContext", "BlockData", "BlockCoordinates", "MODES",
           "equilibrium_of"]

#: Modes: ``design`` searches ``V_i`` and derives the trigger rules; ``check`` keeps the model's own.
MODES = ("design", "check")


@dataclass(frozen=True)
class CertifySettings:
    """Tuning of the certificate search (defaults reproduce the stored certificates).

    Attributes
    ----------
    rates : tuple of float
        Decay rates ``a_i`` tried per block, times the block's spectral scale
        ``max(1, spectral radius of F_i)``; the smallest gain ``beta/(a mu)`` is kept.
    segments : int
        Segments of the piecewise-linear ``P_i(eta)`` grid on ``[0, tau_i]``.
    tau_lo, tau_hi : float
        Bracket of the common-tau bisection (s); ``tau_lo`` is tried first.
    tau_steps : int
        Geometric bisection steps on ``[tau_lo, tau_hi]``.
    front : bool
        Also compute the ``(tau_p, tau_c)`` trade-off front on :attr:`front_grid`.
    front_grid : tuple of float
        tau values of the front (s).
    linear_method : {"lifted", "tight", "closed-form"}
        Method for one-sampler linear loops (the single default of the toolkit: ``"lifted"``, the tightest,
        0.999 of the exact periodic limit on every stable loop of the completeness corpus).
    check_times : tuple of float
        Instants at which invariance of the set and time-invariance of the
        linearisation are checked.
    defect_tol : float
        Largest flow at ``q = 0`` for the set to count as invariant.
    falsification_samples : int
        Random states per block in the verifier's falsification search.
    """

    rates: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3, 1.0)
    segments: int = 8
    tau_lo: float = 0.05
    tau_hi: float = 8.0
    tau_steps: int = 8
    front: bool = True
    front_grid: tuple[float, ...] = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
    linear_method: str = DEFAULT_LINEAR_METHOD
    check_times: tuple[float, ...] = (0.0, 3.7, 11.3, 29.9)
    defect_tol: float = 1e-9
    falsification_samples: int = 400

    def __post_init__(self) -> None:
        if not self.rates or any(not (r > 0 and np.isfinite(r)) for r in self.rates):
            raise ParameterError(f"rates must be positive finite numbers; got {self.rates}")
        if int(self.segments) != self.segments or self.segments < 1:
            raise ParameterError(f"segments must be a positive integer; got {self.segments}")
        if not (0 < self.tau_lo < self.tau_hi and np.isfinite(self.tau_hi)):
            raise ParameterError(f"need 0 < tau_lo < tau_hi < inf; got {self.tau_lo}, {self.tau_hi}")
        if self.linear_method not in ("tight", "closed-form", "lifted"):
            raise ParameterError(f"linear_method must be 'tight', 'closed-form' or 'lifted'; got "
                                 f"{self.linear_method!r}")
        if not self.check_times:
            raise ParameterError("check_times must not be empty")


@dataclass(frozen=True)
class BlockCoordinates:
    """How a block's reduced state ``xi_i`` sits in the offset coordinates ``q``.

    ``y = q[q_index]``; the non-decoupled reduced coordinates are ``r = L' y``
    (``L`` = :attr:`lift`, orthonormal columns); a decoupled state (at most
    one, :attr:`decoupled`) stands for the isotropic remainder ``|y - L r|``.
    Each state is then multiplied by its :attr:`scale` (default 1), so
    ``xi = scale * (r, |y - L r|)`` and ``V_i(q) = xi' P xi`` with the reduced
    ``P`` (no cross terms of a decoupled state); the dense case has ``L = I``,
    nothing decoupled and no scale.  A scale is a choice of units (e.g. the
    mean radial offset of a swarm instead of its projection on a unit
    vector): the small-gain bound ``|xi_j|^2 <= V_j / mu_j`` depends on it.
    """

    q_index: tuple[int, ...]
    lift: np.ndarray
    decoupled: int | None = None
    scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.scale is not None:
            s = tuple(float(v) for v in self.scale)
            if len(s) != self.n or not all(np.isfinite(v) and v > 0 for v in s):
                raise ParameterError(f"coordinate scale must be {self.n} positive finite numbers; got {self.scale!r}")
            object.__setattr__(self, "scale", s)

    @property
    def n(self) -> int:
        """Dimension of the block's state ``xi``."""
        return int(np.asarray(self.lift).shape[1]) + (self.decoupled is not None)

    def scales(self) -> np.ndarray:
        """The scale of each state of ``xi`` (ones without a scale)."""
        return np.ones(self.n) if self.scale is None else np.asarray(self.scale, dtype=float)

    def xi(self, y: np.ndarray) -> np.ndarray:
        """``xi`` of each row of ``y = q[:, q_index]`` (numpy)."""
        y = np.atleast_2d(y)
        L = np.asarray(self.lift, dtype=float)
        r = y @ L
        out = np.zeros((y.shape[0], self.n))
        lin = [k for k in range(self.n) if k != self.decoupled]
        out[:, lin] = r
        if self.decoupled is not None:
            out[:, self.decoupled] = np.linalg.norm(y - r @ L.T, axis=1)
        return out * self.scales()

    def xi_sym(self, y):
        """``xi`` as a CasADi expression of the column ``y`` (the remainder's norm smoothed at 0 by 1e-300)."""
        import casadi as ca

        L = ca.DM(np.asarray(self.lift, dtype=float))
        r = ca.mtimes(L.T, y)
        parts = [r[k] for k in range(r.numel())]
        if self.decoupled is not None:
            parts.insert(self.decoupled, ca.sqrt(ca.sumsqr(y - ca.mtimes(L, r)) + 1e-300))
        return ca.vertcat(*parts) * ca.DM(self.scales())

    def to_dict(self) -> dict:
        """JSON-ready form (``scale`` only when set, so that unscaled records keep their form)."""
        d = {"q_index": list(self.q_index), "lift": np.asarray(self.lift).tolist(), "decoupled": self.decoupled}
        if self.scale is not None:
            d["scale"] = list(self.scale)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "BlockCoordinates":
        """Inverse of :meth:`to_dict`."""
        dec = d.get("decoupled")
        scale = d.get("scale")
        return cls(tuple(int(i) for i in d["q_index"]), np.asarray(d["lift"], dtype=float),
                   None if dec is None else int(dec), None if scale is None else tuple(scale))


@dataclass(frozen=True)
class BlockContext:
    """What a blocks hook receives: the loop, its offset coordinates at the set, parameters, region."""

    loop: Any
    offsets: Any
    params: np.ndarray
    region_radius: float
    settings: CertifySettings
    fixed: tuple[str, ...] = ()


@dataclass(frozen=True)
class BlockData:
    """The two linear blocks of a loop and how they were obtained.

    Attributes
    ----------
    plant, commander : LinearBlock
        ``commander`` is ``None`` for a one-sampler loop.
    coordinates : dict
        ``{"plant": BlockCoordinates, "commander": BlockCoordinates}``.
    region : dict
        Where the remainder bounds hold: ``radius``, ``norm`` (``"euclidean"``
        or ``"max"``), ``components`` (names of the ``q`` components it
        bounds), ``sublevel_factor`` (the sublevel ``{U <= c}`` lies in the
        region for ``c = radius^2 * min(1, rho)`` when the region bounds both
        blocks, ``radius^2`` when it bounds the plant block only: see
        :func:`~hai_analysis.certify._pipeline.sublevel`), and how the bound was
        obtained (``method``).
    reduction : str
        Which reduction was used (``"dense"`` or the hook's description).
    complete : callable, optional
        ``complete(q, params) -> q``: fills components of ``q`` that depend
        on the reduced ones on the invariant set the certificate is about
        (used to draw consistent states in the verifier and the validator).
    """

    plant: Any
    commander: Any
    coordinates: dict
    region: dict
    reduction: str
    complete: Callable | None = None


@dataclass(frozen=True)
class CertificationProblem:
    """What is certified.

    Attributes
    ----------
    operating_point : OperatingPoint, optional
        ``X*`` and the commander set: a point or a time-varying manifold
        (``X`` a CasADi Function of ``(t, p)``).  Default: an equilibrium found
        by Newton's method from :attr:`guess` (residual reported).
    guess : array_like, optional
        Initial guess ``z`` of the equilibrium search (default: the model's
        first mission, else zero).
    region_radius : float
        Radius of the region on which remainders are bounded (units of the
        offset coordinates; see :class:`BlockData`).
    mode : {"design", "check"}
        ``design`` searches ``V_i`` and derives the certificate's own trigger
        rules; ``check`` keeps the model's trigger functions and reports
        whether Assumption 7 holds with them.
    taus : mapping, optional
        ``{sampler name: tau}``: certify exactly these instead of searching.
    blocks : callable, optional
        Model hook ``blocks(BlockContext) -> BlockData``.
    state_rows : callable, optional
        Model hook ``state_rows(offsets) -> indices``: the components of ``q``
        the certificate is about, whose flow must vanish on the set (checked
        first, before any linearisation).  Default: every component but the
        timers.
    label : str
        What the set is, in words (stated in every result).
    model : dict
        Record that rebuilds the model from data (name, settings, parameters).
    extras : dict
        Model facts stored with the certificate (e.g. an ultimate bound).
    params : mapping, optional
        Parameter overrides.
    fixed : tuple of str
        Names of offset components held at zero: the certificate is about the
        subspace where they vanish, whose invariance the dense construction
        proves (:mod:`hai_analysis.certify._dense_structure`).
    """

    operating_point: Any = None
    guess: Any = None
    region_radius: float = 0.1
    mode: str = "design"
    taus: Mapping[str, float] | None = None
    blocks: Callable[[BlockContext], BlockData] | None = None
    state_rows: Callable | None = None
    label: str = ""
    model: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    params: Mapping[str, float] | None = None
    fixed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ParameterError(f"mode must be one of {MODES}; got {self.mode!r}")
        if not (self.region_radius > 0 and np.isfinite(self.region_radius)):
            raise ParameterError(f"region_radius must be a positive finite number; got {self.region_radius}")
        for k, v in dict(self.taus or {}).items():
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"requested tau of sampler {k!r} must be a positive finite number; got {v!r}")


def equilibrium_of(loop, problem: CertificationProblem, params: np.ndarray):
    """The problem's operating point, or an equilibrium found from its guess (or zero)."""
    from ..loop import find_operating_point

    if problem.operating_point is not None:
        return problem.operating_point
    guess = np.zeros(loop.n_z) if problem.guess is None else np.asarray(problem.guess, dtype=float)
    return find_operating_point(loop, guess, params=params, label=problem.label or "equilibrium found by Newton's method")
