"""Independent verification of a stored small-gain certificate of the paper's example.

:func:`verify_search_and_rescue` rechecks a :class:`SmallGainCertificate`
without the SDP solver:

1. the model: rebuilt from the certificate's data (never code), its
   fingerprint compared;
2. the reduced blocks: recomputed from the model by CasADi Jacobians and
   compared with the stored ``F``, ``N``, ``J`` and uncertainty bounds;
3. every matrix inequality: with numpy eigenvalues against the stated safety
   margin, and exactly in rational arithmetic (the flow and jump matrices
   are small);
4. the small gain ``c_p c_c < 1`` and the ``rho`` sandwich
   ``chi_p(s) < rho(s) < chi_c^{-1}(s)`` (linear, so one point proves all ``s > 0``);
5. falsification on the actual nonlinear model: random states in the
   region (with ``S1 = 0`` and timers in ``[0, tau*]``) where the claimed
   dissipation inequality ``V_i' <= -a_i V_i + beta_i |xi_j|^2`` is evaluated
   along the true flow by automatic differentiation.

Any failure rejects the certificate with the name of the check and a witness.
"""

from __future__ import annotations

import json
from dataclasses import replace

import casadi as ca
import numpy as np

from ..certify._rational import exact_positive_definite
from ..certify._sg_certificate import SmallGainCertificate
from ..certify._status import CertificateStatus
from ..certify._two_block import LinearBlock, UncertainInput, block_margins, lmi_flow_matrix, trigger_form
from ..certify._verify import Check, VerificationReport
from ._search_rescue_certificate import example_blocks, model_fingerprint
from ._search_rescue_params import SearchRescueConfig

__all__ = ["verify_search_and_rescue", "MATRIX_TOL", "FALSIFICATION_SAMPLES", "FALSIFICATION_TOL"]

#: Stored and recomputed model matrices must agree to this (absolute, relative to max(1, |M|)).
MATRIX_TOL = 1e-8
#: Random states of the falsification search.
FALSIFICATION_SAMPLES = 400
#: Slack of the falsification inequality (relative to max(1, V)).
FALSIFICATION_TOL = 1e-7
#: Largest size of a matrix checked exactly in rational arithmetic.
EXACT_MAX_ROWS = 16


def _check(name: str, passed: bool, detail: str, witness=None) -> Check:
    """A :class:`Check` whose witness (a point, a matrix name) is stored as JSON text."""
    return Check(name, bool(passed), detail, "" if witness is None else json.dumps(witness, default=float))


def _config_from(record: dict) -> SearchRescueConfig:
    settings = dict(record["settings"])
    settings["survivors"] = tuple(tuple(map(float, s)) for s in settings["survivors"])
    return SearchRescueConfig(**settings)


def _block_from(record: dict, name: str) -> LinearBlock:
    unc = tuple(UncertainInput(u["name"], np.asarray(u["E"], float), np.asarray(u["G"], float), float(u["delta"]))
                for u in record["uncertain"])
    return LinearBlock(name, np.asarray(record["F"], float), np.asarray(record["N"], float),
                       np.asarray(record["J"], float), tuple(record["state_names"]), unc,
                       tuple(record.get("decoupled", ())))


def _close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.max(np.abs(a - b), initial=0.0) <= MATRIX_TOL * max(1.0, np.max(np.abs(b), initial=0.0)))


