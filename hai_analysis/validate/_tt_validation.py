"""Validation of a two-timer certificate on simulated arcs of the nonlinear model.

The certificate claims ``U(t) <= exp(-a t) U(0)`` for every sampling with plant
intervals in ``(0, tau_p*]`` and commander intervals in ``(0, tau_c*]``, from
``{U <= sublevel}``.  The arcs are those of :func:`validate_certificate`
without the ``trigger`` pattern (the certificate has no trigger rule):

* ``periodic``: each sampler exactly every ``tau_i*``;
* ``random``: per-arc periods uniform in ``[tau_i*/4, tau_i*]``, asynchronous;

each under both jump orders, from initial states drawn in the sublevel set
(:class:`~hai_analysis.validate.CertificateContext`), with the same checks and
tolerances (flow, jump, rate, sandwich, region, dwell, complete), integrated to
:data:`TT_RTOL` (the arcs decay much further than a small-gain validation's).  The
horizon is at least :data:`TT_HORIZON_PERIODS` of the larger tau, so that
every arc holds several samples of each sampler.
"""

from __future__ import annotations

import numpy as np

from .._errors import ParameterError
from ..certify import CertifySettings, problem_blocks
from ..certify import TwoTimerLyapunov
from ..simulate import SimulationSettings, Simulator
from ._cert_loops import CertificateContext, periodic_rules
from ._cert_validation import VALIDATION_HORIZON, VALIDATION_MAX_STEP, run_arcs
from ._validation_report import ValidationReport

__all__ = ["validate_two_timer", "two_timer_context", "TT_PATTERNS", "TT_HORIZON_PERIODS", "TT_RTOL", "TT_ATOL"]

#: Sampling patterns of a two-timer validation.
TT_PATTERNS = ("periodic", "random")
#: The default horizon holds at least this many of the larger certified tau.
TT_HORIZON_PERIODS = 5
#: Integration tolerances of the arcs.  Over ``TT_HORIZON_PERIODS`` long intervals ``U`` falls by 1e-13 and
#: more, where the default ``rtol = 1e-12`` leaves an integration error of a few per cent of ``U`` (measured:
#: with 1e-12 two of six arcs of the example showed ``U`` rising by up to 1 % at ``U / U(0) < 5e-13``).  With
#: ``1e-13, 1e-16`` the example's certificate at 8.51 s (42.6 s arcs) failed the flow check on 2 of 1000 arcs
#: (``U`` rising by 4.8e-4 and 1.5e-4 of itself at ``U / U(0) = 1.3e-12`` and ``2.4e-12``, just above
#: :data:`~._cert_validation.U_RESOLVED`); with ``1e-14, 1e-18`` on none, at 15 % more CPU (75 s against 65 s).
TT_RTOL, TT_ATOL = 1e-14, 1e-18


def two_timer_context(cert, loop=None, problem=None) -> CertificateContext:
    """The :class:`CertificateContext` of a certified two-timer certificate (periodic loop only)."""
    if loop is None:
        from ..library import rebuild

        _spec, loop, problem = rebuild(cert.model, mode=cert.mode)
    if len(loop.samplers) != 2:
        raise ParameterError(f"{loop.name} has {len(loop.samplers)} sampler(s); a two-timer certificate needs two")
    from ..certify import CertificationProblem

    problem = problem or CertificationProblem()
    if loop.fingerprint(problem.params) != cert.fingerprint:
        raise ParameterError("the certificate's fingerprint does not match the model; verify it first")
    settings = CertifySettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in cert.settings.items()})
    p, op, oc, data = problem_blocks(loop, problem, settings, float(cert.region["radius"]))
    periodic = loop.with_triggers(*periodic_rules(loop))
    return CertificateContext(cert, loop, oc, op, p, data, TwoTimerLyapunov.from_certificate(cert), None, periodic)


def validate_two_timer(cert, loop=None, problem=None, *, runs: int = 1000, seed: int = 0,
                       horizon: float | None = None, patterns=TT_PATTERNS, keep_arcs: int = 12,
                       progress=None, parts=None, announce=None) -> ValidationReport:
    """Hold a certified :class:`~hai_analysis.certify.TwoTimerCertificate` against ``runs`` simulated arcs.

    Parameters
    ----------
    cert : TwoTimerCertificate
    loop, problem : ClosedLoop, CertificationProblem, optional
        Default: rebuilt from the certificate's record (built-in models and model files).
    runs : int
        Number of arcs (patterns and jump orders alternate).
    seed : int
        Seed of the initial states and random periods.
    horizon : float, optional
        Simulated time per arc (s); default ``max(VALIDATION_HORIZON, TT_HORIZON_PERIODS * max tau*)``.
    patterns : sequence of str
        Subset of :data:`TT_PATTERNS`.
    keep_arcs : int
        Arcs whose ``U(t)`` is kept for plotting (failures are always kept).
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per arc.
    parts : ArcParts, optional
        Where finished batches of arcs are kept and found again (an interrupted validation resumes).
    announce : callable, optional
        Called once with the cost estimate of the arcs still to simulate, before the first arc.

    Returns
    -------
    ValidationReport
    """
    if not cert.certified:
        raise ParameterError(f"only a certified certificate can be validated; this one records "
                             f"'{cert.status.value}': {cert.reason}")
    unknown = set(patterns) - set(TT_PATTERNS)
    if unknown or not patterns:
        raise ParameterError(f"patterns must be a non-empty subset of {TT_PATTERNS} (a two-timer certificate has "
                             f"no trigger rule); got {tuple(patterns)}")
    if int(runs) != runs or runs < 1:
        raise ParameterError(f"runs must be a positive integer; got {runs}")
    taus0 = {k: float(v) for k, v in cert.taus.items()}
    horizon = float(horizon) if horizon is not None else max(VALIDATION_HORIZON, TT_HORIZON_PERIODS * max(taus0.values()))
    if not (np.isfinite(horizon) and horizon > 0):
        raise ParameterError(f"horizon must be a positive finite number of seconds; got {horizon}")
    c = two_timer_context(cert, loop, problem)
    settings = SimulationSettings(max_step=VALIDATION_MAX_STEP, rtol=TT_RTOL, atol=TT_ATOL)
    sims = {}
    for order, system in enumerate((c.periodic_loop.hybrid, c.periodic_loop.hybrid.with_jump_order((1, 0)))):
        sims[("periodic", order)] = sims[("random", order)] = Simulator(system, settings)
    return run_arcs(c, cert, sims, c.periodic_loop.hybrid.n_x, runs=runs, seed=seed, horizon=horizon,
                    patterns=patterns, keep_arcs=keep_arcs, progress=progress, parts=parts, announce=announce)
