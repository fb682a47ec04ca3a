"""Certificates for the paper's example: two blocks, each with its sampler, by small gain.

:func:`certify_search_and_rescue` states the manifold, checks it is invariant
(the reference itself is not, for the proportional controller: the failed
condition and its witness are reported), linearises the loop at it with
CasADi Jacobians (:mod:`hai_analysis.certify._linearise`), bounds the
cohesion nonlinearity on a region ``|x_p|_2 <= r`` by a proved Hessian bound,
and runs the two-block LMI search (:mod:`hai_analysis.certify._two_block`).

Symmetry reduction (exact): on the ring, ``grad cohesion`` is parallel to
the radial direction ``d`` (checked to :data:`PARALLEL_TOL`), and
``x_p' = -k_p x_p + k_p d (R - R*)``; so ``x_p = rho d/|d| + x_perp`` with
``x_perp`` an isotropic, decoupled, exponentially stable mode.  The
certificate's plant state is ``[rho, s, e_m]`` where ``s`` stands for
``|x_perp|``; with ``P`` block-diagonal in ``(rho, e_m) | s`` every LMI over
the 19 orthogonal directions is the same one-dimensional inequality, so the
small LMI is equivalent to the full one (the verifier rechecks the lifted,
full-size matrices).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import asdict

import casadi as ca
import cvxpy
import numpy as np

from .._errors import ModelDefinitionError, ParameterError
from ..certify._linearise import linearise, manifold_defect
from ..certify._sg_certificate import SmallGainCertificate
from ..certify._status import CertificateStatus
from ..certify._two_block import (LinearBlock, UncertainInput, best_block, small_gain, trigger_form)
from ..loop import offset_coordinates
from ._search_rescue import search_and_rescue
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_manifold import (cohesion_hessian_bound, formation_min_distance, manifold, reduction,
                                      residual_ultimate_bound)
from ._search_rescue_params import SearchRescueConfig

__all__ = ["certify_search_and_rescue", "model_fingerprint", "example_blocks", "REGION_RADIUS", "CHECK_TIMES"]

#: Radius (km, Euclidean norm of x_p) of the region on which the cohesion bounds are used.
REGION_RADIUS = 0.1
#: Instants at which invariance and time-invariance of the linearisation are checked (s).
CHECK_TIMES = (0.0, 3.7, 11.3, 29.9)
#: Largest flow at q = 0 for a manifold to count as invariant.
DEFECT_TOL = 1e-9
#: |grad c - (grad c . d) d| below which the symmetry reduction is used.
PARALLEL_TOL = 1e-10
#: Decay rates tried per block (times the block's spectral scale).
RATES = (0.01, 0.03, 0.1, 0.3, 1.0)
#: Common-tau bisection: bracket [TAU_LO, TAU_HI] and number of steps.
TAU_LO, TAU_HI, TAU_STEPS = 0.05, 8.0, 8
#: tau grid of the trade-off front (s).
FRONT_GRID = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)


def model_fingerprint(loop) -> str:
    """SHA-256 of the compiled flow, jump, guard and output Functions and the parameter defaults."""
    h = loop.hybrid
    funs = [h.flow, h.flow_margin, h.outputs] + [f for jc in h.jumps for f in (jc.guard, jc.jump_map)]
    text = "".join(f.serialize() for f in funs) + repr(tuple(h.param_names)) + repr(np.asarray(h.param_values).tolist())
    return hashlib.sha256(text.encode()).hexdigest()


def _model_record(config: SearchRescueConfig, params: np.ndarray, loop) -> dict:
    settings = {k: v for k, v in asdict(config).items()}
    settings["survivors"] = [list(s) for s in config.survivors]
    return {"name": "search_and_rescue", "settings": settings,
            "parameters": dict(zip(loop.params.names, map(float, params)))}


def example_blocks(config: SearchRescueConfig, manifold_kind: str, params, region_radius: float = REGION_RADIUS):
    """Reduced two-block data of the example on ``manifold_kind``.

    Returns
    -------
    dict
        ``loop``, ``oc``, ``op``, ``equilibrium``, ``blocks`` (plant, commander),
        ``basis`` (lift of ``[rho, s]`` to ``x_p``), ``region``, ``defect`` (value, t, flow).
    """
    loop = search_and_rescue(config)
    p = loop.param_values(params)
    eq = commander_equilibrium(loop, dict(zip(loop.params.names, p)))
    op = manifold(loop, config, manifold_kind, p, eq)
    oc = offset_coordinates(loop, op)
    n_x = config.n_agents * 2
    X_sym = ca.SX.sym("X", n_x)
    grad = ca.Function("grad_c", [X_sym], [ca.jacobian(loop.dynamics.h_a(X_sym, p)[-1], X_sym)])
    g = np.asarray(grad(np.asarray(op.X(CHECK_TIMES[0], p)).ravel())).ravel()
    red = reduction(loop, oc, config, p, g)
    out = {"loop": loop, "oc": oc, "op": op, "equilibrium": eq, "params": p}
    out["defect"] = manifold_defect(oc, p, CHECK_TIMES, rows=red.plant + red.commander)
    if out["defect"][0] > DEFECT_TOL:
        return out
    A = linearise(oc, p, red, CHECK_TIMES)
    theta = 2.0 * np.pi * np.arange(config.n_agents) / config.n_agents
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1).ravel()
    dh = d / np.linalg.norm(d)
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
    Ar = T.T @ A @ T
    if np.max(np.abs(A @ T - T @ Ar)) > PARALLEL_TOL * max(1.0, np.max(np.abs(A))):
        raise ModelDefinitionError("span{d, x_perp} is not invariant under the linearisation")
    r = float(region_radius)
    s_min = formation_min_distance(config, eq[2]) - np.sqrt(2.0) * r
    H = cohesion_hessian_bound(loop, config, p, s_min)
    # plant: e_m' = -grad c(X) . x_p'  ->  remainder -(grad c(X) - grad c*) . x_p', |.| <= H r |x_p'|
    Ep = np.zeros((3, 1))
    Ep[2, 0] = 1.0
    plant = LinearBlock("plant", Ar[:3, :3], Ar[:3, 3:], np.diag([1.0, 1.0, 0.0]), ("rho", "s_perp", "e_m_cohesion"),
                        (UncertainInput("gradient remainder", Ep, Ar[:2, :], H * r),), decoupled=(1,))
    # commander: P' reads c(X) - c*  ->  remainder w_c (c - c* - grad c* . x_p), |.| <= (H r / 2) |x_p|
    Ec = np.zeros((n_c, 1))
    Ec[0, 0] = Ar[3, 2]
    Gc = np.zeros((2, n_c + 3))
    Gc[:, n_c:n_c + 2] = np.eye(2)
    commander = LinearBlock("commander", Ar[3:, 3:], Ar[3:, :3], np.diag([1.0] * (n_c - 1) + [0.0]),
                            ("P", "T", "e_u"), (UncertainInput("cohesion remainder", Ec, Gc, H * r / 2.0),))
    out.update(blocks=(plant, commander), basis=T, A=A,
               region={"radius": r, "norm": "euclidean norm of x_p", "hessian_bound": H, "min_distance": s_min})
    return out


def _block_record(sol, block, tau_star) -> dict:
    return {"state_names": list(block.state_names), "decoupled": list(block.decoupled),
            "F": block.F, "N": block.N, "J": block.J,
            "uncertain": [{"name": u.name, "E": u.E, "G": u.G, "delta": u.delta} for u in block.uncertain],
            "tau": tau_star, "a": sol.a, "beta": sol.beta, "P": list(sol.P), "lambda": list(sol.lam),
            "trigger": trigger_form(block, sol.P[-1], sol.a, sol.beta, sol.lam), "mu": sol.mu, "nu": sol.nu}


def _paper_triggers_at_manifold(ctx) -> tuple[str, dict]:
    """Check mode with the paper's V_p, V_c: both must vanish on A_p x A_c; they do not."""
    loop, oc, p = ctx["loop"], ctx["oc"], ctx["params"]
    n_q = len(oc.names)
    z = np.asarray(oc.from_q(CHECK_TIMES[1], np.zeros(n_q), p)).ravel()
    Vp, Vc = (float(loop.evaluate(k, CHECK_TIMES[1], z, p)[0]) for k in ("V_p", "V_c"))
    reason = (f"check mode with the paper's trigger functions: Assumption 7.1 fails, V_p and V_c are not zero on "
              f"A_p x A_c (at q = 0, t = {CHECK_TIMES[1]} s: V_p = {Vp:.4g}, V_c = {Vc:.4g}; V_c is centred at "
              f"Yc = commander_target, not at Yc* = {loop.evaluate('Yc', CHECK_TIMES[1], z, p)[0]:.4f})")
    return reason, {"t": CHECK_TIMES[1], "q": "0", "V_p": Vp, "V_c": Vc}


