"""``--method auto`` for two samplers: small gain first, the two-timer method when small gain does not certify.

The two-timer certificate is never weaker in what it can reach (one Lyapunov function of both timers, no
gain products; on every model of ``benchmarks/two_timer_table.md`` its ``tau*`` is 4-8 times the small
gain's), but its search costs minutes (``linear_hai``: 143 s CPU with the default bracket, against 25 s), so
it runs only where small gain gives no certificate: a model that either method certifies is certified by
default, and the certificate lists each method with its outcome (``methods_tried``).  Running both always and
keeping the stronger is the engine issue's goal once the two-timer search is fast (its acceptance 5).

The two-timer method is left out, with the reason recorded, in check mode (its claim is about sampling
intervals, not the model's trigger rules).
"""

from __future__ import annotations

import time
from dataclasses import replace

from ._pipeline import certify
from ._problem import CertificationProblem, CertifySettings
from ._tt_pipeline import certify_two_timer

__all__ = ["certify_auto", "AUTO_METHODS"]

#: The two-sampler methods in the order ``certify_auto`` tries them.
AUTO_METHODS = ("small-gain", "two-timer")


def _record(method: str, cert, seconds: float | None, reason: str | None = None) -> dict:
    status = cert.status.value if cert is not None else "not tried"
    taus = dict(cert.taus) if cert is not None and cert.certified else None
    if reason is None:
        reason = "" if cert is None or cert.certified else cert.reason
    return {"method": method, "status": status, "taus": taus, "reason": reason, "seconds": seconds}


def certify_auto(loop, problem: CertificationProblem | None = None, settings: CertifySettings | None = None, *,
                 progress=None):
    """Certify a two-sampler loop by small gain, and by the two-timer method where small gain does not certify.

    Parameters
    ----------
    loop, problem, settings, progress
        As for :func:`~hai_analysis.certify.certify`.

    Returns
    -------
    SmallGainCertificate or TwoTimerCertificate
        The small-gain certificate when it certifies; else the two-timer certificate when that certifies; else
        the small-gain outcome.  Its ``methods_tried`` lists both methods with their outcomes.

    Raises
    ------
    ParameterError
        For a loop without two samplers (one sampler: :func:`~hai_analysis.certify.certify_linear`).
    """
    from .._errors import ParameterError

    if len(loop.samplers) != 2:
        raise ParameterError(f"certify_auto is for two samplers; {loop.name} has {len(loop.samplers)}: use "
                             "certify (one sampler: the lifted method by default)")
    problem = problem or CertificationProblem()
    settings = settings or CertifySettings()
    t0 = time.process_time()
    sg = certify(loop, problem, settings, progress=progress)
    tried = [_record("small-gain", sg, time.process_time() - t0)]
    if sg.certified:
        tried.append(_record("two-timer", None, None, "small gain certified; --method two-timer may certify "
                                                      "larger taus (its search takes minutes)"))
        return replace(sg, methods_tried=tried)
    if problem.mode != "design":
        tried.append(_record("two-timer", None, None, "does not apply in check mode (its claim is about sampling "
                                                      "intervals, not the model's trigger rules)"))
        return replace(sg, methods_tried=tried)
    t1 = time.process_time()
    tt = certify_two_timer(loop, problem, settings, progress=progress)
    tried.append(_record("two-timer", tt, time.process_time() - t1))
    return replace(tt if tt.certified else sg, methods_tried=tried)
