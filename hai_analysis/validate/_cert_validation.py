"""Validate a certificate of the paper's example on simulated hybrid arcs.

:func:`validate_certificate` draws initial states from the certified region
(``U(q0) <= sublevel``, seeded), simulates them under sampling patterns the
certificate covers, and checks on every arc the facts the certificate claims:

``flow``
    ``U`` does not increase along flows (relative tolerance :data:`U_TOL`);
``jump``
    ``U(G(q)) <= U(q)`` at every sample;
``rate``
    ``U(t) <= U(0) exp(-kappa t)`` (the certified exponential rate);
``sandwich``
    ``V_p >= |xi_p|^2`` and ``V_c >= |xi_c|^2`` (the lower K-infinity bounds, ``P >= I``);
``region``
    ``|x_p| <= radius`` along the arc (the sublevel set is invariant);
``dwell``
    timers ``>= tau_i`` at every sample and ``j <= t / tau_a + 1``;
``complete``
    the arc reached the horizon with finite values (an arc that ended early,
    e.g. at the maximum number of jumps, fails).

Patterns: ``"trigger"`` (the certificate's own rule: sample as late as it
permits), ``"periodic"`` (each sampler exactly every ``tau_i*``, so both are
due together and both jump orders are exercised), ``"random"`` (periodic with
per-arc periods drawn uniformly in ``[tau*/4, tau*]``, asynchronous).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..library._search_rescue_certificate import example_blocks
from ..library._search_rescue_lyapunov import certificate_lyapunov, certificate_triggers
from ..library._search_rescue_verify import _config_from
from ..library import search_and_rescue
from ..loop import check_dwell_time
from ..simulate import SimulationSettings, Simulator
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


class _Context:
    """Everything built once per certificate: loops, simulators, coordinates, Lyapunov data."""

    def __init__(self, cert, tau_scale: float = 1.0):
        cfg = _config_from(cert.model)
        self.cert = cert
        self.ctx = example_blocks(cfg, cert.manifold["kind"], cert.model["parameters"], cert.region["radius"])
        self.oc, self.p, self.ns = self.ctx["oc"], self.ctx["params"], cfg.n_survivors
        self.lyap = certificate_lyapunov(cert, self.oc, self.ns)
        settings = SimulationSettings(max_step=VALIDATION_MAX_STEP)
        trig = search_and_rescue(cfg, triggers=certificate_triggers(cert, self.ctx["op"], self.ns))
        per = search_and_rescue(replace(cfg, trigger="periodic"))
        self.sims = {("trigger", 0): Simulator(trig.hybrid, settings),
                     ("trigger", 1): Simulator(trig.hybrid.with_jump_order((1, 0)), settings),
                     ("periodic", 0): Simulator(per.hybrid, settings),
                     ("periodic", 1): Simulator(per.hybrid.with_jump_order((1, 0)), settings)}
        self.sims[("random", 0)], self.sims[("random", 1)] = self.sims[("periodic", 0)], self.sims[("periodic", 1)]
        self.names = trig.params.names

    def q_rows(self, traj) -> np.ndarray:
        F = self.oc.to_q.map(traj.t.size)
        return np.asarray(F(traj.t[None, :], traj.x.T, self.p)).T

    def initial_state(self, rng) -> np.ndarray:
        """A random state with ``U(q0) <= sublevel`` (uniform level), ``S1 = 0`` and consistent held cohesion."""
        s = self.oc.slices
        n_x = s["x_p"].stop - s["x_p"].start
        direction = np.r_[rng.normal(size=n_x) / np.sqrt(n_x), rng.normal(scale=0.2, size=4)]
        level = rng.uniform() ** (1.0 / (n_x + 4))
        return self.state_from(direction, level, rng.normal(scale=0.2, size=self.ns))

    def state_from(self, direction: np.ndarray, level: float, survivor_errors: np.ndarray) -> np.ndarray:
        """The state with reduced coordinates along ``direction`` (x_p, e_m,c, x_c, e_u) at
        ``U = level * sublevel``, ``S1 = 0`` and the held cohesion consistent."""
        oc, s = self.oc, self.oc.slices
        q = np.zeros(len(oc.names))
        red = np.r_[s["x_p"], s["e_m"].start + self.ns, s["x_c"], s["e_u"]]
        q[red] = direction
        q[red] *= np.sqrt(level * self.cert.region["sublevel"] / max(float(self.lyap.U(q)[0]), 1e-300))
        q[s["e_m"].start:s["e_m"].start + self.ns] = survivor_errors      # read by nothing on S1 = 0
        z = np.asarray(oc.from_q(0.0, q, self.p)).ravel()
        loop = self.ctx["loop"]
        Ya2 = float(loop.evaluate("Ya", 0.0, z, self.p)[-1])
        q[s["w_p"].start + self.ns] = q[s["e_m"].start + self.ns] + Ya2 - float(self.ctx["op"].S[-1])
        return np.asarray(oc.from_q(0.0, q, self.p)).ravel()


def _check_arc(c: _Context, arc: int, pattern: str, order: int, tau_p: float, tau_c: float, traj) -> ArcResult:
    q = c.q_rows(traj)
    U = c.lyap.U(q)
    Vp, Vc = c.lyap.V(q)
    parts = c.lyap.parts(q)
    scale = np.maximum(U, U[0] * 1e-12)
    same = traj.j[1:] == traj.j[:-1]
    rel = (U[1:] - U[:-1]) / scale[:-1]
    flow_worst = float(np.max(rel[same], initial=-np.inf))
    jump_worst = float(np.max(rel[~same], initial=-np.inf))
    bound = U[0] * np.exp(-c.lyap.kappa * (traj.t - traj.t[0]))
    rate_worst = float(np.max((U - bound) / np.maximum(bound, 1e-300)))
    sand = float(np.min(np.r_[Vp - (parts["rho"] ** 2 + parts["perp2"] + parts["e"] ** 2),
                              Vc - np.sum(parts["xi_c"] ** 2, axis=1)]))
    region = float(np.max(parts["x_norm"]) - c.cert.region["radius"])
    dwell = check_dwell_time(traj, tau_p, tau_c)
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
            i = int(np.argmax(np.where(same if k == "flow" else ~same, rel, -np.inf)))
        elif k == "rate":
            i = int(np.argmax(U - bound))
        elif k == "complete":
            i = traj.t.size - 1
        else:
            i = int(np.argmax(parts["x_norm"])) if k == "region" else 0
        witness[k] = {"t": float(traj.t[i]), "j": int(traj.j[i]), "U": float(U[i]), "z": traj.x[i].tolist()}
    observed = float(np.log(max(U[-1], 1e-300) / U[0]) / (traj.t[-1] - traj.t[0]))
    return ArcResult(arc, pattern, "plant-first" if order == 0 else "commander-first", tau_p, tau_c,
                     traj.termination.name, traj.n_jumps, float(U[0]), float(U[-1]), observed, margins, failed,
                     witness, traj.t.copy(), U.copy(), traj.sample_t.copy())


def validate_certificate(cert, *, runs: int = 1000, seed: int = 0, horizon: float = VALIDATION_HORIZON,
                         patterns=PATTERNS, keep_arcs: int = 12) -> ValidationReport:
    """Hold a certified example certificate against ``runs`` simulated arcs.

    Parameters
    ----------
    cert : SmallGainCertificate
        A certified certificate of the paper's example.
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

    Returns
    -------
    ValidationReport
    """
    from .._errors import ParameterError

    if not cert.certified:
        raise ParameterError("only a certified certificate can be validated; this one records "
                             f"'{cert.status.value}': {cert.reason}")
    unknown = set(patterns) - set(PATTERNS)
    if unknown or not patterns:
        raise ParameterError(f"patterns must be a non-empty subset of {PATTERNS}; got {patterns}")
    if int(runs) != runs or runs < 1:
        raise ParameterError(f"runs must be a positive integer; got {runs}")
    c = _Context(cert)
    rng = np.random.default_rng(seed)
    results = []
    for arc in range(int(runs)):
        pattern = patterns[arc % len(patterns)]
        order = (arc // len(patterns)) % 2
        tp, tc = cert.tau_p_star, cert.tau_c_star
        if pattern == "random":
            tp, tc = (t * rng.uniform(RANDOM_PERIOD_MIN, 1.0) for t in (tp, tc))
        z0 = c.initial_state(rng)
        p = c.p.copy()
        p[c.names.index("tau_p")], p[c.names.index("tau_c")] = tp, tc
        traj = c.sims[(pattern, order)].run(z0, (0.0, horizon), params=p)
        res = _check_arc(c, arc, pattern, order, tp, tc, traj)
        if arc >= keep_arcs and not any(res.failed.values()):
            res = res.without_series()
        results.append(res)
    return ValidationReport(tuple(results), float(c.lyap.kappa), dict(cert.manifold), float(cert.tau_p_star),
                            float(cert.tau_c_star), horizon, seed)


def falsify_certificate(cert, *, budget: int = 60, seed: int = 0, horizon: float = VALIDATION_HORIZON) -> dict:
    """Try to break the certificate: maximise the worst relative violation of the ``flow`` and ``rate``
    checks over initial directions (in the region, on its boundary level) and admissible periods.

    A random search over ``budget // 2`` candidates is refined by Nelder–Mead for the rest of the budget.
    The best attempt is reported even when it does not break the certificate.

    Returns
    -------
    dict
        ``{"broken", "violation", "pattern", "tau_p", "tau_c", "z0", "evaluations"}``
        (``violation > U_TOL`` means broken).
    """
    from scipy.optimize import minimize

    c = _Context(cert)
    rng = np.random.default_rng(seed)
    n_x = c.oc.slices["x_p"].stop - c.oc.slices["x_p"].start
    zero_err = np.zeros(c.ns)
    best = {"violation": -np.inf, "evaluations": 0}

    def evaluate(v: np.ndarray) -> float:
        direction, fp, fc = v[:-2], 1.0 / (1.0 + np.exp(-v[-2])), 1.0 / (1.0 + np.exp(-v[-1]))
        tp = cert.tau_p_star * (RANDOM_PERIOD_MIN + (1 - RANDOM_PERIOD_MIN) * fp)
        tc = cert.tau_c_star * (RANDOM_PERIOD_MIN + (1 - RANDOM_PERIOD_MIN) * fc)
        z0 = c.state_from(direction, 1.0, zero_err)
        p = c.p.copy()
        p[c.names.index("tau_p")], p[c.names.index("tau_c")] = tp, tc
        traj = c.sims[("periodic", 0)].run(z0, (0.0, horizon), params=p)
        res = _check_arc(c, best["evaluations"], "periodic", 0, tp, tc, traj)
        viol = np.inf if res.failed["complete"] else -min(res.margins["flow"], res.margins["rate"])
        best["evaluations"] += 1
        if viol > best["violation"]:
            best.update(violation=float(viol), pattern="periodic", tau_p=float(tp), tau_c=float(tc), z0=z0.tolist())
        return -viol

    starts = [np.r_[rng.normal(size=n_x) / np.sqrt(n_x), rng.normal(scale=0.2, size=4), rng.normal(size=2) * 2]
              for _ in range(max(1, budget // 2))]
    scores = [evaluate(v) for v in starts]
    x0 = starts[int(np.argmin(scores))]
    minimize(evaluate, x0, method="Nelder-Mead", options={"maxfev": max(1, budget - len(starts)), "xatol": 1e-3})
    best["broken"] = bool(best["violation"] > U_TOL)
    return best
