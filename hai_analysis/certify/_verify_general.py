"""One verifier for every certificate kind, without the SDP solver.

:func:`verify_certificate` rechecks a certificate against the loop it claims
to be about:

1. the model: the loop's fingerprint equals the stored one;
2. the blocks: recomputed from the model by the same construction (the
   problem's hook, or the dense blocks with interval bounds) and compared
   with the stored ``F``, ``N``, ``J``, coordinates and remainder bounds;
3. every matrix inequality: numpy eigenvalues against the stated safety
   margin, and proved on the exact rational matrices of the stored floats at
   every size (:mod:`~hai_analysis.certify.core`: the claims the search solved,
   read from the same list);
4. the small gain ``c_p c_c < 1``, the ``rho`` sandwich
   ``chi_p < rho < chi_c^{-1}`` (linear, so one point proves all ``s > 0``),
   the certified rate ``kappa`` and the attraction estimate inside the region;
5. falsification on the nonlinear model: random states in the sublevel set,
   then a local maximisation (IPOPT through CasADi) of the dissipation gap
   ``V_i' + a_i V_i - beta_i |xi_j|^2`` along the true flow.

A negative outcome is reproduced by running the pipeline again.  A
one-sampler certificate of a :class:`~hai_analysis.loop.ClosedLoop` is checked
by extracting its linear loop and running the linear verifier.
"""

from __future__ import annotations


import casadi as ca
import numpy as np

from ._lyapunov import CertificateLyapunov
from ._pipeline import certify, decay_rate, sublevel
from ._problem import CertificationProblem, CertifySettings
from ._two_block import LinearBlock, UncertainInput, block_margins, block_proofs, trigger_form
from .core import Check, VerificationReport
from ._verify_common import (FALSIFICATION_TOL, MATRIX_TOL, check as _check, close as _close, exact_check, start_checks,
                             stated_region_check, stated_sandwich_check,
                             stated_margins_check)
from .core._status import Margin

__all__ = ["verify_certificate", "FALSIFICATION_TOL", "IPOPT_STARTS"]

#: Worst random states refined by IPOPT, per block.
IPOPT_STARTS = 3
#: Stored and recomputed gains and rates must agree to this (relative).
GAIN_REL_TOL = 1e-9


def _block_from(rec: dict, name: str) -> LinearBlock:
    unc = tuple(UncertainInput(u["name"], np.asarray(u["E"], float), np.asarray(u["G"], float), float(u["delta"]))
                for u in rec["uncertain"])
    return LinearBlock(name, np.asarray(rec["F"], float), np.asarray(rec["N"], float), np.asarray(rec["J"], float),
                       tuple(rec["state_names"]), unc, tuple(rec.get("decoupled", ())))


def _same_block(stored: LinearBlock, block: LinearBlock, rec: dict, coords) -> bool:
    c = rec["coordinates"]
    return (_close(stored.F, block.F) and _close(stored.N, block.N) and _close(stored.J, block.J)
            and len(stored.uncertain) == len(block.uncertain) == len(rec["lambda"])
            and tuple(stored.state_names) == tuple(block.state_names) and stored.decoupled == block.decoupled
            and all(_close(u.E, v.E) and _close(u.G, v.G) and u.delta >= v.delta * (1 - MATRIX_TOL)
                    for u, v in zip(stored.uncertain, block.uncertain))
            and list(c["q_index"]) == list(coords.q_index) and _close(c["lift"], coords.lift)
            and c.get("decoupled") == coords.decoupled
            and _close(c.get("scale", np.ones(coords.n)), coords.scales()))


