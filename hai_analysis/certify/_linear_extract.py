"""A one-sampler linear :class:`~hai_analysis.loop.ClosedLoop` as a :class:`LinearLoop` (``A``, ``B``, ``K``, ``C``).

At the operating point, by CasADi Jacobians of the blocks:
``A = df_a/dX``, ``B = df_a/dR``, ``C = dh_a/dX`` and ``K = dYc/dYs dYs/dS``
(the "commander" is the controller, passed through a direct interface).
The loop ``x' = A x + B K (C x + e)`` of :class:`LinearLoop` must then be the
plant block of the closed loop exactly: its flow matrix is compared with the
block's ``F`` (the linearisation of the whole loop in offset coordinates), so
an interface that is not a ZOH of ``Ya`` or a controller with states is
refused instead of certified as something else.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._errors import CertificateError
from .linear._loop import LinearLoop

__all__ = ["linear_loop_of", "linear_loop_from", "EXTRACT_TOL"]

#: The extracted loop's flow matrix must match the block's to this (relative to max(1, |F|)).
EXTRACT_TOL = 1e-10


def _jac(fun, args, wrt: int) -> np.ndarray:
    syms = [ca.SX.sym(f"a{k}", fun.size1_in(k)) for k in range(fun.n_in())]
    J = ca.Function("J", syms, [ca.jacobian(fun(*syms)[0] if fun.n_out() > 1 else fun(*syms), syms[wrt])])
    return np.atleast_2d(np.asarray(J(*args), dtype=float))


def linear_loop_of(loop, op, params, plant_block) -> LinearLoop:
    """The :class:`LinearLoop` of a one-sampler linear loop at the operating point ``op``.

    Raises
    ------
    CertificateError
        If the loop's plant block is not ``x' = A x + B K (C x + e)`` with these matrices.
    """
    p = np.asarray(params, float)
    dyn, st, tr = loop.dynamics, loop.status, loop.trust
    pa = lambda b: p if b.params is not None else np.zeros(0)  # noqa: E731
    X, S = np.asarray(op.X, float).ravel(), np.asarray(op.S, float).ravel()
    T = np.asarray(op.T, float).ravel()
    Ys = np.asarray(st.h_s(S, pa(st))).ravel()
    R = np.asarray(tr.h_c(Ys, T, pa(tr))).ravel()
    E = np.asarray(dyn.env(0.0, pa(dyn))).ravel()
    A = _jac(dyn.f_a, [R, E, X, pa(dyn)], 2)
    B = _jac(dyn.f_a, [R, E, X, pa(dyn)], 0)
    C = _jac(dyn.h_a, [X, pa(dyn)], 0)
    K = _jac(tr.h_c, [Ys, T, pa(tr)], 0) @ _jac(st.h_s, [S, pa(st)], 0)
    try:
        lin = LinearLoop(A, B, K, C, name=loop.name)
    except Exception as exc:  # noqa: BLE001 - dimension problems become a clear refusal
        raise CertificateError(f"{loop.name} is not a linear ZOH loop A, B, K, C: {exc}") from None
    F = plant_block.F
    Fl = lin.flow_matrix()
    if Fl.shape != F.shape or np.max(np.abs(Fl - F)) > EXTRACT_TOL * max(1.0, np.max(np.abs(F))):
        raise CertificateError(f"{loop.name}: the plant block is not x' = A x + B K (C x + e) with the block "
                               "Jacobians (the status interface must be a ZOH of Ya and the controller static)")
    return lin


def linear_loop_from(loop, problem=None) -> LinearLoop:
    """The :class:`LinearLoop` of a one-sampler linear loop under ``problem`` (its set and parameters).

    Raises
    ------
    CertificateError
        As :func:`linear_loop_of`, or if the loop is nonlinear on the region.
    """
    from ..loop import offset_coordinates
    from ._dense import dense_blocks
    from ._problem import BlockContext, CertificationProblem, CertifySettings, equilibrium_of

    problem = problem or CertificationProblem()
    p = loop.param_values(problem.params)
    op = equilibrium_of(loop, problem, p)
    data = dense_blocks(BlockContext(loop, offset_coordinates(loop, op), p, problem.region_radius, CertifySettings()))
    if data.plant.uncertain:
        raise CertificateError(f"{loop.name} is nonlinear on the region; it has no linear loop")
    return linear_loop_of(loop, op, p, data.plant)
