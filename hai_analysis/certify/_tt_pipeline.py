"""``certify_two_timer``: the general pipeline's blocks, joined and certified with two timers.

Steps 1-4 are those of :func:`~hai_analysis.certify.certify` (the set, offsets,
invariance, the two linear blocks with remainder bounds on the region); then
the LMIs of :mod:`._two_timer`, compiled once: the largest common tau by
geometric bisection at the smallest decay rate, the largest decay rate at
that tau, and the ``(tau_p, tau_c)`` front (for each ``tau_p`` of the front
grid, the largest ``tau_c`` by bisection).
"""

from __future__ import annotations

import time
import numpy as np

from .._errors import ParameterError
from ._pipeline import prepare_blocks, region_level
from ._problem import CertificationProblem, CertifySettings
from ._sg_certificate import SmallGainCertificate
from .core._status import CertificateStatus
from ._search import geometric_bisection
from ._tt_certificate import TwoTimerCertificate, system_to_dict
from ._two_timer import TT_SEGMENTS, TwoTimerLMI, TwoTimerSystem

__all__ = ["certify_two_timer", "TT_RATE_FLOOR", "TT_RATE_CEILING", "TT_RATE_STEPS"]

#: Decay rate of the tau search and the front, relative to ``max(1, spectral radius of F)``.
TT_RATE_FLOOR = 1e-3
#: Upper end of the decay-rate search, same units.
TT_RATE_CEILING = 2.0
#: Geometric bisection steps of the decay-rate search.
TT_RATE_STEPS = 8


