"""Verification of a two-timer certificate without the SDP solver.

1. the model's fingerprint;
2. the joined system recomputed from the model by the same construction as
   the pipeline (the problem's blocks hook, or the dense blocks) and compared
   with the stored one; the block coordinates and timers likewise;
3. the grid: shape, the exact structural zeros the jump claims on the axes
   and the decoupled states need;
4. every claim of :func:`~hai_analysis.certify._two_timer.two_timer_claims`
   (the list the search solved) recomputed with numpy eigenvalues from the
   *recomputed* system, and proved on the exact rational matrices of the stored
   floats at every size (``N / tau`` formed exactly; the verified Cholesky test
   of :mod:`~hai_analysis.certify.core`);
5. the attraction estimate ``sublevel <= r^2`` (``P >= I`` gives ``U >= |xi|^2``);
6. falsification on the nonlinear model: ``U' + a U <= 0`` at random states of the attraction estimate
   (:mod:`~hai_analysis.certify._tt_falsify`).

A negative outcome is reproduced by running the search again.
"""

from __future__ import annotations

import numpy as np

from ._pipeline import region_level
from ._problem import CertificationProblem, CertifySettings
from ._tt_certificate import TwoTimerCertificate
from ._tt_falsify import falsify_two_timer
from ._two_timer import TT_SEGMENTS, TwoTimerSystem, structural_defects, two_timer_margins, two_timer_proofs
from .core import VerificationReport
from ._verify_common import (MATRIX_TOL, check as _check, close as _close, exact_check, start_checks, stated_margins_check,
                             stated_region_check)

__all__ = ["verify_two_timer"]


def _same_system(stored: TwoTimerSystem, fresh: TwoTimerSystem) -> str | None:
    """Why the stored joined system is not the model's, or None."""
    if not _close(stored.F, fresh.F):
        return "F differs"
    if len(stored.E) != len(fresh.E) or not all(_close(a, b) for a, b in zip(stored.E, fresh.E)):
        return "the remainder inputs E differ"
    if not all(_close(a, b) for a, b in zip(stored.G, fresh.G)):
        return "the remainder bounds' G differ"
    if not all(d >= f * (1 - MATRIX_TOL) for d, f in zip(stored.delta, fresh.delta)):
        return "a stored remainder bound delta is smaller than the model's"
    if not (np.array_equal(stored.J_p, fresh.J_p) and np.array_equal(stored.J_c, fresh.J_c)):
        return "the resets J_p, J_c differ"
    if stored.decoupled != fresh.decoupled or stored.n_plant != fresh.n_plant:
        return "the decoupled states or the block split differ"
    return None


def verify_two_timer(cert: TwoTimerCertificate, loop, problem: CertificationProblem | None = None,
                     settings: CertifySettings | None = None, *, seed: int = 0) -> VerificationReport:
    """Recheck a :class:`TwoTimerCertificate` against ``loop`` without the SDP solver (module docstring).

    Parameters
    ----------
    cert : TwoTimerCertificate
    loop : ClosedLoop
    problem : CertificationProblem, optional
        The problem it was certified under (the model's hooks).
    settings : CertifySettings, optional
        Default: the settings stored in the certificate.
    seed : int
        Seed of the falsification search.

    Returns
    -------
    VerificationReport
        ``accepted`` only when every check passes; every failure names its check.
    """
    from ._dense import problem_blocks
    from ._tt_pipeline import certify_two_timer

    problem, settings, checks = start_checks(cert, loop, problem, settings)
    if not checks[0].passed:
        return VerificationReport(tuple(checks))
    if not cert.certified:
        from dataclasses import replace

        again = certify_two_timer(loop, problem, replace(settings, front=False),
                                  segments=tuple(cert.segments) if cert.segments else (TT_SEGMENTS, TT_SEGMENTS))
        same = again.status is cert.status and again.reason == cert.reason
        checks.append(_check("negative outcome reproduced", same,
                             f"recomputed: {again.status.value}: {again.reason}", cert.witness))
        return VerificationReport(tuple(checks))
    radius = float(cert.region["radius"])
    checks.append(_check("region radius as stated by the problem", radius == float(problem.region_radius),
                         f"stored radius {radius:g}, problem radius {problem.region_radius:g}"))
    _p, _op, oc, data = problem_blocks(loop, problem, settings, radius)
    fresh = TwoTimerSystem.from_blocks(data.plant, data.commander)
    stored = cert.joined_system()
    why = _same_system(stored, fresh)
    checks.append(_check("joined system matches the model", why is None,
                         "F, E, G, delta, resets recomputed from the model agree" if why is None else why))
    coords_ok = all(cert.coordinates.get(k) == v.to_dict() for k, v in data.coordinates.items())
    timers_ok = cert.timers == {s.name: oc.names.index(s.timer) for s in loop.samplers}
    checks.append(_check("block coordinates and timers match the model", coords_ok and timers_ok,
                         "q indices, lifts and timer indices agree" if coords_ok and timers_ok
                         else "stored coordinates or timer indices differ from the model's"))
    P = np.asarray(cert.P, float)
    lam = np.asarray(cert.lam, float)
    n_p, n_c = cert.segments
    shape_ok = P.shape == (n_p + 1, n_c + 1, fresh.n, fresh.n) and lam.shape[0] == 2 * n_p * n_c
    checks.append(_check("Lyapunov grid shape", shape_ok, f"P {P.shape}, lambda {lam.shape}, grid {n_p}x{n_c}"))
    if not shape_ok or why is not None:
        return VerificationReport(tuple(checks))
    defects = structural_defects(fresh, P)
    checks.append(_check("structural zeros exact", not defects, "; ".join(defects) or
                         "kept/reset blocks on the axes and decoupled cross terms are exactly 0"))
    tp, tc, a = float(cert.taus["plant"]), float(cert.taus["commander"]), float(cert.decay_rate)
    margins = two_timer_margins(fresh, P, tp, tc, a, lam)
    checks.append(stated_margins_check(cert.margins, margins))
    bad = [m for m in margins if not m.ok]
    checks.append(_check("matrix inequalities (eigenvalues)", not bad,
                         f"{len(margins)} inequalities; smallest margin {min(m.value - m.required for m in margins):.3e}"
                         if not bad else f"'{bad[0].name}' has lambda_min {bad[0].value:.3e} <= {bad[0].required:.3e}",
                         None if not bad else {"inequality": bad[0].name, "eigenvalue": bad[0].value}))
    checks.append(exact_check("", two_timer_proofs(fresh, P, tp, tc, a, lam)))
    checks.append(stated_region_check(cert.region, data.region))
    level, allowed = float(cert.region["sublevel"]), region_level({**data.region, "radius": radius})
    checks.append(_check("region of attraction estimate inside the region", level <= allowed * (1 + 1e-12),
                         f"{{U <= {level:.4g}}} must lie in the region: U >= |xi|^2 needs level <= {allowed:.4g}"))
    checks.append(_check("decay rate positive", a > 0, f"a = {a:.4g}/s"))
    checks.append(falsify_two_timer(cert, oc, _p, data, settings, np.random.default_rng(seed)))
    return VerificationReport(tuple(checks))