def _block_checks(name, rec, block, coords) -> tuple[list[Check], tuple]:
    """The checks of one block and the margins recomputed from its stored matrices (``()`` when none were)."""
    out = []
    stored = _block_from(rec, name)
    same = _same_block(stored, block, rec, coords)
    out.append(_check(f"{name}: blocks match the model", same,
                      "F, N, J, coordinates and remainder bounds recomputed from the model agree" if same
                      else "stored block matrices, coordinates or bounds differ from those of the model"))
    # The claims are the stored block's: its remainder bounds may exceed the model's (a looser enclosure
    # when it was made; checked above), and every inequality with a larger bound implies the one with
    # the model's, so the rest is rechecked with the stored block once it matches the model.
    if same:
        block = stored
    P = [np.asarray(M, float) for M in rec["P"]]
    if len(P) < 2 or any(M.shape != (block.n, block.n) for M in P):
        out.append(_check(f"{name}: Lyapunov grid", False, f"P must be at least 2 matrices of size {block.n}"))
        return out, ()
    r = block.reset
    cross = float(np.max(np.abs(P[0][np.ix_(~r, r)]), initial=0.0))
    out.append(_check(f"{name}: P(0) kept/reset block exactly zero", cross == 0.0,
                      f"largest entry {cross:.3g} (the jump claim near eta = 0 needs it exactly 0)"))
    trig = trigger_form(block, P[-1], float(rec["a"]), float(rec["beta"]), rec["lambda"])
    out.append(_check(f"{name}: trigger form is the Schur complement of the frozen LMI",
                      _close(np.asarray(rec["trigger"], float), trig), "stored Gamma recomputed from P(tau), a, beta"))
    for i in block.decoupled:
        off = max(float(np.max(np.abs(np.delete(Pk[i], i)))) for Pk in P)
        out.append(_check(f"{name}: decoupled state {block.state_names[i]} has no cross terms in P", off == 0.0,
                          f"largest off-diagonal entry {off:.3g} (must be exactly 0 for the isotropic lift)"))
    out.append(stated_sandwich_check(name, rec, P))
    margins = block_margins(block, P, float(rec["tau"]), float(rec["a"]), float(rec["beta"]), rec["lambda"])
    bad = [m for m in margins if not m.ok]
    out.append(_check(f"{name}: matrix inequalities (eigenvalues)", not bad,
                      f"{len(margins)} inequalities; smallest margin {min(m.value - m.required for m in margins):.3e}"
                      if not bad else f"'{bad[0].name}' has lambda_min {bad[0].value:.3e} <= {bad[0].required:.3e}",
                      None if not bad else {"inequality": bad[0].name, "eigenvalue": bad[0].value}))
    out.append(exact_check(f"{name}: ", block_proofs(block, P, float(rec["tau"]), float(rec["a"]),
                                                     float(rec["beta"]), rec["lambda"])))
    return out, margins


def _falsify(cert, lyap, oc, p, data, settings, rng) -> Check:
    """Random states in the sublevel set, then IPOPT on the worst, maximising the dissipation gap."""
    n_q = len(oc.names)
    q, t = ca.SX.sym("q", n_q), ca.SX.sym("t")
    sel = {k: list(getattr(lyap, k).coords.q_index) for k in ("plant", "commander")}
    level = float(cert.region["sublevel"])
    worst, starts = (-np.inf, None), []
    for name, other in (("plant", "commander"), ("commander", "plant")):
        rec, bl = cert.blocks[name], getattr(lyap, name)
        V = bl.V_sym(q)
        gap = (ca.jtimes(V, q, oc.flow(t, q, p)) + ca.jacobian(V, t) + float(rec["a"]) * V
               - float(rec["beta"]) * ca.sumsqr(ca.vertcat(*[q[i] for i in sel[other]])))
        U = ca.fmax(lyap.plant.V_sym(q), lyap.rho * lyap.commander.V_sym(q))
        f = ca.Function("gap", [t, q], [gap, ca.fmax(1.0, ca.fabs(V))])
        scored = []
        for _ in range(settings.falsification_samples):
            qs = np.zeros(n_q)
            for k in ("plant", "commander"):
                qs[sel[k]] = rng.normal(size=len(sel[k]))
            for k, tm in (("plant", lyap.plant), ("commander", lyap.commander)):
                qs[tm.timer] = rng.uniform(0.0, tm.tau)
            u = float(lyap.U(qs)[0])
            qs[sel["plant"] + sel["commander"]] *= np.sqrt(level * rng.uniform() / max(u, 1e-300))
            if data.complete is not None:
                qs = data.complete(qs, p)
            tt = float(rng.uniform(0.0, max(settings.check_times)))
            g, s = (float(v) for v in f(tt, qs))
            scored.append((g / s, qs, tt))
        scored.sort(key=lambda x: -x[0])
        for g, qs, tt in scored[:IPOPT_STARTS]:
            best = _ipopt(gap, U, q, t, qs, tt, level, sel, bl.timer, bl.tau, data.complete is None)
            if best is not None:
                gq, qq = best
                g = max(g, gq / max(1.0, abs(float(ca.Function("V", [q], [V])(qq)))))
            if g > worst[0]:
                worst = (g, {"block": name, "t": tt, "q": qs.tolist(), "violation": g})
        starts.append(len(scored))
    ok = worst[0] <= FALSIFICATION_TOL
    return _check("falsification on the nonlinear model", ok,
                  f"{sum(starts)} random states in the attraction estimate, {IPOPT_STARTS} IPOPT refinements per "
                  f"block; worst V' + aV - beta|xi_j|^2 = {worst[0]:.3e} (relative)", None if ok else worst[1])


