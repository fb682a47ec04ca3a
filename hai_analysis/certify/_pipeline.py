"""The general certificate pipeline: any :class:`~hai_analysis.loop.ClosedLoop` -> a certificate.

``certify(loop, problem, settings)``:

1. the set: the problem's operating point or manifold, or an equilibrium
   found by Newton's method (:func:`~hai_analysis.loop.find_operating_point`,
   residual recorded);
2. offset coordinates ``q`` (:func:`~hai_analysis.loop.offset_coordinates`);
3. the two linear blocks with norm-bounded remainders on the region: the
   model's blocks hook, or the dense construction with an interval bound
   (:mod:`hai_analysis.certify._dense`);
4. invariance of the set (the flow of every block state vanishes at
   ``q = 0``; otherwise the failed condition and its witness are reported);
5. one sampler: a linear loop goes through the linear-loop methods
   (:func:`~hai_analysis.certify.certify_linear`, same numbers as a loop file);
   two samplers: timer-dependent LMIs per block and the small gain
   (:mod:`hai_analysis.certify._two_block`), the largest common tau by
   bisection, or the requested taus, and the ``(tau_p, tau_c)`` front;
6. the certificate, with every margin recomputed and stored.

The pipeline never branches on a model's name: models enter through
:class:`~hai_analysis.certify.CertificationProblem` hooks.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from .._errors import CertificateError, ModelDefinitionError, ParameterError
from ._dense import block_indices, dense_blocks
from ._linear_extract import linear_loop_of
from ._problem import BlockContext, CertificationProblem, CertifySettings, equilibrium_of
from ._search import geometric_bisection
from ._sg_certificate import SmallGainCertificate
from .core._status import solver_record
from .core._status import CertificateStatus
from ._two_block import best_block, small_gain, trigger_form

__all__ = ["certify", "equilibrium_of", "sublevel", "region_level", "decay_rate", "prepare_blocks"]


def region_level(region: dict) -> float:
    """``(c r)^2``: ``|xi|^2 <= (c r)^2`` keeps the region's components within ``r``.

    ``c`` is ``region["coordinate_scale"]`` (default 1), the smallest scale of the block
    coordinates on the region's components (:class:`BlockCoordinates`): ``|x| <= |xi| / c``.
    """
    return (float(region["radius"]) * float(region.get("coordinate_scale", 1.0))) ** 2


def sublevel(region: dict, rho: float) -> float:
    """``c`` with ``{U <= c}`` inside the region: ``V_p >= |xi_p|^2`` and ``rho V_c >= rho |xi_c|^2``."""
    r2 = region_level(region)
    return r2 * min(1.0, rho) if region.get("bounds") == "both blocks" else r2


def decay_rate(bp: dict, bc: dict, rho: float) -> float:
    """Certified exponential rate ``kappa`` of ``U = max(V_p, rho V_c)`` (see ``_two_block``)."""
    mu_p = min(np.linalg.eigvalsh(np.asarray(M, float))[0] for M in bp["P"])
    mu_c = min(np.linalg.eigvalsh(np.asarray(M, float))[0] for M in bc["P"])
    return float(min(bp["a"] - bp["beta"] / (mu_c * rho), bc["a"] - bc["beta"] * rho / mu_p))


def _block_record(sol, block, tau_star, coords) -> dict:
    return {"state_names": list(block.state_names), "decoupled": list(block.decoupled),
            "F": block.F, "N": block.N, "J": block.J,
            "uncertain": [{"name": u.name, "E": u.E, "G": u.G, "delta": u.delta} for u in block.uncertain],
            "tau": tau_star, "a": sol.a, "beta": sol.beta, "P": list(sol.P), "lambda": list(sol.lam),
            "trigger": trigger_form(block, sol.P[-1], sol.a, sol.beta, sol.lam), "mu": sol.mu, "nu": sol.nu,
            "coordinates": coords.to_dict()}


def _defect(oc, params, times, rows) -> tuple[float, float, int, float]:
    n_q = len(oc.names)
    worst = (-1.0, float(times[0]), rows[0] if rows else 0, 0.0)
    for t in times:
        f = np.asarray(oc.flow(float(t), np.zeros(n_q), params)).ravel()
        k = max(rows, key=lambda i: abs(f[i])) if rows else 0
        if rows and abs(f[k]) > worst[0]:
            worst = (float(abs(f[k])), float(t), int(k), float(f[k]))
    return worst


def _check_mode(loop, oc, params, t) -> tuple[str, dict] | None:
    """Assumption 7.1 with the model's triggers: ``V_i = 0`` on ``A_p x A_c``; ``None`` if it holds."""
    z = np.asarray(oc.from_q(t, np.zeros(len(oc.names)), params)).ravel()
    vals = {s.V: float(loop.evaluate(s.V, t, z, params)[0]) for s in loop.samplers}
    bad = {k: v for k, v in vals.items() if abs(v) > 1e-12}
    if not bad:
        return None
    listed = ", ".join(f"{k} = {v:.4g}" for k, v in vals.items())
    return (f"check mode with the model's trigger functions: Assumption 7.1 fails, the trigger functions do not "
            f"vanish on the set (at q = 0, t = {t} s: {listed})", {"t": t, "q": "0", **vals})