def certify_two_timer(loop, problem: CertificationProblem | None = None, settings: CertifySettings | None = None, *,
                      segments: tuple[int, int] = (TT_SEGMENTS, TT_SEGMENTS), progress=None) -> TwoTimerCertificate:
    """Certify the maximum inter-sample intervals of a two-sampler loop with one two-timer Lyapunov function.

    Parameters
    ----------
    loop : ClosedLoop
        A loop with two samplers (``plant`` and ``commander``).
    problem : CertificationProblem, optional
        As for :func:`~hai_analysis.certify.certify` (design mode only: the claim is about sampling
        intervals, not the model's trigger rules).
    settings : CertifySettings, optional
        ``tau_lo``, ``tau_hi``, ``tau_steps`` (the bisection), ``front`` and ``front_grid``.
    segments : (int, int)
        Grid ``(N_p, N_c)`` of ``P(eta_p, eta_c)``.
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per SDP solve.

    Returns
    -------
    TwoTimerCertificate
        Certified: every sampling with plant intervals in ``(0, tau_p*]`` and commander intervals in
        ``(0, tau_c*]`` converges exponentially in the sublevel set (see :mod:`._two_timer`); otherwise
        the reason.

    Raises
    ------
    ParameterError
        A loop without two samplers, check mode, or requested taus for unknown samplers.
    """
    problem = problem or CertificationProblem()
    settings = settings or CertifySettings()
    if len(loop.samplers) != 2:
        raise ParameterError(f"{loop.name} has {len(loop.samplers)} sampler(s); the two-timer certificate is for "
                             "two-sampler loops (one sampler: the linear-loop methods, e.g. --method lifted)")
    if problem.mode != "design":
        raise ParameterError("the two-timer certificate is a claim about sampling intervals in (0, tau], not about "
                             "the model's own trigger rules: use design mode (or the small-gain certificate in check "
                             "mode)")
    taus_req = dict(problem.taus or {})
    if taus_req and set(taus_req) != set(loop.samplers.names):
        raise ParameterError(f"give a tau for every sampler ({', '.join(loop.samplers.names)}) or none")
    count = [0]

    def step():
        count[0] += 1
        if progress is not None:
            progress()

    if progress is not None:
        progress(0, expect=2 + settings.tau_steps + TT_RATE_STEPS
                 + (len(settings.front_grid) * (2 + settings.tau_steps) if settings.front else 0))
    t0 = time.perf_counter()
    prep = prepare_blocks(loop, problem, settings, t0)
    if isinstance(prep, SmallGainCertificate):
        fields = {k: getattr(prep, k) for k in ("status", "reason", "model", "fingerprint", "operating_point",
                                                  "mode", "extras", "witness", "settings", "solver", "timings")}
        return TwoTimerCertificate(**fields)
    base, data, oc, p, op = prep
    system = TwoTimerSystem.from_blocks(data.plant, data.commander)
    lmi = TwoTimerLMI(system, segments)
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(system.F)))))
    a_min = TT_RATE_FLOOR * scale

    def at(tp, tc, a=a_min):
        step()
        return lmi.solve(tp, tc, a)

    timings = {}
    search = {"tau_hi": float(settings.tau_hi), "tau_at_ceiling": False, "front_at_ceiling": []}
    if taus_req:
        tp, tc = float(taus_req["plant"]), float(taus_req["commander"])
        sol = at(tp, tc)
        tau_note = "the requested taus"
    else:
        found = geometric_bisection(lambda t: at(t, t), settings.tau_lo, settings.tau_hi, settings.tau_steps)
        tp = tc = found.value
        sol = found.solution
        search["tau_at_ceiling"] = found.at_ceiling
        tau_note = ("a lower bound: the end of the search bracket, tau_hi; larger taus were not tried"
                    if found.at_ceiling else f"the largest common tau found by {settings.tau_steps} bisection steps")
    region = dict(data.region)
    common = dict(base, region=region, reduction=data.reduction, system=system_to_dict(system),
                  coordinates={k: v.to_dict() for k, v in data.coordinates.items()},
                  timers={s.name: oc.names.index(s.timer) for s in loop.samplers}, segments=list(lmi.segments))
    if sol is None or not sol.certified:
        why = sol.reason if sol is not None else "no solve"
        tried = taus_req or {"plant": settings.tau_lo, "commander": settings.tau_lo}
        return TwoTimerCertificate(sol.status if sol is not None else CertificateStatus.NOT_CERTIFIED,
                                   f"two-timer LMIs not certified at tau_p = {tried['plant']:.4g} s, tau_c = "
                                   f"{tried['commander']:.4g} s: {why}", witness={"tried_taus": tried},
                                   timings={"total_s": time.perf_counter() - t0, "solves": count[0]}, **common)
    timings["tau_s"] = time.perf_counter() - t0
    a_hi = TT_RATE_CEILING * scale
    best = geometric_bisection(lambda a: at(tp, tc, a), a_min, a_hi, TT_RATE_STEPS).solution
    sol = best if best is not None and best.certified else sol
    front = []
    if settings.front:
        for fp in settings.front_grid:
            if fp > settings.tau_hi:
                continue
            point = geometric_bisection(lambda t, fp=fp: at(fp, t), settings.tau_lo, settings.tau_hi,
                                        settings.tau_steps)
            if point.value is not None:
                front.append([float(fp), point.value])
                if point.at_ceiling:
                    search["front_at_ceiling"].append(float(fp))
    timings.update(total_s=time.perf_counter() - t0, solves=count[0])
    region["sublevel"] = region_level(region)
    region["sublevel_meaning"] = "U = xi' P(eta_p, eta_c) xi >= |xi|^2, so U <= sublevel implies the state is in the region"
    reason = (f"certified relative to {op.label}: one Lyapunov function of both timers, every recomputed margin holds "
              f"at tau_p = {tp:.4g} s, tau_c = {tc:.4g} s ({tau_note}); decay rate {sol.a:.4g}/s")
    return TwoTimerCertificate(CertificateStatus.CERTIFIED, reason, taus={"plant": tp, "commander": tc},
                               P=sol.P.tolist(), lam=sol.lam.tolist(), decay_rate=float(sol.a), front=front,
                               margins=sol.margins, timings=timings, search=search, **common)
