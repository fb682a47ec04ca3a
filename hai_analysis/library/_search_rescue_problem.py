"""The certification problem of the paper's example: its manifold and its hooks.

:func:`search_and_rescue_problem` states the set (the forced steady-state
motion, or the reference, :mod:`._search_rescue_manifold`) and supplies two
hooks to the general pipeline (:func:`hai_analysis.certify.certify`):

``state_rows``
    the certificate is about ``xi_p = [x_p, e_m,cohesion]`` and
    ``xi_c = [P - P*, T - T*, e_u]`` on the invariant set ``S1 = 0`` (the
    survivor components of ``e_m`` are driven by the path and read by
    nothing there);
``blocks`` (symmetry reduction, exact)
    on the ring, ``grad cohesion`` is parallel to the radial direction ``d``
    (checked to :data:`PARALLEL_TOL`) and ``x_p' = -k_p x_p + k_p d (R - R*)``;
    so ``x_p = rho d/|d| + x_perp`` with ``x_perp`` an isotropic, decoupled,
    exponentially stable mode.  The plant block's state is ``[rho, s, e_m]``
    where ``s`` stands for ``|x_perp|``; with ``P`` block-diagonal in
    ``(rho, e_m) | s`` every LMI over the 19 orthogonal directions is the same
    one-dimensional inequality, so the small LMI is equivalent to the full
    one.  The cohesion nonlinearity is bounded on ``|x_p|_2 <= r`` by the
    proved Hessian bound :func:`._search_rescue_manifold.cohesion_hessian_bound`
    (tighter than the generic interval bound, which cannot see that relative
    positions are constant on the moving ring).

Without these hooks the general pipeline would linearise the whole loop
(dense blocks, interval bounds); the flow of the example depends on time
through the moving reference, which the dense bound refuses (documented in
``docs/certify.md``).
"""

from __future__ import annotations

from dataclasses import asdict

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError, ParameterError
from ..certify import (BlockCoordinates, BlockData, CertificationProblem, LinearBlock, UncertainInput, linearise,
                       rescale_blocks)
from ._search_rescue import search_and_rescue
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_manifold import (MANIFOLDS, cohesion_hessian_bound, formation_min_distance, manifold, reduction,
                                      residual_ultimate_bound)
from ._search_rescue_params import SearchRescueConfig
from ._swarm_terms import LEGACY_ASSEMBLY

__all__ = ["search_and_rescue_problem", "default_region_radius", "RADIAL_UNITS", "LEGACY_RADIAL", "REGION_RADIUS",
           "REGION_SPACING_FRACTION", "DENSE_REGION_RADIUS", "PARALLEL_TOL", "config_from_record"]

#: Radius (km, Euclidean norm of x_p) of the region on which the cohesion bounds are used.
REGION_RADIUS = 0.1
#: Half-width of the box (max norm of the kept offsets) of the dense construction without hooks: its
#: remainder bounds scale with the box, and at 0.1 the interval bound of the cohesion error row (about 50)
#: is too large for any small gain; at 0.001 it is 0.24 and tau* = 0.519 s is certified.
DENSE_REGION_RADIUS = 1e-3
#: With hooks and no radius given, the region is at most this fraction of the largest radius that keeps
#: neighbours on the ring apart (min distance / sqrt 2): REGION_RADIUS (0.1 km) at the paper's 10 agents,
#: smaller above 30 agents (0.031 km at 100, 0.0031 km at 1,000); 0.1 km lets neighbours coincide from 61.
REGION_SPACING_FRACTION = 0.5
#: Units of the reduced plant (``radial`` of :func:`search_and_rescue_problem`): "mean" divides rho and
#: |x_perp| by sqrt(n_a); on the example's blocks at tau = 0.5 s the product c_p c_c is 0.18 at 10 agents
#: and 0.14 at 100 in "mean" units, 0.67 and 6.6 in "unit" ones (tests/test_certify_radial.py).
RADIAL_UNITS = ("mean", "unit")
#: What a certificate made before the option was made in.
LEGACY_RADIAL = "unit"
#: |grad c - (grad c . d) d| below which the symmetry reduction is used.
PARALLEL_TOL = 1e-10


def default_region_radius(config: SearchRescueConfig, R_star: float) -> float:
    """``min(REGION_RADIUS, REGION_SPACING_FRACTION * d_min / sqrt 2)``, ``d_min`` the ring's spacing at ``R*``.

    On ``|x_p|_2 <= r`` two neighbours are at least ``d_min - sqrt(2) r`` apart, which the proved cohesion
    bound needs to be positive; the default keeps half of ``d_min``.
    """
    return float(min(REGION_RADIUS, REGION_SPACING_FRACTION * formation_min_distance(config, R_star) / np.sqrt(2.0)))


