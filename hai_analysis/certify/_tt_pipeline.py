"""``certify_two_timer``: the general pipeline's blocks, joined and certified with two timers.

Steps 1-4 are those of :func:`~hai_analysis.certify.certify` (the set, offsets,
invariance, the two linear blocks with remainder bounds on the region); then
the LMIs of :mod:`._two_timer`, compiled once per grid: the largest common tau by
geometric bisection at the smallest decay rate, the largest decay rate at
that tau, and the ``(tau_p, tau_c)`` front (for each ``tau_p`` of the front
grid, the largest ``tau_c`` by bisection).

The grid is adaptive (:data:`TT_GRID_LEVELS`): each search runs on a coarse grid first and continues on the
finer one only above what the coarse grid certified.  Each grid refines the one before (every cell cut into
``2 x 2``, the diagonals kept), and ``P`` of a coarse certificate, read on the finer grid, satisfies every
claim there: the flow and jump matrices are affine on each coarse triangle, so at a fine vertex they are a
convex combination of the coarse vertex matrices.  So the finer grid's certified taus are at least the
coarse grid's, the coarse result is a sound lower end of the finer search, and a requested tau the coarse
grid certifies needs no fine solve.  (A coarse solve of ``linear_hai`` costs about a sixth of a fine one.)
"""

from __future__ import annotations

import time
import numpy as np

from .._errors import ParameterError
from ._pipeline import prepare_blocks, region_level
from ._problem import CertificationProblem, CertifySettings
from ._sg_certificate import SmallGainCertificate
from .core._status import CertificateStatus
from ._search import Bisection, expanding_search, geometric_bisection, steps_for_precision
from ._tt_certificate import TwoTimerCertificate, system_to_dict
from ._two_timer import TT_SEGMENTS, TwoTimerLMI, TwoTimerSystem

__all__ = ["certify_two_timer", "TT_RATE_FLOOR", "TT_RATE_CEILING", "TT_RATE_STEPS", "TT_GRID_LEVELS"]

