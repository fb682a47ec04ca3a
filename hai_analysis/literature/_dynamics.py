r"""Published autonomous-system blocks ``X' = f_a(R, E_a, X)``, ``Ya = h_a(X)``.

* :func:`boundary_tracking`: ``X' = phi(X, E_a) + k_p (R - X)``,
  ``phi = v_b tau - k_b (n . X - E_a) n``.  Xu et al. 2015, the form
  ``f_a = phi(X, E_a) + k_p (X - R)`` as stated in Williams et al., Sec. II-B,
  remark on ``f_a``; the sign convention and ``phi`` are the toolkit's.
* :func:`feedforward_swarm`: ``X_i' = k_p (Xref_i - X_i) + c'(t)``,
  ``Xref_i = c(t) + R [cos th_i, sin th_i]``.  The "controller with knowledge
  of the Lissajous reference dynamics" suggested in Williams et al., Sec. IV-B
  (Results), for the agents of Sec. IV-A.

**The sign of the error correction (boundary tracking).**  The seed paper
writes ``f_a = phi(X, E_a) + k_p (X - R)`` with "``k_p in R`` an
error-correcting coefficient".  With ``k_p > 0`` that term *adds* ``+k_p I``
to the Jacobian: along the boundary, where ``phi`` has no restoring term,
the eigenvalue is ``+k_p`` and ``X - R`` grows as ``exp(k_p t)``, pushing the
robot away from the commander's reference.  The toolkit therefore writes
the correction as ``k_p (R - X)`` with ``k_p > 0`` (checked), which is the
seed paper's form with a negative coefficient, and is stable: the Jacobian
``-k_b n n^T - k_p I`` has eigenvalues ``-k_p`` (along the boundary) and
``-(k_p + k_b)`` (across it).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError
from ..blocks import Parameter, SystemDynamics
from ._checks import bind_parameters, count, finite, nonnegative, positive

__all__ = ["boundary_tracking", "feedforward_swarm"]


def boundary_tracking(speed=0.5, heading=0.0, boundary_gain=1.0, correction_gain=0.5, offset=0.0, *, params=None,
                      state_names=("robot_x", "robot_y"), output_names=None) -> SystemDynamics:
    """Boundary tracking with error correction towards the commander's reference (Xu et al. 2015).

    A robot at ``X = (x, y)`` [m] follows a straight boundary (a coastline or
    front) of heading ``beta``, whose lateral position is the environmental
    input ``E_a`` [m], while a correction term pulls it to the reference ``R``
    [m] sampled from the commander:

    ``X' = phi(X, E_a) + k_p (R - X)``, ``phi(X, E_a) = v_b tau - k_b (n . X - E_a) n``,

    with ``tau = (cos beta, sin beta)`` along the boundary and
    ``n = (-sin beta, cos beta)`` across it; ``Ya = X``.  ``phi`` alone moves
    along the boundary at speed ``v_b`` and converges onto it at rate ``k_b``.

    For constant ``R`` and ``E_a`` the unique equilibrium is
    ``n . X* = (k_b E_a + k_p n . R) / (k_b + k_p)`` and
    ``tau . X* = tau . R + v_b / k_p`` (the robot holds station ``v_b / k_p``
    ahead of the reference, between it and the boundary), reached
    exponentially with rates ``k_p`` (along) and ``k_p + k_b`` (across).

    Source: the form ``f_a = phi(X, E_a) + k_p (X - R)``, "phi a
    boundary-tracking algorithm and k_p in R an error-correcting coefficient",
    as stated in the seed paper, Williams et al., Sec. II-B, remark on ``f_a``
    [xu_optimo_2015].  The seed paper gives no ``phi``: the line tracker here
    is the toolkit's stand-in for the original's tracker.  Sign: see the
    module docstring (``k_p (R - X)``, ``k_p > 0``: the stable convention).

    Parameters
    ----------
    speed : float
        ``v_b`` [m/s], finite (its sign is the direction of travel); parameter ``boundary_speed``.  Default 0.5.
    heading : float
        ``beta`` [rad], finite; parameter ``boundary_heading``.  Default 0 (a boundary along ``x``).
    boundary_gain : float
        ``k_b`` [1/s], >= 0; parameter ``boundary_gain``.  Default 1.
    correction_gain : float
        ``k_p`` [1/s], > 0; parameter ``correction_gain``.  Default 0.5.
    offset : float
        The boundary's lateral position, the constant environmental input
        ``E_a(t) = offset`` [m]; parameter ``boundary_offset``.  Default 0.
    params : ParameterSet, optional
        The model's shared parameter set; default a new set.
    state_names, output_names : sequence of str, optional
        Names of ``X`` and ``Ya``.

    Returns
    -------
    SystemDynamics
        ``dim X = dim R = dim Ya = 2``, ``dim E_a = 1``.

    Raises
    ------
    ParameterError
        If a value is not finite, ``boundary_gain < 0`` or ``correction_gain <= 0``
        (the seed paper's literal ``+k_p (X - R)`` with ``k_p > 0`` is unstable).

    Examples
    --------
    >>> dyn = boundary_tracking(speed=0.5, correction_gain=0.5)
    >>> p = dyn.params.defaults
    >>> X_star = [1.0 + 0.5 / 0.5, 2.0 * 0.5 / 1.5]     # R = (1, 2), boundary at y = 0
    >>> bool(np.allclose(np.asarray(dyn.f_a([1.0, 2.0], 0.0, X_star, p)).ravel(), 0.0, atol=1e-15))
    True
    """
    where = "boundary_tracking"
    v_b = finite(speed, "speed", where)
    beta = finite(heading, "heading", where)
    k_b = nonnegative(boundary_gain, "boundary_gain", where)
    k_p = positive(correction_gain, "correction_gain", where)
    o = finite(offset, "offset", where)
    ps = bind_parameters(where, [
        Parameter("boundary_speed", v_b, "v_b, speed of travel along the boundary [m/s]"),
        Parameter("boundary_heading", beta, "beta, heading of the boundary [rad]"),
        Parameter("boundary_gain", k_b, "k_b, rate of convergence onto the boundary [1/s]"),
        Parameter("correction_gain", k_p, "k_p, error-correction gain towards the reference R [1/s]"),
        Parameter("boundary_offset", o, "lateral position of the boundary, E_a(t) [m]"),
    ], params)
    X, R, E = ca.SX.sym("X", 2), ca.SX.sym("R", 2), ca.SX.sym("E_a")
    b = ps["boundary_heading"]
    tau = ca.vertcat(ca.cos(b), ca.sin(b))
    normal = ca.vertcat(-ca.sin(b), ca.cos(b))
    phi = ps["boundary_speed"] * tau - ps["boundary_gain"] * (ca.dot(normal, X) - E) * normal
    f_a = phi + ps["correction_gain"] * (R - X)
    return SystemDynamics.define(X, R, f_a, X, E_a=E, env=ps["boundary_offset"], params=ps,
                                 state_names=state_names, output_names=output_names)


_OUTPUTS = ("positions", "centroid")


def feedforward_swarm(n_agents: int = 4, k_p=4.0, amplitude=6.0, omega_1=1.0, omega_2=0.1, *,
                      output: str = "positions", params=None) -> SystemDynamics:
    """Swarm formation control with a model of the reference (feedforward of ``c'(t)``).

    Agent ``i`` (``i = 0 .. n_a - 1``) at ``X_i`` [km] tracks its place on a ring
    of radius ``R`` (the commander's sampled formation radius [km]) about the
    moving centre ``c(t) = A (sin w_1 t, sin w_2 t)``:

    ``X_i' = k_p (Xref_i - X_i) + c'(t)``, ``Xref_i = c(t) + R (cos th_i, sin th_i)``,
    ``th_i = 2 pi i / n_a``,

    with ``E_a = [c(t), c'(t)]`` (4 entries).  With ``R`` held (between
    commander samples) the tracking error ``e_i = X_i - Xref_i`` obeys
    ``e_i' = -k_p e_i`` *exactly*, so it converges as ``exp(-k_p t)``; the
    seed paper's proportional controller ``X_i' = k_p (Xref_i - X_i)`` keeps a
    residual of amplitude ``A w / sqrt(k_p^2 + w^2)`` per axis instead.  This
    is ``search_and_rescue(SearchRescueConfig(controller="feedforward"))``'s
    controller, without its detection outputs.

    Source: the seed paper (Williams et al., Sec. IV-B, Results) observes the
    residual oscillation of its proportional controller (Sec. IV-A, agent
    dynamics) and states that "these oscillations may be eliminated by using
    a different controller ... with knowledge of the Lissajous reference
    dynamics, e.g. an internal model based controller"; the feedforward of
    ``c'(t)`` is the toolkit's such controller.  The Lissajous frequencies
    default to the toolkit's "frequency" reading of the paper's ``t / 2 pi``
    (docs/paper_example.md; the typeset reading is ``w_1 = 1 / 2 pi``, ``w_2 = 0.1 / 2 pi``).

    Parameters
    ----------
    n_agents : int
        ``n_a`` (structural), >= 1.  Default 4.
    k_p : float
        Agent controller gain [1/s], > 0; parameter ``k_p``.  Default 4 (the paper's).
    amplitude : float
        Lissajous amplitude ``A`` [km], finite; parameter ``amplitude``.  Default 6 (the paper's).
    omega_1, omega_2 : float
        Angular frequencies of the centre's ``x`` and ``y`` motion [rad/s], finite;
        parameters ``omega_1``, ``omega_2``.  Defaults 1 and 0.1.
    output : {"positions", "centroid"}
        ``Ya = X`` (every agent's position) or the formation centroid ``mean_i X_i``.
    params : ParameterSet, optional
        The model's shared parameter set; default a new set.

    Returns
    -------
    SystemDynamics
        ``dim X = 2 n_a`` (``X = [X1_x, X1_y, X2_x, ...]``), scalar ``R``, ``dim E_a = 4``.

    Raises
    ------
    ParameterError
        If a value is not finite or ``k_p <= 0``.
    ModelDimensionError
        If ``n_agents`` is not a positive integer.
    ModelDefinitionError
        If ``output`` is not one of the two choices.

    Examples
    --------
    >>> dyn = feedforward_swarm(n_agents=3)
    >>> p = dyn.params.defaults
    >>> E = np.asarray(dyn.env(0.0, p)).ravel()       # c(0) = 0, c'(0) = (A w_1, A w_2)
    >>> [round(float(v), 12) for v in E]
    [0.0, 0.0, 6.0, 0.6]
    """
    where = "feedforward_swarm"
    na = count(n_agents, "n_agents", where)
    gain = positive(k_p, "k_p", where)
    amp = finite(amplitude, "amplitude", where)
    w1, w2 = finite(omega_1, "omega_1", where), finite(omega_2, "omega_2", where)
    if output not in _OUTPUTS:
        raise ModelDefinitionError(f"[{where}] output must be one of {_OUTPUTS}; got {output!r}")
    ps = bind_parameters(where, [
        Parameter("k_p", gain, "agent controller gain [1/s]"),
        Parameter("amplitude", amp, "Lissajous amplitude of the formation centre [km]"),
        Parameter("omega_1", w1, "angular frequency of the centre's x motion [rad/s]"),
        Parameter("omega_2", w2, "angular frequency of the centre's y motion [rad/s]"),
    ], params)
    t, X, R, E = ca.SX.sym("t"), ca.SX.sym("X", 2 * na), ca.SX.sym("R"), ca.SX.sym("E_a", 4)
    A, om1, om2 = ps["amplitude"], ps["omega_1"], ps["omega_2"]
    centre = A * ca.vertcat(ca.sin(om1 * t), ca.sin(om2 * t))
    velocity = A * ca.vertcat(om1 * ca.cos(om1 * t), om2 * ca.cos(om2 * t))
    theta = 2.0 * np.pi * np.arange(na) / na
    parts = []
    for i in range(na):
        ref = E[:2] + R * ca.DM([np.cos(theta[i]), np.sin(theta[i])])
        parts.append(ps["k_p"] * (ref - X[2 * i:2 * i + 2]) + E[2:])
    if output == "positions":
        Ya, out_names = X, [f"X{i + 1}_{ax}" for i in range(na) for ax in ("x", "y")]
    else:
        Ya = ca.vertcat(ca.sum1(X[0::2]), ca.sum1(X[1::2])) / na
        out_names = ["centroid_x", "centroid_y"]
    return SystemDynamics.define(X, R, ca.vertcat(*parts), Ya, E_a=E, env=ca.vertcat(centre, velocity), t=t,
                                 params=ps, state_names=[f"X{i + 1}_{ax}" for i in range(na) for ax in ("x", "y")],
                                 output_names=out_names if output == "centroid" else [f"Ya_{n}" for n in out_names])