def _falsify(cert: SmallGainCertificate, ctx, rng) -> Check:
    """Search for a state where a block's dissipation inequality fails on the nonlinear model."""
    loop, oc, p = ctx["loop"], ctx["oc"], ctx["params"]
    sl, T = oc.slices, np.asarray(cert.blocks["basis"], float)
    n_q = len(oc.names)
    q, t = ca.SX.sym("q", n_q), ca.SX.sym("t")
    n_x = sl["x_p"].stop - sl["x_p"].start
    ns = sl["e_m"].stop - sl["e_m"].start - 1
    dh = T[:n_x, 0]
    x = q[sl["x_p"]]
    rho = ca.dot(ca.DM(dh), x)
    perp2 = ca.sumsqr(x - rho * ca.DM(dh))
    em = q[sl["e_m"].start + ns]
    xi_c = ca.vertcat(q[sl["x_c"]], q[sl["e_u"]])
    worst = (-np.inf, None)
    for name, eta_slice in (("plant", sl["eta_p"]), ("commander", sl["eta_c"])):
        rec = cert.blocks[name]
        P = [np.asarray(M, float) for M in rec["P"]]
        tau, a, beta = float(rec["tau"]), float(rec["a"]), float(rec["beta"])
        eta = q[eta_slice][0]
        sN = ca.fmin(ca.fmax(eta / tau, 0), 1) * (len(P) - 1)
        # P(eta) piecewise linear: evaluate by a smooth-free sum over segments with if_else
        Pe = ca.DM(P[0])
        for k in range(len(P) - 1):
            w = ca.fmin(ca.fmax(sN - k, 0), 1)
            Pe = Pe + w * ca.DM(P[k + 1] - P[k])
        if name == "plant":
            xi = ca.vertcat(rho, 0, em)
            V = ca.bilin(Pe, xi, xi) + Pe[1, 1] * perp2
            other = ca.sumsqr(xi_c)
        else:
            V = ca.bilin(Pe, xi_c, xi_c)
            other = rho ** 2 + perp2 + em ** 2
        dV = ca.jtimes(V, q, oc.flow(t, q, p)) + ca.jacobian(V, t)
        f = ca.Function("gap", [t, q], [dV + a * V - beta * other, V])
        r = float(cert.region["radius"])
        for _ in range(FALSIFICATION_SAMPLES):
            qs = np.zeros(n_q)
            xs = rng.normal(size=n_x)
            qs[sl["x_p"]] = xs / np.linalg.norm(xs) * r * rng.uniform() ** (1 / n_x)
            qs[sl["e_m"].start + ns] = rng.normal(scale=0.05)
            qs[sl["e_m"].start:sl["e_m"].start + ns] = rng.normal(scale=0.3, size=ns)    # ignored components
            qs[sl["x_c"]] = rng.normal(scale=0.05, size=2)
            qs[sl["e_u"]] = rng.normal(scale=0.05)
            qs[sl["eta_p"]] = rng.uniform(0, float(cert.blocks["plant"]["tau"]))
            qs[sl["eta_c"]] = rng.uniform(0, float(cert.blocks["commander"]["tau"]))
            # S2 consistent with the held cohesion sample: S2 - c* = e_m,c + (Ya2(X) - c*)
            z = np.asarray(oc.from_q(0.0, qs, p)).ravel()
            Ya2 = float(loop.evaluate("Ya", 0.0, z, p)[-1])
            qs[sl["w_p"].start + ns] = qs[sl["e_m"].start + ns] + Ya2 - float(ctx["op"].S[-1])
            tt = float(rng.uniform(0, 40))
            gap, Vv = (float(v) for v in f(tt, qs))
            rel = gap / max(1.0, abs(Vv))
            if rel > worst[0]:
                worst = (rel, {"block": name, "t": tt, "q": qs.tolist(), "violation": gap})
    ok = worst[0] <= FALSIFICATION_TOL
    return _check("falsification on the nonlinear model", ok,
                 f"{2 * FALSIFICATION_SAMPLES} random states in the region; worst V' + aV - beta|xi_j|^2 = "
                 f"{worst[0]:.3e} (relative)", None if ok else worst[1])


