"""Validate any two-sampler certificate on simulated hybrid arcs.

:func:`validate_certificate` draws initial states from the certified region
(``U(q0) <= sublevel``, seeded; states the certificate ties to others are
filled by the model's completion hook), simulates them under sampling
patterns the certificate covers, and checks on every arc the facts the
certificate claims:

``flow``
    ``U`` does not increase along flows (relative tolerance :data:`U_TOL`);
``jump``
    ``U(G(q)) <= U(q)`` at every sample;
``rate``
    ``U(t) <= U(0) exp(-kappa t)`` (the certified exponential rate);
``sandwich``
    ``V_p >= |xi_p|^2`` and ``V_c >= |xi_c|^2`` (the lower bounds, ``P >= I``);
``region``
    the region's norm of its components stays ``<= radius`` along the arc;
``dwell``
    timers ``>= tau_i`` at every sample and ``j <= t / tau_a + 1``;
``complete``
    the arc reached the horizon with finite values.

Patterns: ``"trigger"`` (the certificate's own rule: sample as late as it
permits), ``"periodic"`` (each sampler exactly every ``tau_i*``, so both are
due together and both jump orders are exercised), ``"random"`` (periodic with
per-arc periods drawn uniformly in ``[tau*/4, tau*]``, asynchronous).  The
loop is the model's own blocks re-assembled with these trigger rules
(:func:`~hai_analysis.validate._cert_loops.pattern_loops`).
"""

from __future__ import annotations

import numpy as np

from .._errors import ParameterError
from ..loop import check_dwell_time
from ..simulate import SimulationSettings, Simulator
from ._arc_parts import ARC_BATCH, ArcParts
from ._batched_runs import run_grouped
from ._cert_loops import CertificateContext, context_for
from ._cost import validation_cost
from ._interrupt import check_interrupted, sigint_guard
from ._validation_report import ArcResult, ValidationReport

__all__ = ["validate_certificate", "falsify_certificate", "PATTERNS", "U_TOL", "VALIDATION_HORIZON"]

PATTERNS = ("trigger", "periodic", "random")
#: Relative tolerance of the U checks (the arcs are integrated to rtol 1e-12).
U_TOL = 1e-7
#: Simulated time per arc (s).
VALIDATION_HORIZON = 8.0
#: Smallest random period as a fraction of tau*.
RANDOM_PERIOD_MIN = 0.25
#: Grid spacing of the simulator for validation arcs (s).
VALIDATION_MAX_STEP = 0.02
#: Below ``U_RESOLVED * U(0)`` the arc has converged beyond what its integration resolves, and the flow
#: and jump checks stop (the rate, sandwich and region checks go on).  Measured on 42 s arcs of the
#: example's two-timer certificate, where ``U`` falls to 1e-15 of its start: with rtol 1e-12, ``U`` rose
#: between grid points only below ``U / U(0) = 5e-13``; with rtol 1e-13 only below 1e-15.  Small-gain
#: arcs (8 s) never get there.
U_RESOLVED = 1e-12


def _check_arc(c: CertificateContext, arc: int, pattern: str, order: int, taus: dict, traj) -> ArcResult:
    q = c.q_rows(traj)
    U = c.lyap.U(q)
    resolved = np.minimum(U[1:], U[:-1]) >= U_RESOLVED * U[0]
    same = (traj.j[1:] == traj.j[:-1]) & resolved
    jumped = (traj.j[1:] != traj.j[:-1]) & resolved
    rel = (U[1:] - U[:-1]) / np.maximum(U[:-1], 1e-300)
    flow_worst = float(np.max(rel[same], initial=-np.inf))
    jump_worst = float(np.max(rel[jumped], initial=-np.inf))
    bound = U[0] * np.exp(-c.lyap.kappa * (traj.t - traj.t[0]))
    rate_worst = float(np.max((U - bound) / np.maximum(bound, 1e-300)))
    sand = float(np.min(c.lyap.sandwich_gap(q)))
    norms = c.region_norm(q)
    region = float(np.max(norms) - c.cert.region["radius"])
    dwell = check_dwell_time(traj, *taus.values(), timer_names=c.timers, samplers=tuple(taus))
    margins = {"flow": -flow_worst, "jump": -jump_worst, "rate": -rate_worst, "sandwich": sand,
               "region": -region, "dwell": min(dwell.initial_margin, dwell.worst_margin),
               "complete": 0.0 if traj.success and np.all(np.isfinite(U)) else -np.inf}
    tol = {"flow": -U_TOL, "jump": -U_TOL, "rate": -U_TOL, "sandwich": -U_TOL, "region": 0.0, "dwell": -1e-9,
           "complete": 0.0}
    failed = {k: not (margins[k] >= tol[k]) for k in margins}     # NaN margins fail
    failed["dwell"] |= not dwell.holds
    witness = {}
    for k, bad in failed.items():
        if not bad:
            continue
        if k in ("flow", "jump"):
            i = int(np.argmax(np.where(same if k == "flow" else jumped, rel, -np.inf)))
        elif k == "rate":
            i = int(np.argmax(U - bound))
        elif k == "complete":
            i = traj.t.size - 1
        else:
            i = int(np.argmax(norms)) if k == "region" else 0
        witness[k] = {"t": float(traj.t[i]), "j": int(traj.j[i]), "U": float(U[i]), "z": traj.x[i].tolist()}
    observed = float(np.log(max(U[-1], 1e-300) / U[0]) / (traj.t[-1] - traj.t[0]))
    return ArcResult(arc, pattern, "plant-first" if order == 0 else "commander-first", taus["plant"],
                     taus["commander"], traj.termination.name, traj.n_jumps, float(U[0]), float(U[-1]), observed,
                     margins, failed, witness, traj.t.copy(), U.copy(), traj.sample_t.copy())