def certify(loop, problem: CertificationProblem | None = None, settings: CertifySettings | None = None, *,
            progress=None):
    """Certify (or refuse to certify) minimum inter-sample times of any closed loop.

    Parameters
    ----------
    loop : ClosedLoop
        One or two samplers (:attr:`ClosedLoop.samplers`).
    problem : CertificationProblem, optional
        The set, region, mode, requested taus and model hooks; defaults: an
        equilibrium found from zero, dense blocks, region radius 0.1.
    settings : CertifySettings, optional
        Search settings (:class:`CertifySettings` defaults).
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per small-gain
        solve of the tau bisection (or of the requested taus) and per point
        of the front (each point's ``tau_c`` by its own bisection); one step for a one-sampler loop
        (:class:`hai_analysis._progress.Progress`).  Default: silent.

    Returns
    -------
    SmallGainCertificate or Certificate
        A two-sampler loop gives a :class:`SmallGainCertificate` (positive or
        negative, with the failed condition and its witness); a one-sampler
        linear loop gives the linear-loop :class:`Certificate`.

    Raises
    ------
    ParameterError
        Misuse (requested taus for samplers the loop does not have, ...).

    Examples
    --------
    >>> from hai_analysis.library import tabuada_loop
    >>> cert = certify(tabuada_loop(), settings=CertifySettings(linear_method="closed-form"))
    >>> cert.status.name, round(cert.taus["plant"], 4)
    ('CERTIFIED', 0.1619)
    """
    problem = problem or CertificationProblem()
    settings = settings or CertifySettings()
    taus_req = dict(problem.taus or {})
    unknown = set(taus_req) - set(loop.samplers.names)
    if unknown:
        raise ParameterError(f"requested tau for sampler(s) {sorted(unknown)}; {loop.name} has "
                             f"{', '.join(loop.samplers.names)}")
    if taus_req and set(taus_req) != set(loop.samplers.names):
        raise ParameterError(f"give a tau for every sampler ({', '.join(loop.samplers.names)}) or none")
    if progress is not None:
        two = len(loop.samplers) > 1
        progress(0, expect=(1 if taus_req or not two else 2 + settings.tau_steps)
                 + (len(settings.front_grid) if two and settings.front else 0))
    t0 = time.perf_counter()
    prep = prepare_blocks(loop, problem, settings, t0)
    if isinstance(prep, SmallGainCertificate):
        return prep
    base, data, oc, p, op = prep
    if data.commander is None:
        if problem.mode == "check":
            return SmallGainCertificate(
                CertificateStatus.NOT_CERTIFIED,
                "check mode for a one-sampler loop: the linear-loop certificates cover inter-sample intervals in "
                "(0, tau*], and the model's own trigger may wait longer; use design mode (sample at most tau* "
                "after the previous sample)", timings={"total_s": time.perf_counter() - t0}, **base)
        cert = _one_sampler(loop, oc, op, p, data, problem, settings, base["model"])
        if progress is not None:
            progress()
        return cert
    return _two_samplers(loop, data, problem, settings, base, taus_req, t0, oc, p, progress)


