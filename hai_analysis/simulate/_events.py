"""Location of the crossing of the event function ``psi`` in one grid interval.

Given a grid interval ``[ta, tb]`` with ``psi(ta) < 0 <= psi(tb)``, both
locators return a point ``(t*, x*)`` on the exact flow (integrated from a
point of the arc, never an interpolated state; at most a final step shorter
than :data:`TAYLOR_SPAN` is taken by Taylor expansion) with ``psi(t*) >= 0``
and the crossing within ``event_tol`` before ``t*``:

``"reintegrate"`` (:func:`locate_reintegrate`, the reference)
    Safeguarded Illinois (regula falsi) on ``psi`` of the exact flow: each
    iterate re-integrates from ``ta``, 6–16 integrations per event, until the
    bracket is ``event_tol`` wide; the right end is the event point.

``"dense"`` (:func:`locate_dense`, the default)
    Brent's method on ``psi`` of the cubic Hermite interpolant of the state
    (values and flows at ``ta`` and ``tb``; no integration), then one
    integration from ``ta`` to the interpolant's crossing and Newton
    corrections ``t -= psi / (dpsi/dt)`` of the exact ``psi``; a correction
    shorter than :data:`TAYLOR_SPAN` moves the state by ``step * f`` (exact
    to rounding), a longer one integrates.  The point is accepted when
    ``psi >= 0`` and the linearised crossing lies within ``event_tol``
    before it.  When the correction does not settle in :data:`NEWTON_STEPS`
    steps (a kink of a min/max guard at the crossing, ``dpsi/dt <= 0``, a
    non-finite value), the reference iteration finishes on the tightest
    bracket found on the exact flow.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ._settings import EVENT_LOCATIONS

__all__ = ["EVENT_LOCATIONS", "EventCalls", "locate_dense", "locate_reintegrate", "time_tolerance"]

#: Event location keeps a bracket no narrower than this many ulps of ``t``.
TIME_ULPS = 8
#: Illinois iteration: a step is "slow" when the bracket did not halve in two rounds.
_BRACKET_SHRINK = 0.5
#: Illinois rounds that did not halve the bracket before bisection takes over.
_MAX_SLOW_ROUNDS = 3
#: Bound on location iterations (bisection alone needs ~log2(max_step/event_tol)).
_MAX_LOCATE_ITERATIONS = 200
#: Exact-flow Newton corrections of the dense locator before the fallback.
NEWTON_STEPS = 3
#: The dense locator aims this fraction of event_tol past the linearised crossing,
#: so that rounding leaves the target on the ``psi >= 0`` side.
_TARGET_OFFSET = 0.25
#: Time tolerance of the interpolant's crossing, as a fraction of event_tol.
_INTERPOLANT_TOL = 0.25
#: Newton steps at most this long (s) move the state by its first-order Taylor
#: expansion, whose error ``step**2 / 2 * |x''|`` is then below rounding.
TAYLOR_SPAN = 1e-9
#: Machine epsilon (Brent's relative tolerance).
_EPS = float(np.finfo(float).eps)

#: ``point(ta, tau, xa) -> (x, psi)``: exact flow from ``(ta, xa)`` for ``tau``.
PointFlow = Callable[[float, float, np.ndarray], tuple[np.ndarray, float]]


class EventCalls:
    """What the dense locator evaluates, bound to one parameter vector.

    Parameters
    ----------
    point : callable
        ``(ta, tau, xa) -> (x, psi)`` on the exact flow.
    flow : callable
        ``(t, x) -> f``.
    psi_rate : callable
        ``(t, x) -> (psi, dpsi/dt, f)``.
    psi_hermite : callable
        ``(theta, ta, h, xa, fa, xb, fb) -> psi`` on the Hermite interpolant.
    """

    __slots__ = ("point", "flow", "psi_rate", "psi_hermite")

    def __init__(self, point: PointFlow, flow: Callable, psi_rate: Callable, psi_hermite: Callable) -> None:
        self.point, self.flow, self.psi_rate, self.psi_hermite = point, flow, psi_rate, psi_hermite


def time_tolerance(event_tol: float, ta: float, tb: float) -> float:
    """``event_tol``, but no less than :data:`TIME_ULPS` ulps of the times involved."""
    return max(event_tol, TIME_ULPS * np.spacing(max(abs(ta), abs(tb), 1.0)))


def _illinois(
    evaluate: Callable[[float], tuple[float, object]],
    lo: float, f_lo: float, hi: float, f_hi: float, hi_payload: object, tol: float,
) -> tuple[float, float, float, object]:
    """Shrink ``[lo, hi]`` (``f < 0`` at lo, ``>= 0`` at hi) to width ``tol``.

    ``evaluate(m) -> (f_m, payload)``; a non-finite ``f_m`` counts as "past
    the crossing".  Returns ``(lo, f_lo, hi, payload at hi)``.
    """
    last_side, widths, slow = 0, [np.inf, np.inf], 0
    for _ in range(_MAX_LOCATE_ITERATIONS):
        width = hi - lo
        if width <= tol:
            break
        m = lo + width / 2
        slow += width > _BRACKET_SHRINK * widths[-2]
        # kinks of min/max guards defeat regula falsi: after a few slow
        # rounds, plain bisection (at most log2(max_step / event_tol) calls)
        if slow < _MAX_SLOW_ROUNDS and f_hi != f_lo and np.isfinite(f_hi - f_lo) and width <= _BRACKET_SHRINK * widths[-2]:
            # Illinois step, kept tol/2 inside the bracket (a zero at an end
            # then closes the bracket in one more evaluation)
            m = hi - f_hi * width / (f_hi - f_lo)
        m = min(max(m, lo + tol / 2), hi - tol / 2)
        widths = [widths[-1], width]
        f_m, payload = evaluate(m)
        if not np.isfinite(f_m) or f_m >= 0:
            hi, f_hi, hi_payload = m, (f_m if np.isfinite(f_m) else f_hi), payload
            if last_side == 1:
                f_lo /= 2
            last_side = 1
        else:
            lo, f_lo = m, f_m
            if last_side == -1:
                f_hi /= 2
            last_side = -1
    return lo, f_lo, hi, hi_payload


def locate_reintegrate(
    point: PointFlow, event_tol: float,
    ta: float, xa: np.ndarray, psi_a: float, tb: float, xb: np.ndarray, psi_b: float,
) -> tuple[float, np.ndarray]:
    """Reference locator: Illinois on the exact flow, re-integrating from ``(ta, xa)``.

    Returns
    -------
    (float, numpy.ndarray)
        The right end of the final bracket and the state there.
    """
    tol = time_tolerance(event_tol, ta, tb)

    def evaluate(m: float) -> tuple[float, np.ndarray]:
        x_m, f_m = point(ta, m, xa)
        return f_m, x_m

    _, _, hi, x_hi = _illinois(evaluate, 0.0, psi_a, tb - ta, psi_b, xb, tol)
    return ta + hi, x_hi


def _brent(fun: Callable[[float], float], a: float, fa: float, b: float, fb: float, xtol: float) -> float:
    """Brent-Dekker root of ``fun`` in ``[a, b]`` (``fa < 0 <= fb``) to ``xtol``.

    Inverse quadratic interpolation and secant steps, safeguarded by
    bisection, so a kink of a min/max guard costs a few bisections only.
    Returns ``nan`` if ``fun`` returns a non-finite value.
    """
    if fb == 0:
        return b
    c, fc, d = a, fa, b - a
    e = d
    for _ in range(_MAX_LOCATE_ITERATIONS):
        if (fb > 0) == (fc > 0):
            c, fc, d = a, fa, b - a
            e = d
        if abs(fc) < abs(fb):
            a, b, c, fa, fb, fc = b, c, b, fb, fc, fb
        tol1 = 2 * _EPS * abs(b) + 0.5 * xtol
        xm = 0.5 * (c - b)
        if abs(xm) <= tol1 or fb == 0:
            return b
        if abs(e) >= tol1 and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                p, q = 2 * xm * s, 1 - s
            else:
                q, r = fa / fc, fb / fc
                p = s * (2 * xm * q * (q - r) - (b - a) * (r - 1))
                q = (q - 1) * (r - 1) * (s - 1)
            q = -q if p > 0 else q
            p = abs(p)
            if 2 * p < min(3 * xm * q - abs(tol1 * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = xm
        else:
            d = e = xm
        a, fa = b, fb
        b += d if abs(d) > tol1 else (tol1 if xm > 0 else -tol1)
        fb = fun(b)
        if not np.isfinite(fb):
            return np.nan
    return b


def locate_dense(
    calls: EventCalls, event_tol: float,
    ta: float, xa: np.ndarray, psi_a: float, tb: float, xb: np.ndarray, psi_b: float,
) -> tuple[float, np.ndarray]:
    """Dense-output locator: Hermite crossing, one integration, Newton check (see the module).

    Returns
    -------
    (float, numpy.ndarray)
        The event time and the state there (``psi >= 0``).
    """
    h = tb - ta
    tol = time_tolerance(event_tol, ta, tb)
    fa, fb = calls.flow(ta, xa), calls.flow(tb, xb)
    theta = np.nan
    if np.all(np.isfinite(fa)) and np.all(np.isfinite(fb)):
        theta = _brent(lambda th: calls.psi_hermite(th, ta, h, xa, fa, xb, fb), 0.0, psi_a, 1.0, psi_b,
                       _INTERPOLANT_TOL * tol / h)
    # exact flow: the bracket [lo, hi] of points known on the arc
    lo, x_lo, f_lo, hi, x_hi, f_hi = ta, xa, psi_a, tb, xb, psi_b
    if not np.isfinite(theta):
        return locate_reintegrate(calls.point, event_tol, lo, x_lo, f_lo, hi, x_hi, f_hi)
    t1 = min(max(ta + theta * h + _TARGET_OFFSET * tol, lo + _TARGET_OFFSET * tol), hi)
    x1, _ = calls.point(ta, t1 - ta, xa)
    for _ in range(NEWTON_STEPS):
        if not np.all(np.isfinite(x1)):
            break
        psi1, rate1, f1 = calls.psi_rate(t1, x1)
        if not (np.isfinite(psi1) and np.isfinite(rate1)):
            break
        if psi1 >= 0:
            if rate1 > 0 and psi1 <= tol * rate1:  # the linearised crossing is within tol before t1
                return t1, x1
            hi, x_hi, f_hi = t1, x1, psi1
        else:
            lo, x_lo, f_lo = t1, x1, psi1
        if rate1 <= 0:
            break
        t2 = t1 - psi1 / rate1 + _TARGET_OFFSET * tol
        if not lo < t2 <= hi:
            break
        step = t2 - t1
        # a step this short is exact to rounding by Taylor; longer ones are integrated
        x1 = x1 + step * f1 if abs(step) <= TAYLOR_SPAN else calls.point(t1, step, x1)[0]
        t1 = t2
    if hi - lo <= tol:  # e.g. a timer expiring exactly at tb: the bracket is already closed
        return hi, x_hi
    return locate_reintegrate(calls.point, event_tol, lo, x_lo, min(f_lo, 0.0), hi, x_hi, f_hi)