def _simulators(c: CertificateContext) -> dict:
    settings = SimulationSettings(max_step=VALIDATION_MAX_STEP)
    sims = {}
    for pattern, loop in (("trigger", c.trigger_loop), ("periodic", c.periodic_loop)):
        sims[(pattern, 0)] = Simulator(loop.hybrid, settings)
        sims[(pattern, 1)] = Simulator(loop.hybrid.with_jump_order((1, 0)), settings)
    sims[("random", 0)], sims[("random", 1)] = sims[("periodic", 0)], sims[("periodic", 1)]
    return sims


def validate_certificate(cert, loop=None, problem=None, *, runs: int = 1000, seed: int = 0,
                         horizon: float = VALIDATION_HORIZON, patterns=PATTERNS, keep_arcs: int = 12,
                         progress=None, parts=None, announce=None) -> ValidationReport:
    """Hold a certified two-sampler certificate against ``runs`` simulated arcs.

    Parameters
    ----------
    cert : SmallGainCertificate
        A certified certificate (of any model).
    loop, problem : ClosedLoop, CertificationProblem, optional
        The model and the problem it was certified under; default: rebuilt
        from the certificate's record (built-in models).
    runs : int
        Number of arcs (patterns and jump orders alternate).
    seed : int
        Seed of the initial states and random periods.
    horizon : float
        Simulated time per arc (s).
    patterns : sequence of str
        Sampling patterns (:data:`PATTERNS`).
    keep_arcs : int
        Arcs whose ``U(t)`` is kept for plotting (failures are always kept).
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per arc
        (:class:`hai_analysis._progress.Progress`).  Default: silent.
    parts : ArcParts, optional
        Where finished batches of arcs are kept and found again
        (:class:`~hai_analysis.validate._arc_parts.ArcParts`): an interrupted
        validation resumes from them and gives the uninterrupted report.
        Default: nothing is kept.
    announce : callable, optional
        Called once with the :class:`~hai_analysis.validate._cost.CostEstimate`
        of the arcs still to simulate, after the set-up and before the first arc.

    Returns
    -------
    ValidationReport
    """
    if not cert.certified:
        raise ParameterError("only a certified certificate can be validated; this one records "
                             f"'{cert.status.value}': {cert.reason}")
    unknown = set(patterns) - set(PATTERNS)
    if unknown or not patterns:
        raise ParameterError(f"patterns must be a non-empty subset of {PATTERNS}; got {patterns}")
    if int(runs) != runs or runs < 1:
        raise ParameterError(f"runs must be a positive integer; got {runs}")
    c = context_for(cert, loop, problem)
    return run_arcs(c, cert, _simulators(c), c.trigger_loop.hybrid.n_x, runs=runs, seed=seed, horizon=horizon,
                    patterns=patterns, keep_arcs=keep_arcs, progress=progress, parts=parts, announce=announce)


def run_arcs(c: CertificateContext, cert, sims: dict, n_x: int, *, runs: int, seed: int, horizon: float, patterns,
             keep_arcs: int, progress=None, parts=None, announce=None) -> ValidationReport:
    """The arcs of a validation, resumable from ``parts``, as a :class:`ValidationReport`.

    Parameters
    ----------
    c : CertificateContext
    cert : certificate
        Its ``taus``, ``operating_point``, ``tau_p_star`` and ``tau_c_star`` are read.
    sims : dict
        ``{(pattern, jump order): Simulator}`` for every pattern used.
    n_x : int
        State dimension (for the cost estimate).
    runs, seed, horizon, patterns, keep_arcs, progress, parts, announce :
        As in :func:`validate_certificate`.
    """
    rng = np.random.default_rng(seed)
    parts = ArcParts(None) if parts is None else parts
    batches = [(first, min(ARC_BATCH, int(runs) - first)) for first in range(0, int(runs), ARC_BATCH)]
    stored = {first: parts.load(first, n, [patterns[a % len(patterns)] for a in range(first, first + n)])
              for first, n in batches}
    if announce is not None:
        done = sum(n for first, n in batches if stored[first] is not None)
        announce(validation_cost(n_x, horizon, VALIDATION_MAX_STEP, runs=int(runs) - done, resumed=done))
    if progress is not None:
        progress(0, expect=int(runs))
    with sigint_guard():
        results = _run_batches(c, cert, sims, rng, parts, batches, stored, patterns, horizon, keep_arcs, progress)
    return ValidationReport(tuple(results), float(c.lyap.kappa), dict(cert.operating_point),
                            float(cert.tau_p_star), float(cert.tau_c_star), horizon, seed)