def prepare_blocks(loop, problem: CertificationProblem, settings: CertifySettings, t0: float):
    """Steps 1-4 of :func:`certify`: the set, offsets, invariance and the two linear blocks.

    Returns
    -------
    SmallGainCertificate or tuple
        A negative certificate (the set is not invariant, no blocks, check mode fails), or
        ``(base, data, oc, p, op)``: the record every certificate of the loop carries, the
        :class:`BlockData`, the offset coordinates, the parameter vector and the operating point.
    """
    p = loop.param_values(problem.params)
    op = equilibrium_of(loop, problem, p)
    from ..loop import offset_coordinates

    oc = offset_coordinates(loop, op)
    model = dict(problem.model) or {"name": loop.name, "source": "python",
                                    "parameters": dict(zip(loop.params.names, map(float, p)))}
    base = dict(model=model, fingerprint=loop.fingerprint(p), mode=problem.mode, extras=dict(problem.extras),
                operating_point={"label": op.label, "residual": None if not np.isfinite(op.residual) else op.residual,
                                 "time_varying": not isinstance(op.X, (list, tuple, np.ndarray))},
                settings=asdict(settings), solver=solver_record())

    def negative(status, reason, witness=None, **kw):
        return SmallGainCertificate(status, reason, witness=witness, timings={"total_s": time.perf_counter() - t0},
                                    **base, **kw)

    if problem.state_rows:
        rows = list(problem.state_rows(oc))
    elif problem.blocks is None:
        from ._dense_structure import dense_structure

        try:
            rows = list(dense_structure(loop, oc, p, problem.fixed).kept)
        except CertificateError as exc:
            return negative(CertificateStatus.NOT_CERTIFIED, f"no linear blocks for this loop: {exc}")
    else:
        rows = [i for v in block_indices(oc).values() for i in v]
    worst, t_w, k_w, f_w = _defect(oc, p, settings.check_times, rows)
    if worst > settings.defect_tol:
        return negative(CertificateStatus.NOT_CERTIFIED,
                        f"the set is not invariant: at q = 0 (x = 0, e = 0), t = {t_w} s the flow of "
                        f"{oc.names[k_w]} is {f_w:.4g} != 0, so it cannot be asymptotically stable (choose the "
                        f"motion the loop actually follows, or change the controller)",
                        witness={"t": t_w, "q": "0", "component": oc.names[k_w], "flow": f_w})
    ctx = BlockContext(loop, oc, p, problem.region_radius, settings, tuple(problem.fixed))
    try:
        data = (problem.blocks or dense_blocks)(ctx)
    except (CertificateError, ModelDefinitionError) as exc:
        return negative(CertificateStatus.NOT_CERTIFIED, f"no linear blocks for this loop: {exc}")
    if problem.mode == "check":
        fail = _check_mode(loop, oc, p, settings.check_times[min(1, len(settings.check_times) - 1)])
        if fail is not None:
            return negative(CertificateStatus.NOT_CERTIFIED, fail[0], witness=fail[1])
    return base, data, oc, p, op


def _one_sampler(loop, oc, op, p, data, problem, settings, model):
    from .linear._certify import certify_linear

    delta = data.plant.uncertain[0].delta if data.plant.uncertain else 0.0
    if delta > 0:
        raise CertificateError(f"{loop.name}: one-sampler loops are certified by the linear-loop methods, and this "
                               f"one is nonlinear on the region (remainder bound {delta:.3g}); not supported yet")
    lin = linear_loop_of(loop, op, p, data.plant)
    tau = (problem.taus or {}).get("plant")
    cert = certify_linear(lin, method=settings.linear_method, tau=tau)
    from dataclasses import replace

    return replace(cert, model={**model, "fingerprint": loop.fingerprint(p), "sampler_tau": loop.samplers["plant"].tau})