def _ipopt(gap, U, q, t, q0, t0, level, sel, timer, tau, free):
    """Maximise the gap over block states (in ``U <= level``) and the timer, others fixed; None on failure."""
    if not free:          # states tied by a hook's completion map: random search only
        return None
    idx = sel["plant"] + sel["commander"] + [timer]
    x = ca.SX.sym("x", len(idx))
    qq = ca.SX(q0.tolist())
    for k, i in enumerate(idx):
        qq[i] = x[k]
    obj = -ca.substitute(gap, ca.vertcat(q, t), ca.vertcat(qq, t0))
    g = ca.substitute(U, q, qq)
    lbx = [-np.inf] * (len(idx) - 1) + [0.0]
    ubx = [np.inf] * (len(idx) - 1) + [tau]
    try:
        solver = ca.nlpsol("falsify", "ipopt", {"x": x, "f": obj, "g": g},
                           {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": 60, "ipopt.sb": "yes"})
        sol = solver(x0=q0[idx], lbx=lbx, ubx=ubx, lbg=-np.inf, ubg=level)
    except RuntimeError:
        return None
    xs = np.asarray(sol["x"]).ravel()
    qs = np.array(q0, float)
    qs[idx] = xs
    if float(ca.Function("U", [q], [U])(qs)) > level * (1 + 1e-9):
        return None
    return -float(sol["f"]), qs


def verify_certificate(cert, loop, problem: CertificationProblem | None = None, *, seed: int = 0,
                       settings: CertifySettings | None = None) -> VerificationReport:
    """Recheck any certificate against ``loop`` without the SDP solver (module docstring).

    Parameters
    ----------
    cert : SmallGainCertificate, TwoTimerCertificate or Certificate
    loop : ClosedLoop
        The model the certificate is about (rebuilt from the certificate's
        record by the caller; the fingerprint is compared here).
    problem : CertificationProblem, optional
        The problem it was certified under (the model's hooks); default: the
        general pipeline's defaults, with the stored operating point.
    seed : int
        Seed of the falsification search.
    settings : CertifySettings, optional
        Default: the settings stored in the certificate.

    Returns
    -------
    VerificationReport
        ``accepted`` only when every check passes.
    """
    from .linear._certificate import Certificate
    from ._sg_certificate import SmallGainCertificate

    from ._tt_certificate import TwoTimerCertificate

    if isinstance(cert, Certificate):
        return _verify_linear(cert, loop, problem)
    if isinstance(cert, TwoTimerCertificate):
        from ._tt_verify import verify_two_timer

        return verify_two_timer(cert, loop, problem, settings, seed=seed)
    if not isinstance(cert, SmallGainCertificate):
        return VerificationReport((_check("kind", False, f"not a certificate: {type(cert).__name__}"),))
    problem, settings, checks = start_checks(cert, loop, problem, settings)
    if not checks[0].passed:
        return VerificationReport(tuple(checks))
    if not cert.certified:
        w = cert.witness or {}
        from dataclasses import replace

        again = certify(loop, replace(problem, taus=w.get("requested_taus")), replace(settings, front=False))
        same = again.status is cert.status and again.reason == cert.reason
        checks.append(_check("negative outcome reproduced", same,
                             f"recomputed: {again.status.value}: {again.reason}" if same else
                             f"recomputed outcome differs: {again.status.value}: {again.reason}", cert.witness))
        return VerificationReport(tuple(checks))
    from ._dense import problem_blocks

    radius = float(cert.region["radius"])
    checks.append(_check("region radius as stated by the problem", radius == float(problem.region_radius),
                         f"stored radius {radius:g}, problem radius {problem.region_radius:g}"))
    p, _op, oc, data = problem_blocks(loop, problem, settings, radius)
    recomputed = []
    for name, block in (("plant", data.plant), ("commander", data.commander)):
        more, margins = _block_checks(name, cert.blocks[name], block, data.coordinates[name])
        checks += more
        recomputed += margins
    sg, bp, bc = cert.small_gain, cert.blocks["plant"], cert.blocks["commander"]
    mu = {k: min(np.linalg.eigvalsh(np.asarray(M, float))[0] for M in cert.blocks[k]["P"]) for k in cert.blocks}
    c_p, c_c = bp["beta"] / (bp["a"] * mu["commander"]), bc["beta"] / (bc["a"] * mu["plant"])
    ok_gain = sg["c_p"] >= c_p * (1 - GAIN_REL_TOL) and sg["c_c"] >= c_c * (1 - GAIN_REL_TOL) and sg["c_p"] * sg["c_c"] < 1
    checks.append(_check("small gain chi_p o chi_c < id", ok_gain,
                         f"recomputed beta/(a mu) product {c_p * c_c:.4g}; stored c_p c_c = {sg['c_p'] * sg['c_c']:.4g}"))
    product = float(sg["c_p"]) * float(sg["c_c"])
    checks.append(_check("stated small-gain product is c_p c_c", abs(float(sg["product"]) - product) <= 1e-12 * product,
                         f"stored product {sg['product']:.6g}, c_p c_c = {product:.6g}"))
    recomputed.append(Margin("small gain: 1 - c_p c_c > 0", 1.0 - product, 0.0))
    checks.append(stated_margins_check(cert.margins, recomputed))
    rho = float(sg["rho"])
    inv_cc = np.inf if sg["c_c"] <= 0 else 1.0 / sg["c_c"]
    checks.append(_check("rho sandwich chi_p < rho < chi_c^-1", sg["c_p"] < rho < inv_cc,
                         f"{sg['c_p']:.4g} < {rho:.4g} < {inv_cc:.4g} (linear: holds for every s > 0)"))
    kappa = decay_rate(bp, bc, rho)
    checks.append(_check("certified decay rate of U", kappa > 0 and float(sg["kappa"]) <= kappa * (1 + GAIN_REL_TOL),
                         f"stored kappa {sg['kappa']:.4g}, recomputed {kappa:.4g} (must be positive and not exceed it)"))
    checks.append(stated_region_check(cert.region, data.region))
    level, allowed = float(cert.region["sublevel"]), sublevel({**cert.region, **data.region, "radius": radius}, rho)
    checks.append(_check("region of attraction estimate inside the region", level <= allowed * (1 + 1e-12),
                         f"{{U <= {level:.4g}}} must lie in the region: needs level <= {allowed:.4g}"))
    taus = cert.taus
    tau_ok = all(float(taus[k]) <= float(cert.blocks[k]["tau"]) + 1e-12 for k in ("plant", "commander"))
    checks.append(_check("tau* within the proved grids", tau_ok,
                         f"taus {taus}; LMI grids end at {bp['tau']}, {bc['tau']}"))
    lyap = CertificateLyapunov.from_certificate(cert, oc)
    checks.append(_falsify(cert, lyap, oc, p, data, settings, np.random.default_rng(seed)))
    return VerificationReport(tuple(checks))


def _verify_linear(cert, loop, problem) -> VerificationReport:
    """A one-sampler certificate: the model's fingerprint, its extracted linear loop, the linear verifier."""
    from ._linear_extract import linear_loop_from
    from .linear._verify import verify

    if hasattr(loop, "A"):                      # a LinearLoop given as matrices
        return verify(cert, loop)
    rec = cert.model or {}
    problem = problem or CertificationProblem()
    fp = loop.fingerprint(problem.params)
    checks = [_check("fingerprint", rec.get("fingerprint") == fp,
                     "the model hashes to the stored fingerprint" if rec.get("fingerprint") == fp
                     else "the certificate is not for this model (fingerprint differs or is missing)")]
    if not checks[0].passed:
        return VerificationReport(tuple(checks))
    return VerificationReport(tuple(checks) + verify(cert, linear_loop_from(loop, problem)).checks)