def certify_search_and_rescue(config: SearchRescueConfig | None = None, *, manifold_kind: str = "forced",
                              mode: str = "design", tau_p: float | None = None, tau_c: float | None = None,
                              params=None, region_radius: float = REGION_RADIUS, front: bool = True,
                              ) -> SmallGainCertificate:
    """Certify (or refuse to certify) the example relative to a named manifold.

    Parameters
    ----------
    config : SearchRescueConfig, optional
        The example's configuration (``controller="feedforward"`` for the variant
        with a model of the reference).
    manifold_kind : {"forced", "reference"}
        ``X*``: the forced steady-state motion, or the reference itself.
    mode : {"design", "check"}
        ``design``: search ``V_i`` and derive the trigger forms ``Gamma_i``;
        ``check``: verify the paper's own trigger functions.
    tau_p, tau_c : float, optional
        Requested minimum inter-sample times; certify exactly these.  Without
        them the largest common ``tau = tau_p = tau_c`` is searched.
    params : mapping, optional
        Parameter overrides.
    region_radius : float
        ``r`` of the region ``|x_p|_2 <= r`` (km).
    front : bool
        Also compute the trade-off front of ``(tau_p, tau_c)``.

    Returns
    -------
    SmallGainCertificate
    """
    if mode not in ("design", "check"):
        raise ParameterError(f"mode must be 'design' or 'check'; got {mode!r}")
    if (tau_p is None) != (tau_c is None):
        raise ParameterError("give both tau_p and tau_c, or neither")
    for v in (tau_p, tau_c):
        if v is not None and not v > 0:
            raise ParameterError(f"tau values must be positive; got {v}")
    cfg = config or SearchRescueConfig()
    t0 = time.perf_counter()
    ctx = example_blocks(cfg, manifold_kind, params, region_radius)
    loop, p = ctx["loop"], ctx["params"]
    base = dict(model=_model_record(cfg, p, loop), fingerprint=model_fingerprint(loop),
                manifold={"kind": manifold_kind, "label": ctx["op"].label, "controller": cfg.controller},
                mode=mode, residual_bound=residual_ultimate_bound(loop, cfg, p),
                solver={"name": "CLARABEL", "cvxpy": cvxpy.__version__})
    defect, t_w, f_w = ctx["defect"]
    if defect > DEFECT_TOL:
        k = int(np.argmax(np.abs(f_w)))
        return SmallGainCertificate(
            CertificateStatus.NOT_CERTIFIED,
            f"the manifold is not invariant: at q = 0 (x_p = 0, e = 0), t = {t_w} s the flow of "
            f"{ctx['oc'].names[k]} is {f_w[k]:.4g} != 0, so A_p x A_c cannot be asymptotically stable; the agents "
            "never converge to the moving reference under the proportional controller (use the forced motion, or "
            "controller='feedforward')", witness={"t": t_w, "q": "0", "component": ctx["oc"].names[k],
                                                 "flow": float(f_w[k])},
            timings={"total_s": time.perf_counter() - t0}, **base)
    if mode == "check":
        reason, witness = _paper_triggers_at_manifold(ctx)
        return SmallGainCertificate(CertificateStatus.NOT_CERTIFIED, reason, witness=witness,
                                    timings={"total_s": time.perf_counter() - t0}, **base)
    plant, cmd = ctx["blocks"]
    cache: dict = {}

    def solve(block, tau):
        key = (block.name, round(float(tau), 12))
        if key not in cache:
            cache[key] = best_block(block, tau, rates=RATES)
        return cache[key]

    def pair(tp, tc):
        sp, sc = solve(plant, tp), solve(cmd, tc)
        return sp, sc, small_gain(sp, sc)

    if tau_p is not None:
        sp, sc, sg = pair(tau_p, tau_c)
        tps, tcs = tau_p, tau_c
    else:
        lo, hi, best = 0.0, TAU_LO, None
        sp, sc, sg = pair(hi, hi)
        if sg.status is CertificateStatus.CERTIFIED:
            best, lo, hi = (sp, sc, sg), TAU_LO, TAU_HI
            for _ in range(TAU_STEPS):
                mid = np.sqrt(lo * hi)
                cand = pair(mid, mid)
                if cand[2].status is CertificateStatus.CERTIFIED:
                    best, lo = cand, mid
                else:
                    hi = mid
        if best is None:
            sp, sc, sg = pair(TAU_LO, TAU_LO)
        else:
            sp, sc, sg = best
        tps = tcs = lo if best is not None else None
    fr = []
    if front and sg.status is CertificateStatus.CERTIFIED:
        for tp in FRONT_GRID:
            ok = [tc for tc in FRONT_GRID if small_gain(solve(plant, tp), solve(cmd, tc)).status
                  is CertificateStatus.CERTIFIED]
            if ok:
                fr.append([tp, max(ok)])
    timings = {"total_s": time.perf_counter() - t0, "solves": len(cache)}
    if sg.status is not CertificateStatus.CERTIFIED:
        witness = {"requested_tau_p": tau_p, "requested_tau_c": tau_c, "tried_tau": TAU_LO if tau_p is None else None}
        return SmallGainCertificate(sg.status, sg.reason, region=ctx["region"], timings=timings, witness=witness, **base)
    sublevel = float(ctx["region"]["radius"] ** 2)         # V_p >= |x_p|^2, so {U <= r^2} lies in the region
    region = {**ctx["region"], "sublevel": sublevel,
              "sublevel_meaning": "U = max(V_p, rho V_c) <= sublevel implies |x_p|_2 <= radius"}
    blocks = {"plant": _block_record(sp, plant, tps), "commander": _block_record(sc, cmd, tcs),
              "basis": ctx["basis"]}
    reason = (f"certified relative to {ctx['op'].label}: both blocks' LMIs hold with recomputed margins and "
              f"{sg.reason}")
    return SmallGainCertificate(CertificateStatus.CERTIFIED, reason, region=region, tau_p_star=tps, tau_c_star=tcs,
                                blocks=blocks, small_gain={"c_p": sg.c_p, "c_c": sg.c_c, "rho": sg.rho,
                                                           "product": sg.product},
                                front=fr, margins=sp.margins + sc.margins + sg.margins, timings=timings, **base)