def verify_search_and_rescue(cert: SmallGainCertificate, *, seed: int = 0) -> VerificationReport:
    """Recheck a certificate of the example without the SDP solver (module docstring).

    Returns
    -------
    VerificationReport
        ``accepted`` only when every check passes.
    """
    checks: list[Check] = []
    if cert.model.get("name") != "search_and_rescue":
        return VerificationReport((_check("model", False, f"certificate is for model {cert.model.get('name')!r}", None),))
    try:
        cfg = _config_from(cert.model)
        params = cert.model["parameters"]
        ctx = example_blocks(cfg, cert.manifold["kind"], params, cert.region.get("radius", 0.1))
    except Exception as exc:  # noqa: BLE001 - any failure to rebuild is a rejection with its reason
        return VerificationReport((_check("rebuild model", False, f"{type(exc).__name__}: {exc}", None),))
    fp = model_fingerprint(ctx["loop"])
    checks.append(_check("fingerprint", fp == cert.fingerprint,
                        "model rebuilt from the certificate's data hashes to the stored fingerprint"
                        if fp == cert.fingerprint else f"fingerprint {fp[:12]}… != stored {cert.fingerprint[:12]}…", None))
    if not cert.certified:
        from ._search_rescue_certificate import certify_search_and_rescue

        w = cert.witness or {}
        again = certify_search_and_rescue(cfg, manifold_kind=cert.manifold["kind"], mode=cert.mode, params=params,
                                          tau_p=w.get("requested_tau_p"), tau_c=w.get("requested_tau_c"),
                                          region_radius=cert.region.get("radius", 0.1), front=False)
        same = again.status is cert.status and again.reason == cert.reason
        checks.append(_check("negative outcome reproduced", same,
                             f"recomputed: {again.status.value}: {again.reason}" if same else
                             f"recomputed outcome differs: {again.status.value}: {again.reason}", cert.witness))
        return VerificationReport(tuple(checks))
    if "blocks" not in ctx:
        checks.append(_check("manifold invariant", False, f"the certified manifold is not invariant for this model "
                             f"(flow {ctx['defect'][0]:.3g} at q = 0)"))
        return VerificationReport(tuple(checks))
    for name, block in zip(("plant", "commander"), ctx["blocks"]):
        rec = cert.blocks[name]
        stored = _block_from(rec, name)
        same = (_close(stored.F, block.F) and _close(stored.N, block.N) and _close(stored.J, block.J)
                and len(stored.uncertain) == len(block.uncertain) == len(rec["lambda"])
                and tuple(stored.state_names) == tuple(block.state_names) and stored.decoupled == block.decoupled
                and all(_close(u.E, v.E) and _close(u.G, v.G) and abs(u.delta - v.delta) <= MATRIX_TOL * max(1, v.delta)
                        for u, v in zip(stored.uncertain, block.uncertain)))
        checks.append(_check(f"{name}: blocks match the model", same,
                            "F, N, J and uncertainty bounds recomputed by CasADi Jacobians agree" if same
                            else "stored block matrices differ from those of the model", None))
        P = [np.asarray(M, float) for M in rec["P"]]
        if len(P) < 2 or any(M.shape != (block.n, block.n) for M in P):
            checks.append(_check(f"{name}: Lyapunov grid", False, f"P must be at least 2 matrices of size {block.n}"))
            return VerificationReport(tuple(checks))
        r = block.reset
        cross = float(np.max(np.abs(P[0][np.ix_(~r, r)]), initial=0.0))
        checks.append(_check(f"{name}: P(0) kept/reset block exactly zero", cross == 0.0,
                             f"largest entry {cross:.3g} (the jump claim near eta = 0 needs it exactly 0)"))
        trig = trigger_form(block, P[-1], float(rec["a"]), float(rec["beta"]), rec["lambda"])
        same_trig = _close(np.asarray(rec["trigger"], float), trig)
        checks.append(_check(f"{name}: trigger form is the Schur complement of the frozen LMI", same_trig,
                             "stored Gamma recomputed from P(tau), a, beta, lambda" if same_trig
                             else "stored trigger matrix differs from the one the LMIs imply"))
        for i in block.decoupled:
            off = max(float(np.max(np.abs(np.delete(Pk[i], i)))) for Pk in P)
            checks.append(_check(f"{name}: decoupled state {block.state_names[i]} has no cross terms in P", off == 0.0,
                                 f"largest off-diagonal entry {off:.3g} (must be exactly 0 for the isotropic lift)"))
        margins = block_margins(block, P, float(rec["tau"]), float(rec["a"]), float(rec["beta"]), rec["lambda"])
        bad = [m for m in margins if not m.ok]
        checks.append(_check(f"{name}: matrix inequalities (eigenvalues)", not bad,
                            f"{len(margins)} inequalities; smallest margin "
                            f"{min(m.value - m.required for m in margins):.3e}" if not bad else
                            f"'{bad[0].name}' has lambda_min {bad[0].value:.3e} <= {bad[0].required:.3e}",
                            None if not bad else {"inequality": bad[0].name, "eigenvalue": bad[0].value}))
        # exact check of the jump and positivity claims (rational LDL)
        exact_fail = None
        for k, Pk in enumerate(P):
            for label, M in ((f"P_{k} - I", Pk - np.eye(len(Pk))),) + (((f"jump at eta_{k}", Pk - block.J.T @ P[0] @ block.J),) if k else ()):
                if len(M) <= EXACT_MAX_ROWS:
                    ok, why = exact_positive_definite(M)
                    if not ok:
                        exact_fail = (label, why)
                        break
            if exact_fail:
                break
        h = float(rec["tau"]) / (len(P) - 1)
        for k in range(len(P) - 1):
            if exact_fail:
                break
            for end, Q in (("start", P[k]), ("end", P[k + 1])):
                M = -lmi_flow_matrix(block, Q, (P[k + 1] - P[k]) / h, float(rec["a"]), float(rec["beta"]), rec["lambda"])
                if len(M) <= EXACT_MAX_ROWS:
                    ok, why = exact_positive_definite(0.5 * (M + M.T))
                    if not ok:
                        exact_fail = (f"flow segment {k} {end}", why)
                        break
        checks.append(_check(f"{name}: positivity, flow and jump claims (exact rational)", exact_fail is None,
                            "all hold exactly" if exact_fail is None else f"{exact_fail[0]}: {exact_fail[1]}", None))
    sg = cert.small_gain
    mu_p = min(np.linalg.eigvalsh(np.asarray(M, float))[0] for M in cert.blocks["plant"]["P"])
    mu_c = min(np.linalg.eigvalsh(np.asarray(M, float))[0] for M in cert.blocks["commander"]["P"])
    bp, bc = cert.blocks["plant"], cert.blocks["commander"]
    c_p = bp["beta"] / (bp["a"] * mu_c) * (1 + 0.0)
    c_c = bc["beta"] / (bc["a"] * mu_p)
    prod = c_p * c_c
    ok_gain = sg["c_p"] >= c_p * (1 - 1e-9) and sg["c_c"] >= c_c * (1 - 1e-9) and sg["c_p"] * sg["c_c"] < 1.0
    checks.append(_check("small gain chi_p o chi_c < id", ok_gain,
                        f"recomputed beta/(a mu) products {prod:.4g}; stored c_p c_c = {sg['c_p'] * sg['c_c']:.4g} < 1"
                        if ok_gain else f"stored gains {sg['c_p']:.4g}, {sg['c_c']:.4g} below the recomputed "
                        f"{c_p:.4g}, {c_c:.4g} or product >= 1", None))
    rho = float(sg["rho"])
    inv_cc = np.inf if sg["c_c"] <= 0 else 1.0 / sg["c_c"]
    sandwich = sg["c_p"] < rho < inv_cc
    checks.append(_check("rho sandwich chi_p < rho < chi_c^-1", sandwich,
                        f"{sg['c_p']:.4g} < {rho:.4g} < {inv_cc:.4g} (linear: holds for every s > 0)", None))
    level = float(cert.region.get("sublevel", np.inf))
    radius = float(cert.region["radius"])
    checks.append(_check("region of attraction estimate inside the region", level <= radius ** 2,
                         f"{{U <= {level:.4g}}} lies in |x_p| <= {radius:g} because V_p >= |x_p|^2 (needs level <= r^2)"))
    tau_ok = (cert.tau_p_star is not None and cert.tau_p_star <= float(bp["tau"]) + 1e-12
              and cert.tau_c_star <= float(bc["tau"]) + 1e-12)
    checks.append(_check("tau* within the proved grids", tau_ok,
                        f"tau_p* = {cert.tau_p_star}, tau_c* = {cert.tau_c_star}; LMI grids end at {bp['tau']}, {bc['tau']}",
                        None))
    checks.append(_falsify(cert, ctx, np.random.default_rng(seed)))
    return VerificationReport(tuple(checks))


def broken_copy(cert: SmallGainCertificate, path: str, factor: float = 1.5) -> SmallGainCertificate:
    """A copy with one number edited (for demonstrations and tests): ``blocks.<path>`` scaled by ``factor``."""
    blocks = {k: dict(v) if isinstance(v, dict) else v for k, v in cert.blocks.items()}
    block, key = path.split(".")
    blocks[block][key] = float(blocks[block][key]) * factor
    return replace(cert, blocks=blocks, status=CertificateStatus.CERTIFIED)