#: Decay rate of the tau search and the front, relative to ``max(1, spectral radius of F)``.
TT_RATE_FLOOR = 1e-3
#: Upper end of the decay-rate search, same units.
TT_RATE_CEILING = 2.0
#: The decay-rate search (:func:`~._search.expanding_search`): probes a factor ``TT_RATE_FACTOR`` apart from the
#: rate of the tau search upwards, then ``TT_RATE_STEPS`` bisection steps (the rate to within a factor
#: ``8 ** (1/8) = 1.30``; at a tau near the largest certified, where the rate is near the floor, four solves).
TT_RATE_FACTOR = 8.0
TT_RATE_STEPS = 3
#: Clarabel settings of the decay-rate search: one attempt (a rate whose solve fails is not taken; the rate
#: certified at the lower end stands).
TT_RATE_RETRIES: tuple[dict, ...] = ({},)
#: Segments per timer of the grids tried in order when no grid is given; each refines the one before.
TT_GRID_LEVELS = (TT_SEGMENTS // 2, TT_SEGMENTS)


def grid_of(solution) -> tuple[int, int]:
    """``(N_p, N_c)`` of a certified solution (from the shape of its vertex matrices)."""
    return int(solution.P.shape[0]) - 1, int(solution.P.shape[1]) - 1


class GridLevels:
    """The two-timer LMIs on a sequence of nested grids, each compiled once and reused by every search.

    Parameters
    ----------
    system : TwoTimerSystem
    grids : sequence of (int, int)
        Coarse to fine; each a refinement of the one before (segments multiplied by an integer).
    step : callable
        Called once per solve (progress).
    """

    def __init__(self, system: TwoTimerSystem, grids, step) -> None:
        for (a, b), (c, d) in zip(grids, grids[1:]):
            if c % a or d % b:
                raise ParameterError(f"grid {c}x{d} does not refine {a}x{b}: each grid's segments must be multiples "
                                     "of the one before")
        self.lmis = [TwoTimerLMI(system, tuple(g)) for g in grids]
        self._step = step

    def solve(self, level: int, tau_p: float, tau_c: float, a: float, retries=None):
        """One solve on grid ``level`` (``retries``: Clarabel settings, default the two-timer list)."""
        self._step()
        return self.lmis[level].solve(tau_p, tau_c, a, *(() if retries is None else (retries,)))

    def level_of(self, solution) -> int:
        """The index of the grid a certified solution is on."""
        return [lmi.segments for lmi in self.lmis].index(grid_of(solution))

    def first_certified(self, tau_p: float, tau_c: float, a: float):
        """The solution at ``(tau_p, tau_c, a)`` on the coarsest grid that certifies it (else the finest's)."""
        for level in range(len(self.lmis)):
            sol = self.solve(level, tau_p, tau_c, a)
            if sol.certified:
                break
        return sol

    def largest(self, solve_at, lo: float, hi: float, steps: int, progress=None) -> Bisection:
        """The largest value of ``[lo, hi]`` that certifies, ``solve_at(level, value)``: bisection on the
        coarsest grid, then on each finer grid above the value found (to the same final precision)."""
        found = geometric_bisection(lambda t: solve_at(0, t), lo, hi, steps)
        ratio = (hi / lo) ** (0.5 ** steps)
        for level in range(1, len(self.lmis)):
            if found.at_ceiling:
                break
            if found.value is None:
                found = geometric_bisection(lambda t, k=level: solve_at(k, t), lo, hi, steps)
                continue
            more = steps_for_precision(found.value, hi, ratio)
            if progress is not None:
                progress(0, expect=1 + more)
            found = geometric_bisection(lambda t, k=level: solve_at(k, t), found.value, hi, more,
                                        known=found.solution)
        return found


def certify_two_timer(loop, problem: CertificationProblem | None = None, settings: CertifySettings | None = None, *,
                      segments: tuple[int, int] | None = None, progress=None) -> TwoTimerCertificate:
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
    segments : (int, int), optional
        Grid ``(N_p, N_c)`` of ``P(eta_p, eta_c)``.  Default: the adaptive grid, :data:`TT_GRID_LEVELS` (the
        certificate records the grid it holds on).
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
    grids = [tuple(segments)] if segments is not None else [(k, k) for k in TT_GRID_LEVELS]
    levels = GridLevels(system, grids, step)
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(system.F)))))
    a_min = TT_RATE_FLOOR * scale

    timings = {}
    search = {"tau_hi": float(settings.tau_hi), "tau_at_ceiling": False, "front_at_ceiling": []}
    if taus_req:
        tp, tc = float(taus_req["plant"]), float(taus_req["commander"])
        sol = levels.first_certified(tp, tc, a_min)
        tau_note = "the requested taus"
    else:
        found = levels.largest(lambda k, t: levels.solve(k, t, t, a_min), settings.tau_lo, settings.tau_hi,
                               settings.tau_steps, progress)
        tp = tc = found.value
        sol = found.solution
        search["tau_at_ceiling"] = found.at_ceiling
        tau_note = ("a lower bound: the end of the search bracket, tau_hi; larger taus were not tried"
                    if found.at_ceiling else f"the largest common tau found by {settings.tau_steps} bisection steps")
    region = dict(data.region)
    common = dict(base, region=region, reduction=data.reduction, system=system_to_dict(system),
                  coordinates={k: v.to_dict() for k, v in data.coordinates.items()},
                  timers={s.name: oc.names.index(s.timer) for s in loop.samplers},
                  segments=list(levels.lmis[-1].segments))
    if sol is None or not sol.certified:
        why = sol.reason if sol is not None else "no solve"
        tried = taus_req or {"plant": settings.tau_lo, "commander": settings.tau_lo}
        return TwoTimerCertificate(sol.status if sol is not None else CertificateStatus.NOT_CERTIFIED,
                                   f"two-timer LMIs not certified at tau_p = {tried['plant']:.4g} s, tau_c = "
                                   f"{tried['commander']:.4g} s: {why}", witness={"tried_taus": tried},
                                   timings={"total_s": time.perf_counter() - t0, "solves": count[0]}, **common)
    timings["tau_s"] = time.perf_counter() - t0
    level = levels.level_of(sol)
    best = expanding_search(lambda a: levels.solve(level, tp, tc, a, TT_RATE_RETRIES), a_min, TT_RATE_CEILING * scale,
                            TT_RATE_FACTOR, TT_RATE_STEPS, known=sol).solution
    sol = best if best is not None and best.certified else sol
    front = []
    if settings.front:
        for fp in settings.front_grid:
            if fp > settings.tau_hi:
                continue
            point = levels.largest(lambda k, t, fp=fp: levels.solve(k, fp, t, a_min), settings.tau_lo,
                                   settings.tau_hi, settings.tau_steps, progress)
            if point.value is not None:
                front.append([float(fp), point.value])
                if point.at_ceiling:
                    search["front_at_ceiling"].append(float(fp))
    timings.update(total_s=time.perf_counter() - t0, solves=count[0])
    region["sublevel"] = region_level(region)
    region["sublevel_meaning"] = "U = xi' P(eta_p, eta_c) xi >= |xi|^2, so U <= sublevel implies the state is in the region"
    grid = grid_of(sol)
    tried = " then ".join(f"{a}x{b}" for a, b in (lmi.segments for lmi in levels.lmis[:level + 1]))
    reason = (f"certified relative to {op.label}: one Lyapunov function of both timers, every recomputed margin holds "
              f"at tau_p = {tp:.4g} s, tau_c = {tc:.4g} s ({tau_note}); decay rate {sol.a:.4g}/s; grid "
              f"{grid[0]}x{grid[1]}" + (f" (grids {tried})" if level else ""))
    return TwoTimerCertificate(CertificateStatus.CERTIFIED, reason, taus={"plant": tp, "commander": tc},
                               P=sol.P.tolist(), lam=sol.lam.tolist(), decay_rate=float(sol.a), front=front,
                               margins=sol.margins, timings=timings, search=search, **{**common, "segments": list(grid)})