def _run_batches(c, cert, sims, rng, parts, batches, stored, patterns, horizon, keep_arcs, progress) -> list:
    """The arcs, batch by batch: stored batches replayed (their draws only), the others simulated and saved.

    A batch draws its arcs' periods and initial states in arc order (as one arc at a time
    would), then simulates them with one batched call per simulator (:func:`run_grouped`),
    whose members give exactly the arcs they give alone.
    """
    results = []
    for first, n in batches:
        if stored[first] is not None:          # replay the batch's draws (cheap), keep its stored results
            for arc in range(first, first + n):
                if patterns[arc % len(patterns)] == "random":
                    for _ in cert.taus:
                        rng.uniform(RANDOM_PERIOD_MIN, 1.0)
                c.initial_state(rng)
            results.extend(stored[first])
            if progress is not None:
                progress(n)
            continue
        plan = []                          # the draws, in the order of the serial loop: periods, then z0
        for arc in range(first, first + n):
            pattern = patterns[arc % len(patterns)]
            order = (arc // len(patterns)) % 2
            taus = dict(cert.taus)
            if pattern == "random":
                taus = {k: v * rng.uniform(RANDOM_PERIOD_MIN, 1.0) for k, v in taus.items()}
            plan.append((arc, pattern, order, taus, c.initial_state(rng)))
        trajs = run_grouped([(sims[(pattern, order)], z0, c.params_with(taus))
                             for _arc, pattern, order, taus, z0 in plan], (0.0, horizon))
        check_interrupted()                # an interrupt swallowed by the integrator is not a failed arc
        batch = []
        for (arc, pattern, order, taus, _z0), traj in zip(plan, trajs):
            res = _check_arc(c, arc, pattern, order, taus, traj)
            if arc >= keep_arcs and not any(res.failed.values()):
                res = res.without_series()
            batch.append(res)
            if progress is not None:
                progress()
        parts.save(first, batch)
        results.extend(batch)
    return results


def falsify_certificate(cert, loop=None, problem=None, *, budget: int = 60, seed: int = 0,
                        horizon: float = VALIDATION_HORIZON) -> dict:
    """Try to break the certificate: maximise the worst relative violation of the ``flow`` and ``rate``
    checks over initial directions (on the boundary level of the attraction estimate) and admissible periods.

    A random search over ``budget // 2`` candidates is refined by Nelder–Mead for the rest of the budget.
    The best attempt is reported even when it does not break the certificate.

    Returns
    -------
    dict
        ``{"broken", "violation", "pattern", "taus", "z0", "evaluations"}``
        (``violation > U_TOL`` means broken).
    """
    from scipy.optimize import minimize

    c = context_for(cert, loop, problem)
    sims = _simulators(c)
    rng = np.random.default_rng(seed)
    n_dir = c.n_directions
    best = {"violation": -np.inf, "evaluations": 0}

    def evaluate(v: np.ndarray) -> float:
        direction, fp, fc = v[:-2], 1.0 / (1.0 + np.exp(-v[-2])), 1.0 / (1.0 + np.exp(-v[-1]))
        taus = {"plant": cert.tau_p_star * (RANDOM_PERIOD_MIN + (1 - RANDOM_PERIOD_MIN) * fp),
                "commander": cert.tau_c_star * (RANDOM_PERIOD_MIN + (1 - RANDOM_PERIOD_MIN) * fc)}
        z0 = c.state_from(direction, 1.0)
        traj = sims[("periodic", 0)].run(z0, (0.0, horizon), params=c.params_with(taus))
        check_interrupted()
        res = _check_arc(c, best["evaluations"], "periodic", 0, taus, traj)
        viol = np.inf if res.failed["complete"] else -min(res.margins["flow"], res.margins["rate"])
        best["evaluations"] += 1
        if viol > best["violation"]:
            best.update(violation=float(viol), pattern="periodic", taus=taus, z0=z0.tolist())
        return -viol

    starts = [np.r_[rng.normal(size=n_dir), rng.normal(size=2) * 2] for _ in range(max(1, budget // 2))]
    with sigint_guard():
        scores = [evaluate(v) for v in starts]
        x0 = starts[int(np.argmin(scores))]
        minimize(evaluate, x0, method="Nelder-Mead", options={"maxfev": max(1, budget - len(starts)), "xatol": 1e-3})
    best["broken"] = bool(best["violation"] > U_TOL)
    return best
