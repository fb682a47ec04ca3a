"""Validate a linear-loop certificate (closed-form, tight or lifted method) on simulated arcs.

The certified claim of both methods is stability for **every** sampling
sequence with inter-sample intervals in ``(0, tau*]``; the arcs therefore use
periodic sampling at ``tau*`` and random periods in ``[tau*/4, tau*]``
(``hai_analysis.library.classical_etc_loop`` with ``sigma = 0``), from
seeded random initial states on the unit sphere.  On every arc:

* tight method: ``U = xi' P(min(eta, tau)) xi`` must not increase along flows
  or at samples, must satisfy ``U >= |xi|^2`` (``P_k >= I``) and
  ``U(t) <= U(0) exp(-kappa t)`` with ``kappa = 1 / max_k lambda_max(P_k)``
  (the flow LMI asks ``dP/deta + F'P + PF <= -I``);
* closed form: ``U = x'Px + gamma phi(eta) |e|^2`` with
  ``phi' = -2 L phi - gamma (phi^2 + 1)``, ``phi(0) = inf`` (integrated as
  ``psi = 1/phi``), must not increase along flows or at samples, and
  ``U >= lambda_min(P) |x|^2``; no rate is claimed (``rate`` margin ``+inf``);
* lifted: the claim is about the sampled state, so ``U = V(x(t_k))`` of the
  held sample ``x(t_k) = x + e`` (constant between samples, ``V = x_b'P x_b``
  in the stored coordinates x = S x_b, every factor of S): it must not increase at samples,
  ``U >= lambda_min(P) |x_b(t_k)|^2``, and ``U(t) <= U(0) exp(-eps (t - tau*))``
  (the certified ``V(x(t_k)) <= e^{-eps t_k} V(x(0))`` with ``t - t_k <= tau*``).

Results use the same :class:`ValidationReport` as the example's certificates
(``region`` is global: margin ``+inf``).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .._errors import ParameterError
from ..library import classical_etc_loop
from ..loop import check_dwell_time
from ..simulate import SimulationSettings, Simulator
from ._arc_parts import ARC_BATCH, ArcParts
from ._batched_runs import run_grouped
from ._cert_validation import RANDOM_PERIOD_MIN, U_TOL
from ._cost import linear_validation_cost
from ._interrupt import check_interrupted, sigint_guard
from ._validation_report import ArcResult, ValidationReport

__all__ = ["validate_linear_certificate", "LINEAR_HORIZON_PERIODS"]

#: Arc length in multiples of tau*.
LINEAR_HORIZON_PERIODS = 40
#: Arcs whose ``U(t)`` is kept for plotting (failures are always kept).
KEEP_ARCS = 12
#: Grid of the phi (psi) integration for the closed form.
PSI_GRID = 2001


def _psi(gamma: float, L: float, tau: float):
    """``psi(eta) = 1/phi(eta)`` on ``[0, tau]`` (``psi' = 2 L psi + gamma (1 + psi^2)``, ``psi(0) = 0``)."""
    eta = np.linspace(0.0, tau, PSI_GRID)
    sol = solve_ivp(lambda t, y: 2 * L * y + gamma * (1 + y ** 2), (0.0, tau), [0.0], t_eval=eta, rtol=1e-11,
                    atol=1e-13)
    # psi blows up at T(gamma, L) = tau* (phi reaches 0): where the integration stops, psi = +inf
    return sol.t, sol.y[0]


def _lyapunov(cert):
    """``U(x, e, eta)`` vectorised, the sandwich constant, the certified rate and the lag of the rate bound."""
    if cert.method == "lifted":
        from ..certify import LiftedCoordinates

        Pb = np.asarray(cert.lyapunov["P"], float)
        coords = LiftedCoordinates.from_constants(cert.constants, Pb.shape[0])
        lam = float(np.linalg.eigvalsh(Pb)[0])

        def held(x, e):                  # x_b = S^-1 x of the held sample, factor by factor (time unit aside)
            return coords.to_balanced(x + e)

        return (lambda x, e, eta: np.einsum("mi,ij,mj->m", held(x, e), Pb, held(x, e)),
                lambda x, e: lam * np.sum(held(x, e) ** 2, 1) * (1.0 - 1e-12), float(cert.constants["eps"]),
                float(cert.tau_star))
    if cert.method == "tight":
        P = np.asarray(cert.lyapunov["P_grid"], float)
        tau = float(cert.tau_star)
        N = P.shape[0] - 1

        def U(x, e, eta):
            xi = np.hstack([x, e])
            s = np.clip(eta / tau, 0.0, 1.0) * N
            k = np.minimum(np.floor(s).astype(int), N - 1)
            w = (s - k)[:, None, None]
            Pe = (1 - w) * P[k] + w * P[k + 1]
            return np.einsum("mi,mij,mj->m", xi, Pe, xi)

        kappa = 1.0 / max(np.linalg.eigvalsh(M)[-1] for M in P)
        return U, lambda x, e: np.sum(x ** 2, 1) + np.sum(e ** 2, 1), kappa, 0.0
    P = np.asarray(cert.lyapunov["P"], float)
    gamma, L = float(cert.constants["gamma"]), float(cert.constants["L"])
    grid, psi = _psi(gamma, L, float(cert.tau_star))

    def U(x, e, eta):
        ps = np.interp(eta, grid, psi, right=np.inf)
        w2 = np.sum(e ** 2, 1)
        extra = np.where(w2 > 0, gamma * w2 / np.maximum(ps, 1e-300), 0.0)
        return np.einsum("mi,ij,mj->m", x, P, x) + extra

    lam = float(np.linalg.eigvalsh(P)[0])
    return U, lambda x, e: lam * np.sum(x ** 2, 1), None, 0.0


def validate_linear_certificate(cert, loop, *, runs: int = 1000, seed: int = 0, progress=None, parts=None,
                                announce=None) -> ValidationReport:
    """Hold a certified linear-loop :class:`~hai_analysis.certify.Certificate` against ``runs`` arcs.

    Parameters
    ----------
    cert : Certificate
        A certified closed-form, tight or lifted certificate.
    loop : LinearLoop
        The loop it certifies (state feedback, ``C = I``).
    runs, seed : int
        Number of arcs (periodic and random periods alternate) and seed.
    progress : callable, optional
        ``progress(advance=1, *, expect=0)``, told one step per arc
        (:class:`hai_analysis._progress.Progress`).  Default: silent.
    parts : ArcParts, optional
        Where finished batches of arcs are kept and found again (resume; see
        :func:`~hai_analysis.validate.validate_certificate`).  Default: nothing is kept.
    announce : callable, optional
        Called once with the :class:`~hai_analysis.validate._cost.CostEstimate`
        of the arcs still to simulate, before the first arc.

    Returns
    -------
    ValidationReport
    """
    if not cert.certified or cert.tau_star is None:
        raise ParameterError(f"only a certified certificate can be validated; this one is '{cert.status.value}'")
    if cert.fingerprint != loop.fingerprint():
        raise ParameterError("the certificate's fingerprint does not match the loop; verify it first")
    n = loop.n_states
    if loop.C.shape != (n, n) or not np.allclose(loop.C, np.eye(n)):
        raise ParameterError("validation of linear certificates needs state feedback (C = I)")
    U_of, low_of, kappa, lag = _lyapunov(cert)
    tau = float(cert.tau_star)
    horizon = LINEAR_HORIZON_PERIODS * tau
    system = classical_etc_loop(loop.A, loop.B, loop.K, tau=tau, sigma=0.0)
    sim = Simulator(system, SimulationSettings(max_step=tau / 20))
    rng = np.random.default_rng(seed)
    arcs = []
    parts = ArcParts(None) if parts is None else parts
    batches = [(first, min(ARC_BATCH, int(runs) - first)) for first in range(0, int(runs), ARC_BATCH)]
    stored = {first: parts.load(first, count, [("periodic", "random")[a % 2] for a in range(first, first + count)])
              for first, count in batches}
    if announce is not None:
        done = sum(count for first, count in batches if stored[first] is not None)
        announce(linear_validation_cost(runs=int(runs) - done, resumed=done))
    if progress is not None:
        progress(0, expect=int(runs))
    with sigint_guard():
        for first, count in batches:
            _linear_batch(first, count, stored, arcs, parts, rng, sim, U_of, low_of, kappa, lag, progress,
                          n=n, tau=tau, horizon=horizon)
    return ValidationReport(tuple(arcs), float(kappa) if kappa is not None else 0.0,
                            {"label": f"the origin of {loop.name} ({cert.method} method)"}, tau, tau, horizon, seed)


def _linear_batch(first, count, stored, arcs, parts, rng, sim, U_of, low_of, kappa, lag, progress, *, n, tau, horizon):
    """One batch of arcs: the stored one replayed (its draws only), else simulated, saved and appended to ``arcs``.

    The batch's periods and initial states are drawn in arc order, then its arcs are simulated
    together (one batched call, :func:`run_grouped`; each member gives the arc it gives alone).
    """
    if stored[first] is not None:          # replay the batch's draws (cheap), keep its stored results
        for arc in range(first, first + count):
            if arc % 2:
                rng.uniform(RANDOM_PERIOD_MIN, 1.0)
            rng.normal(size=n)
        arcs.extend(stored[first])
        if progress is not None:
            progress(count)
        return
    plan = []                              # the draws, in the order of the serial loop: period, then x0
    for arc in range(first, first + count):
        period = tau if arc % 2 == 0 else tau * rng.uniform(RANDOM_PERIOD_MIN, 1.0)
        x0 = rng.normal(size=n)
        plan.append((arc, period, x0 / np.linalg.norm(x0)))
    trajs = run_grouped([(sim, np.r_[x0, x0, 0.0], {"tau": period, "sigma": 0.0}) for _arc, period, x0 in plan],
                        (0.0, horizon))
    check_interrupted()                    # an interrupt swallowed by the integrator is not a failed arc
    batch = []
    for (arc, period, _x0), traj in zip(plan, trajs):
        batch.append(_linear_arc(arc, period, traj, U_of, low_of, kappa, lag, n=n, horizon=horizon))
        if progress is not None:
            progress()
    parts.save(first, batch)
    arcs.extend(batch)


def _linear_arc(arc, period, traj, U_of, low_of, kappa, lag, *, n, horizon) -> ArcResult:
    """Check the simulated arc ``arc`` (periodic at tau for even, a random period for odd arcs)."""
    pattern = ("periodic", "random")[arc % 2]
    x, xh, eta = traj.x[:, :n], traj.x[:, n:2 * n], traj.x[:, 2 * n]
    e = xh - x
    U = U_of(x, e, eta)
    scale = np.maximum(U, U[0] * 1e-12)
    same = traj.j[1:] == traj.j[:-1]
    rel = (U[1:] - U[:-1]) / scale[:-1]
    bound = None if kappa is None else U[0] * np.exp(-kappa * np.maximum(traj.t - lag, 0.0))
    rate = np.inf if kappa is None else -float(np.max((U - bound) / np.maximum(bound, 1e-300)))
    dwell = check_dwell_time(traj, period, period, timer_names=("eta", "eta"), samplers=("sampler", "sampler"))
    margins = {"flow": -float(np.max(rel[same], initial=-np.inf)), "jump": -float(np.max(rel[~same], initial=-np.inf)),
               "rate": rate, "sandwich": float(np.min(U - low_of(x, e))), "region": np.inf,
               "dwell": min(dwell.initial_margin, dwell.worst_margin) if dwell.holds else -np.inf,
               "complete": 0.0 if traj.success and np.all(np.isfinite(U)) else -np.inf}
    tol = {"flow": -U_TOL, "jump": -U_TOL, "rate": -U_TOL, "sandwich": -U_TOL, "region": 0.0, "dwell": -1e-9,
           "complete": 0.0}
    failed = {k: not (margins[k] >= tol[k]) for k in margins}
    witness = {k: {"t": float(traj.t[-1]), "j": int(traj.j[-1]), "U": float(U[-1]), "z": traj.x[-1].tolist()}
               for k, bad in failed.items() if bad}
    obs = float(np.log(max(U[-1], 1e-300) / U[0]) / horizon)
    res = ArcResult(arc, pattern, "single sampler", period, period, traj.termination.name, traj.n_jumps,
                    float(U[0]), float(U[-1]), obs, margins, failed, witness, traj.t.copy(), U.copy(),
                    traj.sample_t.copy())
    return res if arc < KEEP_ARCS or any(failed.values()) else res.without_series()