def _two_samplers(loop, data, problem, settings, base, taus_req, t0, oc, p, progress=None):
    plant, cmd = data.plant, data.commander
    cache: dict = {}

    def step():
        if progress is not None:
            progress()

    def solve(block, tau):
        key = (block.name, round(float(tau), 12))
        if key not in cache:
            cache[key] = best_block(block, tau, rates=settings.rates, segments=settings.segments)
        return cache[key]

    def pair(tp, tc):
        sp, sc = solve(plant, tp), solve(cmd, tc)
        return sp, sc, small_gain(sp, sc)

    def counted(tp, tc):
        step()
        return pair(tp, tc)

    def holds(candidate) -> bool:
        return candidate[2].status is CertificateStatus.CERTIFIED

    search = {"tau_hi": float(settings.tau_hi), "tau_at_ceiling": False, "front_at_ceiling": []}
    if taus_req:
        tps, tcs = float(taus_req["plant"]), float(taus_req["commander"])
        sp, sc, sg = counted(tps, tcs)
    else:
        found = geometric_bisection(lambda t: counted(t, t), settings.tau_lo, settings.tau_hi, settings.tau_steps,
                                    holds)
        sp, sc, sg = found.solution
        tps = tcs = found.value
        search["tau_at_ceiling"] = found.at_ceiling
    front = []
    if settings.front and sg.status is CertificateStatus.CERTIFIED:
        for tp in settings.front_grid:                  # tau_c of each point by its own bisection
            if tp <= settings.tau_hi:
                point = geometric_bisection(lambda tc, tp=tp: pair(tp, tc), settings.tau_lo, settings.tau_hi,
                                            settings.tau_steps, holds)
                if point.value is not None:
                    front.append([float(tp), point.value])
                    if point.at_ceiling:
                        search["front_at_ceiling"].append(float(tp))
            step()
    timings = {"total_s": time.perf_counter() - t0, "solves": len(cache)}
    region = dict(data.region)
    if sg.status is not CertificateStatus.CERTIFIED:
        witness = {"requested_taus": taus_req or None, "tried_tau": None if taus_req else settings.tau_lo}
        return SmallGainCertificate(sg.status, sg.reason, region=region, timings=timings, witness=witness,
                                    reduction=data.reduction, **base)
    check = {}
    if problem.mode == "check":
        from ._check_mode import s_lemma, trigger_quadratic_form

        for smp, sol, block in ((loop.samplers["plant"], sp, plant), (loop.samplers["commander"], sc, cmd)):
            try:
                Q = trigger_quadratic_form(loop, oc, p, smp, data.coordinates[smp.name],
                                           settings.check_times[0])
            except CertificateError as exc:
                return SmallGainCertificate(CertificateStatus.NOT_CERTIFIED, f"check mode: {exc}", region=region,
                                            timings=timings, reduction=data.reduction, **base)
            ok, s_val, lam = s_lemma(trigger_form(block, sol.P[-1], sol.a, sol.beta, sol.lam), Q)
            check[smp.name] = {"Q": Q, "s": s_val, "lambda_max": lam}
            if not ok:
                return SmallGainCertificate(
                    CertificateStatus.NOT_CERTIFIED,
                    f"check mode: the {smp.name} sampler's own trigger lets the flow continue after tau where the "
                    f"certificate's inequality fails (best S-lemma multiplier s = {s_val:.4g} leaves "
                    f"lambda_max(Gamma + s Q) = {lam:.3g} > 0)", region=region, timings=timings,
                    witness={"sampler": smp.name, "s": s_val, "lambda_max": lam}, reduction=data.reduction, **base)
    region["sublevel"] = sublevel(region, sg.rho)
    region["sublevel_meaning"] = "U = max(V_p, rho V_c) <= sublevel implies the state is in the region"
    blocks = {"plant": _block_record(sp, plant, tps, data.coordinates["plant"]),
              "commander": _block_record(sc, cmd, tcs, data.coordinates["commander"])}
    for name, rec in check.items():
        blocks[name]["check"] = rec
    kappa = decay_rate(blocks["plant"], blocks["commander"], sg.rho)
    reason = (f"certified relative to {base['operating_point']['label']}: both blocks' LMIs hold with recomputed "
              f"margins and {sg.reason}")
    return SmallGainCertificate(CertificateStatus.CERTIFIED, reason, region=region,
                                taus={"plant": tps, "commander": tcs}, blocks=blocks, reduction=data.reduction,
                                small_gain={"c_p": sg.c_p, "c_c": sg.c_c, "rho": sg.rho, "product": sg.product,
                                            "kappa": kappa},
                                front=front, margins=sp.margins + sc.margins + sg.margins, timings=timings,
                                search=search, **base)
