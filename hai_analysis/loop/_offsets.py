"""Offset/error coordinates ``q = [q_p, q_c]`` of the paper (§III) around a manifold.

Given an :class:`OperatingPoint` (constant values or a manifold ``X*(t)``),
the change of variables ``z -> q`` is

    q_p = [x_p, e_m, eta_p, w_p],   x_p = X - X*(t),   e_m the plant sampling error
    q_c = [x_c, e_u, eta_c, w_c],   x_c = [P - P*, T - T*], e_u the commander sampling error

where ``w_p``, ``w_c`` are the interface states that the error does not
determine (``S - S*`` and its memory in the ``"held"`` reading, FOH slopes,
...; empty for ZOH).  The flow in ``q`` is assembled from the blocks with
CasADi Jacobians, exactly as the paper's ``F1``, ``F2`` and
``phi_2 = R' - (dYc/dYs)(dYs/dS) S' - (dYc/dT) T'``; the jump maps are
``to_q ∘ G_k ∘ from_q``.  The flow is checked against the derivative of the
change of variables along the ``z`` flow in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError, ModelDimensionError
from ..blocks import empty, freeze
from ._closed_loop import ClosedLoop

#: Newton tolerance, iteration limit and accepted residual of the operating-point search.
OP_ABSTOL, OP_MAX_ITER, OP_RESIDUAL_TOL = 1e-12, 100, 1e-8

__all__ = ["OperatingPoint", "OffsetCoordinates", "offset_coordinates", "find_operating_point"]


@dataclass(frozen=True)
class OperatingPoint:
    """The point or manifold the offsets are taken from.

    Parameters
    ----------
    X : array_like or casadi.Function
        ``X*``: a constant vector, or a Function ``(t, p) -> X*(t)`` (a manifold
        such as the forced steady-state motion of a tracking plant).
    S, P, T, R : array_like
        ``S*``, ``P*``, ``T*``, ``R*`` (``S*``, ``R*`` matter only where the
        interface state is not determined by the error).
    label : str
        What the point is (stated in every result relative to it).
    residual : float
        Largest equilibrium-equation residual where the point was computed
        (:func:`find_operating_point`); ``nan`` when it was given.
    """

    X: object
    S: np.ndarray
    P: np.ndarray
    T: np.ndarray
    R: np.ndarray
    label: str = "operating point"
    residual: float = float("nan")


@dataclass(frozen=True)
class OffsetCoordinates:
    """Compiled change of variables and hybrid data in ``q`` coordinates.

    Attributes
    ----------
    names : tuple of str
        Names of the components of ``q``.
    slices : mapping
        Slices of ``x_p, e_m, eta_p, w_p, x_c, e_u, eta_c, w_c`` in ``q``.
    to_q, from_q : casadi.Function
        ``(t, z, p) -> q`` and ``(t, q, p) -> z``.
    flow : casadi.Function
        ``(t, q, p) -> dq/dt`` (chain rule).
    G1, G2 : casadi.Function
        ``(t, q, p) -> q+`` for the plant and commander samplers (``G2`` is
        ``None`` for a one-sampler loop).
    operating_point : OperatingPoint
    """

    names: tuple[str, ...]
    slices: Mapping[str, slice]
    to_q: ca.Function
    from_q: ca.Function
    flow: ca.Function
    G1: ca.Function
    G2: ca.Function | None
    operating_point: OperatingPoint

    def jump(self, sampler: str) -> ca.Function:
        """The jump map in ``q`` of the sampler named ``sampler`` (``"plant"`` or ``"commander"``)."""
        return self.G1 if sampler == "plant" else self.G2

    @property
    def plant_slice(self) -> slice:
        """Slice of ``q_p`` in ``q``."""
        return slice(0, self.slices["w_p"].stop)

    @property
    def commander_slice(self) -> slice:
        """Slice of ``q_c`` in ``q``."""
        return slice(self.slices["x_c"].start, self.slices["w_c"].stop)


def _const(v, n: int, what: str) -> ca.DM:
    arr = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
    if arr.size != n:
        raise ModelDimensionError(f"operating point {what} has {arr.size} entries; the model has {n}")
    return ca.DM(arr)


def offset_coordinates(loop: ClosedLoop, op: OperatingPoint) -> OffsetCoordinates:
    """Build the offset/error coordinates of ``loop`` around ``op``.

    Parameters
    ----------
    loop : ClosedLoop
    op : OperatingPoint

    Returns
    -------
    OffsetCoordinates
    """
    sl = loop.slices
    n = {k: s.stop - s.start for k, s in sl.items()}
    sp, cp = loop.status.protocol, loop.commander.protocol
    t, z, p = loop.symbols["t"], loop.symbols["z"], loop.symbols["p"]
    P_ = p if loop.params is not None else empty()
    if isinstance(op.X, ca.Function):
        Xs_expr = op.X(t, p)
    else:
        Xs_expr = _const(op.X, n["X"], "X")
    S_star = _const(op.S, n["S"], "S")
    R_star = _const(op.R if n["R"] else [], n["R"], "R")
    Pc = ca.vertcat(_const(op.P, n["P"], "P"), _const(op.T, n["T"], "T"))
    zp = {k: z[s] for k, s in sl.items()}
    e_m, e_u = loop.symbols["sig_e_m"], loop.symbols["sig_e_u"]
    # interface states not determined by the error
    if sp.error == "held":
        w_p = ca.vertcat(zp["S"] - S_star, zp["m_s"][: sp.n_memory - sp.n_input])
    else:
        w_p = zp["m_s"]
    if cp.error == "held":
        w_c = ca.vertcat(zp["R"] - R_star, zp["m_r"][: cp.n_memory - cp.n_input])
    else:
        w_c = zp["m_r"]                       # empty for a direct interface
    parts = dict(x_p=zp["X"] - Xs_expr, e_m=e_m, eta_p=zp["eta_p"], w_p=w_p,
                 x_c=ca.vertcat(zp["P"], zp["T"]) - Pc, e_u=e_u, eta_c=zp["eta_c"], w_c=w_c)
    slices, start = {}, 0
    for k, v in parts.items():
        slices[k] = slice(start, start + v.numel())
        start += v.numel()
    q_expr = ca.vertcat(*parts.values())
    names = tuple(f"{k}[{i}]" if parts[k].numel() > 1 else k for k in parts for i in range(parts[k].numel()))
    to_q = freeze("to_q", [t, z, p], ["t", "z", "p"], [q_expr], ["q"])

    # inverse map, block by block (plant first: the commander output needs Ys = h_s(S))
    q = ca.SX.sym("q", start)
    qp = {k: q[s] for k, s in slices.items()}
    X = qp["x_p"] + Xs_expr
    Ya = loop.dynamics.h_a(X, P_)
    if sp.error == "held":
        S = qp["w_p"][: n["S"]] + S_star
        m_s = ca.vertcat(qp["w_p"][n["S"]:], qp["e_m"] + Ya)
    else:
        S, m_s = qp["e_m"] + Ya, qp["w_p"]
    PT = qp["x_c"] + Pc
    Pv, Tv = PT[: n["P"]], PT[n["P"]:]
    Yc = loop.trust.h_c(loop.status.h_s(S, P_), Tv, P_)
    if cp.is_direct:
        R, m_r = empty(), empty()
    elif cp.error == "held":
        R = qp["w_c"][: n["R"]] + R_star
        m_r = ca.vertcat(qp["w_c"][n["R"]:], qp["e_u"] + Yc)
    else:
        R, m_r = qp["e_u"] + Yc, qp["w_c"]
    z_of_q = ca.vertcat(X, S, m_s, Pv, Tv, R, m_r, qp["eta_p"], qp["eta_c"])
    from_q = freeze("from_q", [t, q, p], ["t", "q", "p"], [z_of_q], ["z"])

    # flow in q by the chain rule (paper F1, F2, phi_2)
    fz = loop.functions["flow"](t, z_of_q, p)
    dz = {k: fz[s] for k, s in sl.items()}
    Xs_dot = ca.jacobian(Xs_expr, t) if isinstance(op.X, ca.Function) else ca.DM.zeros(n["X"])
    X_sym, V_sym = ca.SX.sym("X", n["X"]), ca.SX.sym("V", n["X"])
    # dh_a/dX · f_a as one forward directional derivative: the whole Jacobian of a swarm's
    # n_a^2 cohesion terms (2 n_a columns) is not needed, and at 1,000 agents it took 47 s and 5 GB
    dha = ca.Function("dh_a_times", [X_sym, V_sym, p], [ca.jtimes(loop.dynamics.h_a(X_sym, P_), X_sym, V_sym)])
    Ya_dot = dha(X, dz["X"], p)                                       # dh_a/dX · f_a
    S_sym, T_sym = ca.SX.sym("S", n["S"]), ca.SX.sym("T", n["T"])
    Yc_expr = loop.trust.h_c(loop.status.h_s(S_sym, P_), T_sym, P_)
    dYc_dS, dYc_dT = ca.jacobian(Yc_expr, S_sym), ca.jacobian(Yc_expr, T_sym)
    subs = ca.Function("dYc", [S_sym, T_sym, p], [dYc_dS, dYc_dT])
    JS, JT = subs(S, Tv, p)
    Yc_dot = ca.mtimes(JS, dz["S"]) + ca.mtimes(JT, dz["T"])          # (dYc/dYs)(dYs/dS) S' + (dYc/dT) T'
    if sp.error == "held":
        e_m_dot = dz["m_s"][sp.n_memory - sp.n_input:] - Ya_dot
        w_p_dot = ca.vertcat(dz["S"], dz["m_s"][: sp.n_memory - sp.n_input])
    else:
        e_m_dot, w_p_dot = dz["S"] - Ya_dot, dz["m_s"]
    if cp.is_direct:
        e_u_dot, w_c_dot = empty(), empty()
    elif cp.error == "held":
        e_u_dot = dz["m_r"][cp.n_memory - cp.n_input:] - Yc_dot
        w_c_dot = ca.vertcat(dz["R"], dz["m_r"][: cp.n_memory - cp.n_input])
    else:
        e_u_dot, w_c_dot = dz["R"] - Yc_dot, dz["m_r"]
    timer_c = ca.DM.ones(n["eta_c"])
    dq = ca.vertcat(dz["X"] - Xs_dot, e_m_dot, 1, w_p_dot, ca.vertcat(dz["P"], dz["T"]), e_u_dot, timer_c, w_c_dot)
    flow = freeze("flow_q", [t, q, p], ["t", "q", "p"], [dq], ["dq"])
    jumps = {}
    for smp in loop.samplers:
        zq = loop.functions[smp.jump](t, z_of_q, p)
        jumps[smp.jump] = freeze(f"{smp.jump}_q", [t, q, p], ["t", "q", "p"], [to_q(t, zq, p)], ["q_plus"])
    return OffsetCoordinates(names, MappingProxyType(slices), to_q, from_q, flow, jumps["G1"], jumps.get("G2"), op)


def find_operating_point(loop: ClosedLoop, z_guess, *, t: float = 0.0, params=None,
                         label: str = "equilibrium") -> OperatingPoint:
    """Solve for an equilibrium of the sampled loop with zero sampling errors.

    Unknowns are all states but the timers; equations: ``X' = P' = T' = 0``
    and the interface states are fixed points of their jump maps
    (``S = g_s(Ya, S)``, ``R = g_r(Yc, R)``), so a sample changes nothing.

    Raises
    ------
    ModelDefinitionError
        If Newton's method does not converge (e.g. the plant is driven by a
        time-varying input and has no equilibrium: give the manifold
        ``X*(t)`` to :class:`OperatingPoint` instead).
    """
    sl = loop.slices
    n_free = sl["m_r"].stop
    zf = ca.SX.sym("zf", n_free)
    zfull = ca.vertcat(zf, ca.DM.zeros(len(loop.samplers)))
    p = loop._p(params)
    f = loop.functions["flow"](t, zfull, p)
    g = {smp.jump: loop.functions[smp.jump](t, zfull, p) for smp in loop.samplers}
    t_sym = ca.SX.sym("t_op")
    for part, jump, iface in (("m_s", "G1", "status"), ("m_r", "G2", "commander")):
        s_ = sl[part]
        if jump in g and s_.stop > s_.start and ca.depends_on(
                loop.functions[jump](t_sym, zfull, p)[s_], t_sym):
            raise ModelDefinitionError(
                f"the {iface} interface of '{loop.name}' keeps the time of its last sample (e.g. a first-order "
                "hold): that memory changes at every sample, so the loop has no equilibrium in these "
                "coordinates and the operating-point search cannot be used; certification of such interfaces "
                "is not supported yet (use a zero-order hold, or give an OperatingPoint and a blocks hook)")
    res = []
    for part in ("X", "S", "m_s", "P", "T", "R", "m_r"):
        s = sl[part]
        if part in ("X", "P", "T"):
            res.append(f[s])
        elif part in ("S", "m_s"):
            res.append(zfull[s] - g["G1"][s])
        elif s.stop > s.start:
            res.append(zfull[s] - g["G2"][s])
    G = ca.Function("op", [zf], [ca.vertcat(*res)])
    guess = np.asarray(z_guess, dtype=float).ravel()[:n_free]
    names = [nm for part in ("X", "S", "m_s", "P", "T", "R", "m_r") if part in ("X", "S", "m_s", "P", "T")
             or sl[part].stop > sl[part].start for nm in loop.state_names[sl[part]]]

    def worst(z) -> tuple[float, str]:
        r = np.abs(np.asarray(G(z)).ravel())
        if not r.size:
            return 0.0, "-"
        r = np.where(np.isfinite(r), r, np.inf)          # NaN (0/0) counts as not converged
        k = int(np.argmax(r))
        return float(r[k]), names[k] if k < len(names) else f"equation {k}"

    hint = (" If the plant is driven by a time-varying input it has no equilibrium: pass the manifold X*(t) "
            "to OperatingPoint. Otherwise give a guess closer to an equilibrium.")
    r0, at0 = worst(guess) if np.all(np.isfinite(guess)) else (float("inf"), "-")
    try:
        solver = ca.rootfinder("op_solver", "newton", G, {"error_on_fail": False, "abstol": OP_ABSTOL,
                                                          "max_iter": OP_MAX_ITER})
        sol = np.asarray(solver(guess)).ravel()
    except RuntimeError as exc:
        raise ModelDefinitionError(
            f"no operating point found near the guess for '{loop.name}' ({label}): Newton's method failed "
            f"({exc.__class__.__name__}); the equilibrium equations' residual at the guess is {r0:.3g} "
            f"(largest in {at0}).{hint}") from None
    r1, at1 = worst(sol) if np.all(np.isfinite(sol)) else (float("inf"), "-")
    if not np.all(np.isfinite(sol)) or not r1 <= OP_RESIDUAL_TOL:
        raise ModelDefinitionError(
            f"the guess for '{loop.name}' ({label}) is not near an equilibrium: Newton's method stopped at "
            f"residual {r1:.3g} (largest in {at1}; needed <= {OP_RESIDUAL_TOL:g}), starting from residual "
            f"{r0:.3g} at the guess (largest in {at0}).{hint}")
    part = {k: sol[sl[k]] for k in ("X", "S", "P", "T", "R")}
    residual = r1
    return OperatingPoint(part["X"], part["S"], part["P"], part["T"], part["R"], label=label, residual=residual)