def config_from_record(record: dict) -> SearchRescueConfig:
    """The configuration stored in a certificate's model record."""
    settings = dict(record["settings"])
    settings["survivors"] = tuple(tuple(map(float, s)) for s in settings["survivors"])
    settings.setdefault("assembly", LEGACY_ASSEMBLY)
    return SearchRescueConfig(**settings)


def _record(config: SearchRescueConfig, loop, p, options: dict) -> dict:
    settings = asdict(config)
    settings["survivors"] = [list(s) for s in config.survivors]
    return {"name": "search_and_rescue", "source": "builtin", "settings": settings, "options": options,
            "parameters": dict(zip(loop.params.names, map(float, p)))}


def _ring(n_agents: int) -> np.ndarray:
    theta = 2.0 * np.pi * np.arange(n_agents) / n_agents
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1).ravel()
    return d / np.linalg.norm(d)


def _blocks_hook(config: SearchRescueConfig, op, eq, radial: str = "mean"):
    def blocks(ctx) -> BlockData:
        loop, oc, p, times = ctx.loop, ctx.offsets, ctx.params, ctx.settings.check_times
        n_x = config.n_agents * 2
        X_sym = ca.SX.sym("X", n_x)
        grad = ca.Function("grad_c", [X_sym], [ca.gradient(loop.dynamics.h_a(X_sym, p)[-1], X_sym)])
        g = np.asarray(grad(np.asarray(op.X(times[0], p)).ravel())).ravel()
        red = reduction(loop, oc, config, p, g)
        dh = _ring(config.n_agents)
        if np.linalg.norm(g - (g @ dh) * dh) > PARALLEL_TOL * max(1.0, np.linalg.norm(g)):
            raise ModelDefinitionError("the cohesion gradient is not radial at the manifold; the symmetry reduction "
                                       "does not apply")
        u = np.zeros(n_x)
        u[0] = 1.0
        u -= (u @ dh) * dh
        u /= np.linalg.norm(u)
        n_c = len(red.commander)
        T = np.zeros((n_x + 1 + n_c, 3 + n_c))
        T[:n_x, 0], T[:n_x, 1], T[n_x, 2] = dh, u, 1.0
        T[n_x + 1:, 3:] = np.eye(n_c)
        # A T by 3 + n_c directional derivatives (not the whole Jacobian: the cost does not grow with
        # n_a beyond one evaluation of the flow); T has orthonormal columns, so Ar = T' (A T)
        AT = linearise(oc, p, red, times, directions=T)
        Ar = T.T @ AT
        if np.max(np.abs(AT - T @ Ar)) > PARALLEL_TOL * max(1.0, np.max(np.abs(AT))):
            raise ModelDefinitionError("span{d, x_perp} is not invariant under the linearisation")
        r = float(ctx.region_radius)
        s_min = formation_min_distance(config, eq[2]) - np.sqrt(2.0) * r
        H = cohesion_hessian_bound(loop, config, p, s_min)
        # plant: e_m' = -grad c(X) . x_p'  ->  remainder -(grad c(X) - grad c*) . x_p', |.| <= H r |x_p'|
        Ep = np.zeros((3, 1))
        Ep[2, 0] = 1.0
        plant = LinearBlock("plant", Ar[:3, :3], Ar[:3, 3:], np.diag([1.0, 1.0, 0.0]),
                            ("rho", "s_perp", "e_m_cohesion"),
                            (UncertainInput("gradient remainder", Ep, Ar[:2, :], H * r),), decoupled=(1,))
        # commander: P' reads c(X) - c*  ->  remainder w_c (c - c* - grad c* . x_p), |.| <= (H r / 2) |x_p|
        Ec = np.zeros((n_c, 1))
        Ec[0, 0] = Ar[3, 2]
        Gc = np.zeros((2, n_c + 3))
        Gc[:, n_c:n_c + 2] = np.eye(2)
        commander = LinearBlock("commander", Ar[3:, 3:], Ar[3:, :3], np.diag([1.0] * (n_c - 1) + [0.0]),
                                ("P", "T", "e_u"), (UncertainInput("cohesion remainder", Ec, Gc, H * r / 2.0),))
        lift_p = np.zeros((n_x + 1, 2))
        lift_p[:n_x, 0], lift_p[n_x, 1] = dh, 1.0
        scale = None
        if radial == "mean":     # rho / sqrt(n_a) is the mean radial offset; |x_perp| alike
            c = 1.0 / np.sqrt(config.n_agents)
            scale = (c, c, 1.0)
            plant, commander = rescale_blocks(plant, commander, scale)
        coords = {"plant": BlockCoordinates(red.plant, lift_p, decoupled=1, scale=scale),
                  "commander": BlockCoordinates(red.commander, np.eye(n_c))}
        s = oc.slices
        ns = config.n_survivors
        region = {"radius": r, "norm": "euclidean", "components": [oc.names[i] for i in range(s["x_p"].start,
                                                                                           s["x_p"].stop)],
                  "bounds": "plant block", "method": "proved Hessian bound of the cohesion on the ring "
                  "(cohesion_hessian_bound)", "hessian_bound": H, "min_distance": s_min}
        if scale is not None:
            region["coordinate_scale"] = scale[0]      # |x_p| <= |xi_p| / c
        c_star = float(op.S[-1])

        def complete(q, params):
            """S1 = 0 and the held cohesion S2 consistent with e_m,c and X."""
            q = np.array(q, dtype=float)
            z = np.asarray(oc.from_q(0.0, q, params)).ravel()
            Ya2 = float(loop.evaluate("Ya", 0.0, z, params)[-1])
            q[s["w_p"].start + ns] = q[s["e_m"].start + ns] + Ya2 - c_star
            return q

        return BlockData(plant, commander, coords, region,
                         "symmetry reduction on the ring (rho, |x_perp|, e_m cohesion) on S1 = 0", complete)
    return blocks


