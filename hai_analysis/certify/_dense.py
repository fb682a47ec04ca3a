"""Dense linear blocks of any closed loop, with a sound interval bound of the linearisation remainder.

The default construction of the general pipeline, used when a model
supplies no blocks hook.  In the offset coordinates ``q`` of
:func:`~hai_analysis.loop.offset_coordinates` the block states are

    xi_p = [x_p, e_m, w_p],   xi_c = [x_c, e_u, w_c]

(every component but the timers).  The flow ``xi' = f(xi)`` is linearised at
``q = 0`` by CasADi Jacobians, ``A = Df(0)``.  On the box
``B = {|xi_k| <= r for every k}`` the remainder ``f(xi) - A xi`` of each
block's rows satisfies, by the mean-value inequality along the segment
``[0, xi]`` (inside ``B`` since ``B`` is convex and contains 0),

    |f_i(xi) - A_i xi| <= sup_{zeta in B} ||Df_i(zeta) - A_i||_2 |xi| =: delta_i |xi|,

and the bound is taken row by row: an interval enclosure of the Jacobian
over ``B`` (:func:`~hai_analysis.certify._interval.jacobian_enclosure`,
outward-rounded mpmath intervals) gives, for row ``k``, the columns ``S_k``
whose entries vary on ``B`` and ``delta_k >= sup_B ||Df_k - A_k||_2`` over
them (:func:`~hai_analysis.certify._interval.deviation_norm_bound`); the
other entries are constant on ``B``.  So ``|f_k(xi) - A_k xi| <= delta_k
|xi_{S_k}|``, and each nonlinear row enters its block as a scalar uncertain
input ``v_k`` with ``|v_k| <= delta_k |G_k [xi_i; xi_j]|`` (``G_k`` selects
``S_k``).  Rows that are linear on ``B`` get none, so a linear loop is
certified exactly (and globally).

The kept block states are found by :func:`~._dense_structure.dense_structure`
(components the problem holds at zero, held copies of the sample substituted,
non-invariant components that nothing reads dropped).  On a time-varying
manifold the flow in ``q`` depends on time; the enclosure is then taken over
all ``t >= 0`` with time signals kept as exact atoms
(:func:`~._interval_time.jacobian_enclosure_over_time`), so it covers the
time variation of the linearisation as well (``A`` is the Jacobian at the
first check time).

Requirements, each checked with a clear error: the flow of the kept states
does not depend on the timers; each sampler's jump resets its own error
exactly and keeps every other kept state (checked at random points of the box
and of time); the enclosure is finite (no signal that grows with time).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._errors import CertificateError
from ._dense_structure import JUMP_CHECK_POINTS, JUMP_CHECK_SEED, block_indices, dense_structure
from ._interval import deviation_norm_bound, jacobian_enclosure
from ._interval_time import jacobian_enclosure_over_time
from ._problem import BlockContext, BlockCoordinates, BlockData
from ._two_block import LinearBlock, UncertainInput

__all__ = ["dense_blocks", "block_indices", "problem_blocks", "JUMP_EXACT_TOL", "JUMP_CHECK_POINTS"]

#: A jump is linear (reset/keep) when it matches ``J q`` to this, relative to ``max(1, |q|)``.
JUMP_EXACT_TOL = 1e-12
def _error_mask(oc, idx, key) -> np.ndarray:
    s = oc.slices[key]
    return np.array([s.start <= i < s.stop for i in idx])


def dense_blocks(ctx: BlockContext) -> BlockData:
    """Dense blocks with the interval remainder bound on the box of half-width ``ctx.region_radius``.

    Raises
    ------
    CertificateError
        If the flow depends on timers, a jump is not a reset/keep map on the
        kept states, or the interval evaluation meets an operation it cannot enclose.
    """
    oc, p, r = ctx.offsets, np.asarray(ctx.params, float), float(ctx.region_radius)
    st = dense_structure(ctx.loop, oc, p, ctx.fixed)
    idx = {"plant": st.plant, "commander": st.commander}
    sel = list(st.kept)
    n_q, n_p = len(oc.names), len(st.plant)
    t, q = ca.SX.sym("t"), ca.SX.sym("q", n_q)
    timers = [i for i, nm in enumerate(oc.names) if nm.startswith("eta_")]
    xi = ca.SX.sym("xi", len(sel))
    q_of_xi = st.embed(ctx.loop, oc, t, xi, p)
    dq = oc.flow(t, q_of_xi, p)[sel]
    if timers and ca.depends_on(oc.flow(t, q, p)[sel], ca.vertcat(*[q[i] for i in timers])):
        raise CertificateError("the flow of the block states depends on a timer; the dense blocks need a flow "
                               "that does not (give a blocks hook)")
    timed = ca.depends_on(dq, t)
    f = ca.Function("block_flow", [t, xi], [dq])
    t0 = float(ctx.settings.check_times[0])
    jac = ca.Function("A", [t, xi], [ca.jacobian(dq, xi)])
    A = np.asarray(jac(t0, np.zeros(len(sel))))
    if not np.all(np.isfinite(A)):
        raise CertificateError("the Jacobian of the flow at the set is not finite (the loop is not differentiable "
                               "there); choose another operating point")
    box = np.tile([-r, r], (len(sel), 1))
    enc = (jacobian_enclosure_over_time(f, 1, 0, [None, box]) if timed
           else jacobian_enclosure(f, 1, [np.array([t0]), box]))
    if not np.all(np.isfinite(enc)):
        rows_inf = sorted({oc.names[sel[k]] for k in np.argwhere(~np.isfinite(enc))[:, 0]})
        raise CertificateError(f"the remainder of the linearisation is unbounded on the region over all times t >= 0 "
                               f"(rows {', '.join(rows_inf)}): the flow in offsets grows with time or divides by a "
                               f"quantity that can vanish; a model blocks hook must bound it")
    varies = (enc[:, :, 0] != A) | (enc[:, :, 1] != A)
    J = {}
    rng = np.random.default_rng(JUMP_CHECK_SEED)
    embed_num = ca.Function("embed", [t, xi], [q_of_xi])
    for smp in ctx.loop.samplers:
        err_key = "e_m" if smp.name == "plant" else "e_u"
        reset = np.array([i in range(oc.slices[err_key].start, oc.slices[err_key].stop) for i in sel])
        G = oc.jump(smp.name)
        for _ in range(JUMP_CHECK_POINTS):
            xs = rng.uniform(-r, r, len(sel))
            tt = float(rng.uniform(0.0, max(ctx.settings.check_times) + 1.0))
            qs = np.asarray(embed_num(tt, xs)).ravel()
            qs[timers] = rng.uniform(0.0, 1.0, len(timers))
            got = np.asarray(G(tt, qs, p)).ravel()[sel]
            want = np.where(reset, 0.0, xs)
            bad = [k for k in range(len(sel)) if abs(got[k] - want[k]) > JUMP_EXACT_TOL * max(1.0, np.linalg.norm(xs))]
            if bad:
                k = bad[0]
                comp = oc.names[sel[k]]
                own = (k < n_p) == (smp.name == "plant")
                why = (f"a {smp.name} sample changes {comp}, a state of the other block (e.g. the commander "
                       "output reads the sampled status); the two-block construction needs each sample to change "
                       "only its own block's error" if not own else
                       "interface memory that a sample changes needs a model blocks hook" if comp.startswith("w_")
                       else "the sample changes a state other than its own error")
                raise CertificateError(
                    f"the {smp.name} sampler's jump does not reset {err_key} and keep the other block states "
                    f"exactly (component {comp}: {got[k]:.6g} after the jump, expected {want[k]:.6g}); {why}")
        J[smp.name] = np.diag(1.0 - reset[:n_p].astype(float)) if smp.name == "plant" \
            else np.diag(1.0 - reset[n_p:].astype(float))
    n_c = len(st.commander)
    names = {k: tuple(oc.names[i] for i in v) for k, v in idx.items()}
    order = {"plant": list(range(len(sel))), "commander": list(range(n_p, len(sel))) + list(range(n_p))}
    rows = {"plant": range(n_p), "commander": range(n_p, len(sel))}
    deltas = {}

    def unc(block: str):
        """One scalar uncertain input per row that varies on the box (none for a linear loop)."""
        out, first = [], rows[block].start
        for k in rows[block]:
            cols = np.flatnonzero(varies[k])
            if not cols.size:
                continue
            delta = deviation_norm_bound(enc[k:k + 1, cols], A[k:k + 1, cols])
            E = np.zeros((len(rows[block]), 1))
            E[k - first, 0] = 1.0
            G = np.zeros((cols.size, len(sel)))
            for m, j in enumerate(cols):
                G[m, order[block].index(j)] = 1.0
            out.append(UncertainInput(f"remainder of {oc.names[sel[k]]}", E, G, delta))
            deltas[oc.names[sel[k]]] = delta
        return tuple(out)

    plant = LinearBlock("plant", A[:n_p, :n_p], A[:n_p, n_p:], J["plant"], names["plant"], unc("plant"))
    commander = None
    if "commander" in ctx.loop.samplers and n_c:
        commander = LinearBlock("commander", A[n_p:, n_p:], A[n_p:, :n_p], J["commander"], names["commander"],
                                unc("commander"))
    coords = {k: BlockCoordinates(v, np.eye(len(v))) for k, v in idx.items()}
    how = ("interval enclosure of the flow Jacobian over the box, row by row (mpmath, outward rounding)"
           + (", for all times t >= 0 with time signals kept as exact atoms" if timed else ""))
    region = {"radius": r, "norm": "max", "components": [oc.names[i] for i in sel], "bounds": "both blocks",
              "method": how, "delta": deltas, "global": not deltas, "time_varying": bool(timed),
              **st.record(oc.names)}
    complete = _completion(ctx.loop, oc, st, p) if (st.copies or st.fixed) else None
    reduction = "dense" if not (st.fixed or st.copies or st.dropped) else \
        "dense (" + "; ".join(x for x in (
            st.fixed and "held at zero: " + ", ".join(oc.names[i] for i in st.fixed),
            st.copies and "held copies substituted: " + ", ".join(oc.names[i] for i in st.copies),
            st.dropped and "not read by the certified states: " + ", ".join(oc.names[i] for i in st.dropped))
            if x) + ")"
    return BlockData(plant, commander, coords, region, reduction, complete)


def _completion(loop, oc, st, params):
    """``complete(q, params)``: fixed components at zero and held copies consistent (for drawn states)."""
    t, xi = ca.SX.sym("t"), ca.SX.sym("xi", len(st.kept))
    embed = ca.Function("embed", [t, xi], [st.embed(loop, oc, t, xi, params)])
    moved = list(st.fixed) + list(st.copies)

    def complete(q, p):
        q = np.array(q, dtype=float)
        full = np.asarray(embed(0.0, q[list(st.kept)])).ravel()
        q[moved] = full[moved]
        return q
    return complete


def problem_blocks(loop, problem, settings=None, radius: float | None = None):
    """``(params, operating point, offsets, BlockData)`` of ``loop`` under ``problem``.

    The construction the pipeline used (the problem's blocks hook, else :func:`dense_blocks`), redone
    by the verifier and the validator from the problem alone.
    """
    from ..loop import offset_coordinates
    from ._problem import CertifySettings, equilibrium_of

    p = loop.param_values(problem.params)
    op = equilibrium_of(loop, problem, p)
    oc = offset_coordinates(loop, op)
    r = problem.region_radius if radius is None else float(radius)
    data = (problem.blocks or dense_blocks)(BlockContext(loop, oc, p, r, settings or CertifySettings(),
                                                         tuple(problem.fixed)))
    return p, op, oc, data
