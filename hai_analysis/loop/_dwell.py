"""Dwell-time facts of the asynchronous sampling scheme (proof of Theorem 1).

Each sampler waits at least ``tau_i`` between its own samples, so any three
consecutive jumps span at least ``min(tau_p, tau_c)``; with
``tau_a = min(tau_p, tau_c) / 2`` the paper concludes (its eq. for the
quasi-dwell time) that every pair of points ``(s, i), (t, j)`` of a
solution's hybrid time domain satisfies ``j - i <= (t - s) / tau_a + 1``.

**Correction.**  That pairwise bound is false when both samplers jump at the
same instant: two successive jumps at one ``t`` give ``j - i = 2`` with
``t - s = 0``.  From "any three consecutive jumps span at least
``2 tau_a``" follows ``j - i <= (t - s) / tau_a + 2`` for every pair, and,
for solutions starting with both timers at zero (no sampler can fire before
its ``tau_i``), the bound the proof actually uses,
``j <= (t - t_0) / tau_a + 1`` from the initial point.  :func:`check_dwell_time`
checks the timers at every jump, the bound from the initial point and the
corrected pairwise bound, and reports the paper's pairwise margin as
information.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DwellTimeCheck", "check_dwell_time", "loop_dwell_time"]

#: Slack allowed for event location in time (s).
TIME_TOL = 1e-9


@dataclass(frozen=True)
class DwellTimeCheck:
    """Result of :func:`check_dwell_time`.

    Attributes
    ----------
    holds : bool
        Timers, the initial-point bound and the corrected pairwise bound hold.
    min_timer_at_jump : dict
        Smallest timer value at a jump of each sampler (must be ``>= tau_i``).
    initial_margin : float
        ``min over jumps k of (t_k - t_0) / tau_a + 1 - k`` (must be ``>= 0``).
    worst_margin : float
        Corrected pairwise bound: ``min over jumps a <= b of
        (t_b - t_a) / tau_a + 2 - (b - a + 1)`` (must be ``>= 0``).
    paper_pairwise_margin : float
        The same with the paper's ``+ 1``; negative whenever both samplers
        jump at one instant (information, see the module docstring).
    witness : tuple or None
        ``(t_a, t_b, number of jumps)`` of the worst pair when a bound fails.
    """

    holds: bool
    min_timer_at_jump: dict
    initial_margin: float
    worst_margin: float
    paper_pairwise_margin: float
    witness: tuple | None


def check_dwell_time(traj, *taus: float, timer_names=("eta_p", "eta_c"),
                     samplers=("plant", "commander")) -> DwellTimeCheck:
    """Check timers at jumps and the bound ``j <= t / tau_a + 1`` on an arc.

    Parameters
    ----------
    traj : HybridTrajectory
        A simulated arc of a loop with one or two samplers.
    *taus : float
        Minimum inter-sample times used in the run, one per sampler in the
        order of ``samplers`` (``tau_p, tau_c`` for the paper's loop).
    timer_names, samplers : tuple of str
        Names of the timer states and of the jump components, in the same order.

    Returns
    -------
    DwellTimeCheck
    """
    if not taus or len(taus) > len(samplers):
        raise ValueError(f"give one tau per sampler ({len(samplers)} at most); got {len(taus)}")
    tau_a = min(taus) / 2.0
    holds = True
    mins = {}
    for name, timer, tau in zip(samplers, timer_names, taus):
        idx = traj.state_names.index(timer)
        sel = traj.sample_component == traj.component_names.index(name)
        before = traj.sample_x_before[sel, idx] if np.any(sel) else np.array([np.inf])
        mins[name] = float(before.min())
        holds &= bool(mins[name] >= tau - TIME_TOL)
    times = np.asarray(traj.sample_t, dtype=float)
    t0 = float(traj.t[0]) if traj.t.size else 0.0
    k = np.arange(1, times.size + 1)
    initial = float(np.min((times - t0) / tau_a + 1 - k)) if times.size else np.inf
    worst, witness = np.inf, None                     # pairs of jumps a <= b, b - a + 1 jumps
    for lag in range(0, times.size):
        margins = (times[lag:] - times[: times.size - lag]) / tau_a + 2 - (lag + 1)
        m = int(np.argmin(margins))
        if margins[m] < worst:
            worst, witness = float(margins[m]), (float(times[m]), float(times[m + lag]), lag + 1)
    tol = TIME_TOL / tau_a
    ok = initial >= -tol and worst >= -tol
    return DwellTimeCheck(bool(holds and ok), mins, initial, float(worst), float(worst - 1.0),
                          None if ok else witness)


def loop_dwell_time(loop, traj, params=None) -> DwellTimeCheck:
    """:func:`check_dwell_time` with the samplers, timers and taus read from ``loop.samplers``."""
    taus = loop.taus(params)
    return check_dwell_time(traj, *taus.values(), timer_names=tuple(s.timer for s in loop.samplers),
                            samplers=tuple(taus))
