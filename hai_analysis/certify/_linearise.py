"""Two linear blocks from a closed loop in offset coordinates, by CasADi Jacobians.

The flow in ``q`` (:func:`~hai_analysis.loop.offset_coordinates`) is
differentiated at ``q = 0`` (the manifold) with CasADi.  A *reduction* says
which components of ``q`` are the certificate's states ``xi = [xi_p; xi_c]``
and how the remaining components depend on them on the invariant set the
certificate is about (an embedding ``q = Emb xi`` for the linear part).
Components that are neither must not enter the reduced rows (checked), and
the linearisation must not depend on time (checked at several instants).

With ``directions`` (a basis of an invariant subspace, e.g. of a symmetry
reduction) only ``A V`` is formed, by forward directional derivatives
(one forward sweep each): its cost is that of a few evaluations of the flow, not
of the whole Jacobian, so that a swarm of 1,000 agents linearises in about the
time of one of 10.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError
from ..loop import OffsetCoordinates

__all__ = ["Reduction", "linearise", "manifold_defect", "TIME_INVARIANCE_TOL", "IGNORED_COLUMN_TOL"]

#: Largest change of the reduced Jacobian across the checked instants (relative to its norm).
TIME_INVARIANCE_TOL = 1e-9
#: Largest entry allowed in a reduced row for a component the reduction ignores.
IGNORED_COLUMN_TOL = 1e-12


@dataclass(frozen=True)
class Reduction:
    """Which ``q`` components form ``xi_p`` and ``xi_c`` and how others follow from them.

    Attributes
    ----------
    plant, commander : tuple of int
        Indices into ``q`` of ``xi_p`` and ``xi_c`` (in order).
    embedding : numpy.ndarray
        ``(n_q, n_xi)`` with ``q ≈ Emb xi`` on the invariant set (rows of the
        selected components are unit rows; others give the dependence, zero
        rows for components that vanish there).
    ignored : tuple of int
        Components that are not zero there but must not influence ``xi``
        (e.g. exogenously driven errors nothing reads); checked.
    description : str
        The invariant set, in words.
    """

    plant: tuple[int, ...]
    commander: tuple[int, ...]
    embedding: np.ndarray
    ignored: tuple[int, ...]
    description: str


def _jacobian_fun(oc: OffsetCoordinates, n_q: int, n_p: int) -> ca.Function:
    t, q, p = ca.SX.sym("t"), ca.SX.sym("q", n_q), ca.SX.sym("p", n_p)
    return ca.Function("dflow_dq", [t, q, p], [ca.jacobian(oc.flow(t, q, p), q)])


def manifold_defect(oc: OffsetCoordinates, params: np.ndarray, times, rows=None) -> tuple[float, float, np.ndarray]:
    """Largest ``|flow_q(t, 0)|`` over ``times`` on ``rows`` (default: all but the timers).

    A set ``A = {x = 0, e = 0}`` can be asymptotically stable only if it is
    invariant, i.e. the flow vanishes there; a non-zero value is the witness
    that the chosen manifold is wrong (e.g. the moving reference itself).

    Returns
    -------
    tuple
        ``(defect, t_witness, flow_at_witness)``.
    """
    n_q = len(oc.names)
    if rows is None:
        mask = np.ones(n_q, dtype=bool)
        for k in ("eta_p", "eta_c"):
            mask[oc.slices[k]] = False
    else:
        mask = np.zeros(n_q, dtype=bool)
        mask[list(rows)] = True
    rows = mask
    worst, t_w, f_w = -1.0, float(times[0]), None
    for t in times:
        f = np.asarray(oc.flow(float(t), np.zeros(n_q), params)).ravel()
        d = float(np.max(np.abs(f[rows]))) if rows.any() else 0.0
        if d > worst:
            worst, t_w, f_w = d, float(t), f
    return worst, t_w, f_w


def _directional_fun(oc: OffsetCoordinates, n_p: int):
    """``(t, v) -> J(t, 0, p) v`` for one direction ``v``: one forward sweep of the frozen flow's graph.

    The flow Function's own forward derivative is used, so no copy of its graph is made (a swarm
    of 1,000 agents has about 10^7 nodes).
    """
    flow = oc.flow if isinstance(oc.flow, ca.Function) else None
    if flow is None:
        t, q, p = ca.SX.sym("t"), ca.SX.sym("q", len(oc.names)), ca.SX.sym("p", n_p)
        flow = ca.Function("flow_q", [t, q, p], [oc.flow(t, q, p)])
    fwd = flow.forward(1)
    zero_q, zero_p = np.zeros(len(oc.names)), np.zeros(n_p)

    def jv(t: float, params: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = flow(t, zero_q, params)
        return np.asarray(fwd(t, zero_q, params, out, 0.0, v, zero_p)).ravel()
    return jv


def linearise(oc: OffsetCoordinates, params: np.ndarray, reduction: Reduction, times,
              directions: np.ndarray | None = None) -> np.ndarray:
    """Reduced Jacobian ``A`` with ``xi' = A xi`` (rows/columns ``[xi_p; xi_c]``), or ``A V``.

    Parameters
    ----------
    oc : OffsetCoordinates
        The loop in offsets from the set.
    params : numpy.ndarray
        Parameter vector.
    reduction : Reduction
        The certificate's states and the embedding of the others.
    times : sequence of float
        Instants at which the linearisation is formed (it must not change between them).
    directions : numpy.ndarray, optional
        ``V`` of shape ``(n_xi, k)``: return ``A V`` (``n_xi`` by ``k``),
        formed by ``k`` forward directional derivatives instead of the
        Jacobian.  The ignored components are checked the same way (one
        direction each).

    Raises
    ------
    ModelDefinitionError
        If the Jacobian changes with time, or an ignored component enters a
        reduced row.
    """
    n_q = len(oc.names)
    sel = list(reduction.plant) + list(reduction.commander)
    if directions is not None:
        V = np.asarray(directions, dtype=float)
        seeds = np.zeros((n_q, len(reduction.ignored)))
        for col, k in enumerate(reduction.ignored):
            seeds[k, col] = 1.0
        seeds = np.hstack([reduction.embedding @ V, seeds])
        jv = _directional_fun(oc, len(params))

        def product(t):
            full = np.column_stack([jv(float(t), params, seeds[:, k]) for k in range(seeds.shape[1])])
            return full[:, : V.shape[1]], full[:, V.shape[1]:]
    else:
        J = _jacobian_fun(oc, n_q, len(params))

        def product(t):
            Jq = np.asarray(J(float(t), np.zeros(n_q), params))
            return Jq @ reduction.embedding, Jq[:, list(reduction.ignored)]
    mats = []
    for t in times:
        Jv, Ji = product(t)
        if not (np.all(np.isfinite(Jv)) and np.all(np.isfinite(Ji))):
            raise ModelDefinitionError(f"the Jacobian of the flow at the manifold is not finite at t = {t}")
        for col_k, k in enumerate(reduction.ignored):
            col = np.abs(Ji[sel, col_k])
            if np.max(col) > IGNORED_COLUMN_TOL:
                raise ModelDefinitionError(
                    f"component {oc.names[k]} is ignored by the reduction but enters the flow of "
                    f"{oc.names[sel[int(np.argmax(col))]]} (coefficient {np.max(col):.3g}) at t = {t}")
        mats.append(Jv[sel, :])
    A = mats[0]
    for t, M in zip(times[1:], mats[1:]):
        if np.max(np.abs(M - A)) > TIME_INVARIANCE_TOL * max(1.0, np.max(np.abs(A))):
            raise ModelDefinitionError(f"the linearisation at the manifold changes between t = {times[0]} and t = {t}; "
                                       "time-varying linearisations are not supported")
    return A