def search_and_rescue_problem(config: SearchRescueConfig | None = None, *, manifold_kind: str = "forced",
                              mode: str = "design", params=None, taus=None, region_radius: float | None = None,
                              hooks: bool = True, radial: str = "mean"):
    """The example's loop and its :class:`~hai_analysis.certify.CertificationProblem`.

    Parameters
    ----------
    config : SearchRescueConfig, optional
        ``controller="feedforward"`` for the variant with a model of the reference.
    manifold_kind : {"forced", "reference"}
        ``X*``: the forced steady-state motion, or the reference itself.
    mode : {"design", "check"}
    params : mapping, optional
        Parameter overrides.
    taus : mapping, optional
        ``{"plant": tau_p, "commander": tau_c}`` to certify exactly.
    region_radius : float, optional
        ``r`` of the region: ``|x_p|_2 <= r`` (km) with hooks, the box
        ``|q_k| <= r`` of the kept offsets without; default with hooks
        :func:`default_region_radius` (``REGION_RADIUS``, 0.1, up to about 45
        agents; smaller where that would let neighbours coincide),
        ``DENSE_REGION_RADIUS`` (0.001) without.
    hooks : bool
        Use the symmetry reduction and the proved cohesion bound (``False``:
        the general pipeline's dense blocks with interval bounds).
    radial : {"mean", "unit"}
        Units of the reduced plant's offsets (with hooks): ``"mean"`` (default)
        the mean radial offset of an agent and ``|x_perp| / sqrt(n_a)``, in km
        whatever the swarm's size; ``"unit"`` the projections on unit vectors
        of the whole ``2 n_a``-dimensional offset (the coordinates before this
        option; certificates without the option were made in them).  The
        loop is the same; the small-gain bound is not: in unit coordinates
        the commander's coupling into ``rho`` grows as ``sqrt(n_a)`` and
        ``c_p c_c`` with ``n_a`` (see :data:`RADIAL_UNITS`).

    Returns
    -------
    tuple
        ``(ClosedLoop, CertificationProblem)``.
    """
    if manifold_kind not in MANIFOLDS:
        raise ParameterError(f"manifold must be one of {MANIFOLDS}; got {manifold_kind!r}")
    if radial not in RADIAL_UNITS:
        raise ParameterError(f"radial must be one of {RADIAL_UNITS}; got {radial!r}")
    cfg = config or SearchRescueConfig()
    loop = search_and_rescue(cfg)
    p = loop.param_values(params)
    eq = commander_equilibrium(loop, dict(zip(loop.params.names, p)))
    op = manifold(loop, cfg, manifold_kind, p, eq)
    if region_radius is None:
        region_radius = default_region_radius(cfg, eq[2]) if hooks else DENSE_REGION_RADIUS
    options = {"manifold": manifold_kind, "hooks": bool(hooks), "region_radius": float(region_radius)}
    if hooks:
        options["radial"] = radial
    ns = cfg.n_survivors

    def rows(oc):
        s = oc.slices
        return (list(range(s["x_p"].start, s["x_p"].stop)) + [s["e_m"].start + ns]
                + list(range(s["x_c"].start, s["x_c"].stop)) + list(range(s["e_u"].start, s["e_u"].stop)))

    # without hooks: the same set (the manifold on the invariant subspace S1 = 0), found generically
    fixed = () if hooks else tuple(f"w_p[{k}]" for k in range(ns))
    problem = CertificationProblem(
        operating_point=op, region_radius=region_radius, mode=mode, taus=taus,
        blocks=_blocks_hook(cfg, op, eq, radial) if hooks else None, state_rows=rows if hooks else None, fixed=fixed,
        label=op.label + ("" if hooks else ", on S1 = 0"),
        model=_record(cfg, loop, p, options), params=dict(zip(loop.params.names, p)),
        extras={"residual_bound": residual_ultimate_bound(loop, cfg, p), "controller": cfg.controller,
                "manifold": manifold_kind})
    return loop, problem
