"""Closed-loop assembly of the five subsystems under two asynchronous samplers.

:func:`assemble` connects the blocks (paper Fig. 1, §III) and compiles the
result once into named CasADi Functions.  The compiled :class:`ClosedLoop`
is immutable; its :attr:`ClosedLoop.hybrid` is a
:class:`~hai_analysis.simulate.HybridSystem` in the *original* coordinates

    z = [X, S, m_s, P, T, R, m_r, eta_p, eta_c]

(``m_s``, ``m_r``: interface memory, e.g. the held sample of the ``"held"``
error reading or the FOH slope).  The paper's offset/error coordinates
``q = [q_p, q_c]`` are a change of variables of ``z`` around an operating
point or manifold; :mod:`hai_analysis.loop._offsets` builds them, with the
error dynamics obtained by CasADi Jacobians.  Simulating in ``z`` is exact
(the errors are functions of ``z``, recorded as outputs) and avoids drift.

A loop whose commander interface is :func:`~hai_analysis.blocks.direct`
has one sampler: ``R = Yc`` at every instant, and ``R``, ``m_r``, ``eta_c``
are absent (the classical event-triggered loop).  :attr:`ClosedLoop.samplers`
records the samplers (tau parameter, timer, jump map, trigger functions) for
every layer above.

Jump maps: ``G1`` (plant sampler, the status interface samples ``Ya``)
updates ``S, m_s`` and resets ``eta_p``; ``G2`` (commander sampler, the
intervention interface samples ``Yc``) updates ``R, m_r`` and resets
``eta_c``; each leaves the other block alone.  When both are due the
solution takes two successive jumps, plant first by default
(``jump_order``), the reverse order being equally a solution.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping

import casadi as ca
import numpy as np

from .._errors import ModelDefinitionError, ModelDimensionError, ParameterError
from ..blocks import (
    CommanderInterface,
    CommanderTrust,
    ParameterSet,
    PerformanceEstimation,
    Signals,
    StatusInterface,
    SystemDynamics,
    TriggerRule,
)
from ..blocks import as_column, empty, freeze
from ..simulate import HybridSystem, JumpComponent
from ._samplers import Sampler, SamplerSet

__all__ = ["ClosedLoop", "assemble", "SAMPLERS"]

#: Names of the two samplers, in the order of the jump components.
SAMPLERS = ("plant", "commander")
_PARTS = ("X", "S", "m_s", "P", "T", "R", "m_r", "eta_p", "eta_c")


@dataclass(frozen=True)
class ClosedLoop:
    """The compiled closed loop (build with :func:`assemble`).

    Attributes
    ----------
    name : str
        Model name.
    dynamics, status, performance, trust, commander : blocks
        The five subsystems.
    plant_trigger, commander_trigger : TriggerRule
        Trigger rules of sampler 1 (plant) and sampler 2 (commander;
        ``None`` when the commander interface is direct).
    params : ParameterSet
        All model parameters, including the samplers' tau parameters.
    slices : mapping
        Slice of each part of ``z`` (keys ``X, S, m_s, P, T, R, m_r, eta_p, eta_c``).
    functions : mapping of str to casadi.Function
        Named compiled Functions of ``(t, z, p)``: ``flow``, ``G1``, ``G2``,
        ``V_p``, ``W_p``, ``V_c``, ``W_u``, ``e_m``, ``e_u``, ``Ya``, ``Ys``,
        ``Yc``, ``E_a``, ``E_c``, ``outputs``.
    hybrid : HybridSystem
        The hybrid system ``(C, f, D, G)`` for the simulator.
    samplers : SamplerSet
        The samplers in jump-component order (``loop.samplers["plant"].tau``
        is the name of the plant sampler's tau parameter).
    """

    name: str
    dynamics: SystemDynamics
    status: StatusInterface
    performance: PerformanceEstimation
    trust: CommanderTrust
    commander: CommanderInterface
    plant_trigger: TriggerRule
    commander_trigger: TriggerRule
    params: ParameterSet
    slices: Mapping[str, slice]
    functions: Mapping[str, ca.Function]
    hybrid: HybridSystem
    symbols: Mapping[str, ca.SX] = field(repr=False, default_factory=dict)
    samplers: SamplerSet = field(default_factory=SamplerSet)
    output_rules: Mapping = field(repr=False, default_factory=dict)

    def with_triggers(self, plant_trigger: TriggerRule, commander_trigger: TriggerRule | None) -> "ClosedLoop":
        """The same blocks, parameters and outputs re-assembled with other trigger rules.

        Used to simulate a certificate's own trigger rules or periodic sampling.
        """
        return assemble(self.name, commander=self.commander, dynamics=self.dynamics, status=self.status,
                        performance=self.performance, trust=self.trust, plant_trigger=plant_trigger,
                        commander_trigger=commander_trigger, params=self.params, outputs=dict(self.output_rules),
                        jump_order=tuple(SAMPLERS[k] for k in (self.hybrid.jump_order or range(len(self.samplers))))
                        if len(self.samplers) == 2 else SAMPLERS)

    def fingerprint(self, params=None) -> str:
        """SHA-256 of the compiled flow, jump, guard and output Functions and the parameter values.

        Two loops with the same fingerprint compute the same hybrid system; a
        certificate stores it so that a verifier rebuilding the model from data
        knows it has the same model.  ``params`` (a vector or overrides) are the
        values the certificate is about; default: the loop's defaults.
        """
        import hashlib

        h = self.hybrid
        funs = [h.flow, h.flow_margin, h.outputs] + [f for jc in h.jumps for f in (jc.guard, jc.jump_map)]
        text = ("".join(f.serialize() for f in funs) + repr(tuple(h.param_names))
                + repr(np.asarray(self._p(params)).tolist()))
        return hashlib.sha256(text.encode()).hexdigest()

    def tau_overrides(self, taus) -> dict[str, float]:
        """Parameter overrides from ``{sampler name: tau}`` (or one number for every sampler)."""
        return self.samplers.tau_overrides(taus)

    def taus(self, params=None) -> dict[str, float]:
        """``{sampler name: tau}`` of a parameter vector or overrides."""
        return self.samplers.taus(self.params.names, self._p(params))

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the components of ``z``."""
        return self.hybrid.state_names

    @property
    def n_z(self) -> int:
        """Dimension of ``z``."""
        return self.hybrid.n_x

    def part(self, z: np.ndarray, name: str) -> np.ndarray:
        """The part ``name`` (e.g. ``"X"``) of a state vector or of rows of states."""
        return np.asarray(z)[..., self.slices[name]]

    def param_values(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter vector with named overrides (see :meth:`ParameterSet.values`)."""
        return self.params.values(overrides)

    def initial_state(self, X0, P0, T0, *, S0=None, R0=None, t0: float = 0.0, params=None) -> np.ndarray:
        """A consistent initial state ``z0``.

        Both samplers are taken to have just sampled at ``t0`` (timers zero,
        held samples equal to the current signals, so ``e_m = e_u = 0`` in
        the ``"held"`` reading).  ``S0`` defaults to ``Ya(X0)`` and ``R0`` to
        ``Yc`` at ``t0`` (needed only when the interface state is not a copy
        of its input).

        Parameters
        ----------
        X0, P0, T0 : array_like
            Initial plant, performance and trust states.
        S0, R0 : array_like, optional
            Initial interface states.
        t0 : float
            Initial time.
        params : array_like or mapping, optional
            Parameter vector or overrides.

        Returns
        -------
        numpy.ndarray
        """
        p = self._p(params)
        X0 = self._sized(X0, "X")
        Ya0 = np.asarray(self.dynamics.h_a(X0, self._arg(self.dynamics, p))).ravel()
        S0 = Ya0 if S0 is None else self._sized(S0, "S")
        ms0 = np.asarray(self.status.protocol.initial_memory(S0, Ya0, t0)).ravel()
        Ys0 = np.asarray(self.status.h_s(S0, self._arg(self.status, p))).ravel()
        T0, P0 = self._sized(T0, "T"), self._sized(P0, "P")
        Yc0 = np.asarray(self.trust.h_c(Ys0, T0, self._arg(self.trust, p))).ravel()
        if self.commander.protocol.is_direct:
            R0 = mr0 = np.zeros(0)
        else:
            R0 = Yc0 if R0 is None else self._sized(R0, "R")
            mr0 = np.asarray(self.commander.protocol.initial_memory(R0, Yc0, t0)).ravel()
        return np.concatenate([X0, S0, ms0, P0, T0, R0, mr0, np.zeros(len(self.samplers))])

    def evaluate(self, name: str, t: float, z, params=None) -> np.ndarray:
        """Evaluate the named compiled Function at one point."""
        if name not in self.functions:
            raise ParameterError(f"no function {name!r}; available: {', '.join(self.functions)}")
        return np.asarray(self.functions[name](t, z, self._p(params))).ravel()

    def _p(self, params) -> np.ndarray:
        if params is None or isinstance(params, Mapping):
            return self.params.values(params)
        p = np.asarray(params, dtype=float).ravel()
        if p.size != len(self.params):
            raise ParameterError(f"parameter vector has {p.size} entries; the model has {len(self.params)}")
        return p

    @staticmethod
    def _arg(block, p):
        return p if block.params is not None else np.zeros(0)

    def _sized(self, v, part: str) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        n = self.slices[part].stop - self.slices[part].start
        if arr.size == 1 and n > 1:
            arr = np.full(n, arr[0])
        if arr.size != n:
            raise ModelDimensionError(f"initial {part} has {arr.size} entries; the model has {n}")
        return arr


def _check_params(params: ParameterSet, *blocks) -> None:
    for b in blocks:
        bp = getattr(b, "params", None)
        if bp is not None and bp is not params:
            raise ModelDefinitionError(
                f"{type(b).__name__} was built with a different ParameterSet; build every block with the same one"
            )


def _check_dims(cmd, dyn, st, perf, tr) -> None:
    checks = [
        (cmd.n_r, dyn.n_r, "R (commander interface state)", "the reference input of the system dynamics"),
        (st.protocol.n_input, dyn.n_y, "the status interface input", "Ya"),
        (perf.n_ys, st.h_s.size1_out(0), "the Ys input of performance estimation", "Ys"),
        (tr.f_c.size1_in(0), perf.f_p.size1_out(0), "the P input of trust", "P"),
        (tr.h_c.size1_in(0), st.h_s.size1_out(0), "the Ys input of h_c", "Ys"),
        (cmd.protocol.n_input, tr.h_c.size1_out(0), "the commander interface input", "Yc"),
    ]
    for a, b, what, other in checks:
        if a != b:
            raise ModelDimensionError(f"{what} has dimension {a} but {other} has dimension {b}")


def assemble(
    name: str,
    *,
    commander: CommanderInterface,
    dynamics: SystemDynamics,
    status: StatusInterface,
    performance: PerformanceEstimation,
    trust: CommanderTrust,
    plant_trigger: TriggerRule,
    commander_trigger: TriggerRule | None,
    params: ParameterSet,
    outputs: Mapping[str, Callable[[Signals], ca.SX]] | None = None,
    jump_order: tuple[str, str] = SAMPLERS,
) -> ClosedLoop:
    """Connect the five subsystems and compile the closed loop.

    Parameters
    ----------
    name : str
        Model name.
    commander, dynamics, status, performance, trust : blocks
        The subsystems (all built with ``params``).
    plant_trigger, commander_trigger : TriggerRule
        Trigger rules; their ``tau`` names must be parameters.  With a
        :func:`~hai_analysis.blocks.direct` commander interface the
        commander trigger must be ``None`` (one sampler).
    params : ParameterSet
        The model's parameters.
    outputs : mapping, optional
        Extra scalar outputs ``{name: rule(signals) -> SX}`` recorded by the simulator.
    jump_order : tuple of str
        Order of the two successive jumps when both samplers are due.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    ModelDimensionError
        If connected signals disagree in dimension.
    ModelDefinitionError
        If blocks use different parameter sets or a trigger is not scalar.
    """
    if not isinstance(name, str) or not name.isidentifier():
        fix = "".join(c if c.isalnum() else "_" for c in str(name)).lstrip("0123456789_") or "my_model"
        raise ModelDefinitionError(f"model name {name!r} must be an identifier (letters, digits and underscores, "
                                   f"not starting with a digit; CasADi names Functions after it). Fix: use {fix!r}")
    _check_params(params, dynamics, status, performance, trust, commander.protocol, status.protocol)
    _check_dims(commander, dynamics, status, performance, trust)
    if status.protocol.is_direct:
        raise ModelDefinitionError("the status interface cannot be direct: the plant sampler is the loop's sampler")
    one = commander.protocol.is_direct
    if one != (commander_trigger is None):
        raise ModelDefinitionError("a direct commander interface has no sampler: give commander_trigger=None; "
                                   "a sampled commander interface needs a commander_trigger")
    rules = (plant_trigger,) if one else (plant_trigger, commander_trigger)
    for rule in rules:
        if rule.tau not in params:
            raise ModelDefinitionError(f"trigger '{rule.name}' uses tau parameter {rule.tau!r}, which is not in the model")
    if len({r.tau for r in rules}) != len(rules):
        raise ModelDefinitionError(f"the two samplers share the tau parameter {plant_trigger.tau!r}; give each its own")
    if sorted(jump_order) != sorted(SAMPLERS):
        raise ModelDefinitionError(f"jump_order must be a permutation of {SAMPLERS}; got {jump_order}")

    sp, cp = status.protocol, commander.protocol
    sizes = dict(X=dynamics.n_x, S=sp.n_state, m_s=sp.n_memory, P=performance.f_p.size1_out(0),
                 T=trust.f_c.size1_out(0), R=cp.n_state, m_r=cp.n_memory, eta_p=1, eta_c=0 if one else 1)
    slices, start = {}, 0
    for part in _PARTS:
        slices[part] = slice(start, start + sizes[part])
        start += sizes[part]
    state_names = (dynamics.state_names + status.names + tuple(f"s.{m}" for m in sp.memory_names)
                   + performance.names + trust.names + commander.names
                   + tuple(f"r.{m}" for m in cp.memory_names) + (("eta_p",) if one else ("eta_p", "eta_c")))
    if len(set(state_names)) != len(state_names):
        raise ModelDefinitionError(f"state names clash across blocks: {state_names}")

    t, z, p = ca.SX.sym("t"), ca.SX.sym("z", start), params.symbol
    pz = {k: z[s] for k, s in slices.items()}

    def arg(block):
        return p if block.params is not None else empty()

    Ya = dynamics.h_a(pz["X"], arg(dynamics))
    Ys = status.h_s(pz["S"], arg(status))
    Yc = trust.h_c(Ys, pz["T"], arg(trust))
    R_sig = Yc if one else pz["R"]               # a direct interface passes Yc through
    E_a, E_c = dynamics.env(t, arg(dynamics)), trust.env(t, arg(trust))
    e_m = sp.sampling_error(Ya, pz["S"], pz["m_s"])
    e_u = empty() if one else cp.sampling_error(Yc, pz["R"], pz["m_r"])
    sig = Signals(t=t, X=pz["X"], S=pz["S"], P=pz["P"], T=pz["T"], R=R_sig, eta_p=pz["eta_p"],
                  eta_c=pz["eta_c"], Ya=Ya, Ys=Ys, Yc=Yc, E_a=E_a, E_c=E_c, e_m=e_m, e_u=e_u, params=params)

    dS, dms = sp.flow(Ya, pz["S"], pz["m_s"], t, arg(sp))
    dR, dmr = (empty(), empty()) if one else cp.flow(Yc, pz["R"], pz["m_r"], t, arg(cp))
    timers = ca.DM.ones(sizes["eta_p"] + sizes["eta_c"])
    flow = ca.vertcat(dynamics.f_a(R_sig, E_a, pz["X"], arg(dynamics)), dS, dms,
                      performance.f_p(Ys, pz["P"], arg(performance)),
                      trust.f_c(pz["P"], E_c, pz["T"], arg(trust)), dR, dmr, timers)
    S_plus, ms_plus = sp.jump(Ya, pz["S"], pz["m_s"], t, arg(sp))
    G1 = ca.vertcat(pz["X"], S_plus, ms_plus, pz["P"], pz["T"], pz["R"], pz["m_r"], 0, pz["eta_c"])
    jumps_z = {"G1": G1}
    if not one:
        R_plus, mr_plus = cp.jump(Yc, pz["R"], pz["m_r"], t, arg(cp))
        jumps_z["G2"] = ca.vertcat(pz["X"], pz["S"], pz["m_s"], pz["P"], pz["T"], R_plus, mr_plus, pz["eta_p"], 0)

    trig = {}
    roles = ((plant_trigger, ("V_p", "W_p"), e_m, pz["eta_p"]),
             (commander_trigger, ("V_c", "W_u"), e_u, pz["eta_c"]))[: len(rules)]
    for rule, (vn, wn), e, eta in roles:
        V, W = as_column(rule.V(sig), vn), as_column(rule.W(e), wn)
        if V.numel() != 1 or W.numel() != 1:
            raise ModelDefinitionError(f"trigger '{rule.name}': V and W must be scalar")
        trig[vn], trig[wn] = V, W
        tau = params[rule.tau]
        trig["guard_" + vn] = ca.fmin(eta - tau, W - V)       # D_i = {eta >= tau} ∩ {V <= W}
        trig["margin_" + vn] = ca.fmax(tau - eta, V - W)      # C_i = {eta <= tau} ∪ {V >= W}

    extra = {k: as_column(rule(sig), k) for k, rule in (outputs or {}).items()}
    for k, v in extra.items():
        if v.numel() != 1:
            raise ModelDefinitionError(f"output {k!r} must be scalar; got {v.numel()} entries")
    vw_names = tuple(n for vn_wn, _e, _eta in ((r[1], r[2], r[3]) for r in roles) for n in vn_wn)
    out_names = (dynamics.output_names + status.output_names + trust.output_names
                 + tuple(f"e_m_{k}" for k in range(e_m.numel())) + tuple(f"e_u_{k}" for k in range(e_u.numel()))
                 + vw_names + tuple(extra))
    y = ca.vertcat(Ya, Ys, Yc, e_m, e_u, *(trig[k] for k in vw_names), *extra.values())

    ins, names = [t, z, p], ["t", "z", "p"]
    F = {k: freeze(k, ins, names, [v], [k]) for k, v in dict(
        flow=flow, **jumps_z, **{k: trig[k] for k in vw_names},
        e_m=e_m, e_u=e_u, Ya=Ya, Ys=Ys, Yc=Yc, E_a=E_a, E_c=E_c, outputs=y).items()}
    record = SamplerSet([Sampler(nm, rule.tau, timer, jm, vn, wn, en, k) for k, (nm, rule, timer, jm, (vn, wn), en)
                         in enumerate(zip(SAMPLERS, rules, ("eta_p", "eta_c"), ("G1", "G2"),
                                          (("V_p", "W_p"), ("V_c", "W_u")), ("e_m", "e_u")))])
    guards = {smp.name: freeze(f"guard_{smp.name}", ins, names, [trig["guard_" + smp.V]], ["d"]) for smp in record}
    margin = freeze("flow_margin", ins, names, [ca.vertcat(*(trig["margin_" + smp.V] for smp in record))], ["c"])
    order = tuple(SAMPLERS.index(s) for s in jump_order) if not one else (0,)
    hybrid = HybridSystem(
        name=name, state_names=state_names, flow=F["flow"],
        jumps=tuple(JumpComponent(smp.name, guards[smp.name], F[smp.jump]) for smp in record),
        flow_margin=margin, param_names=params.names, param_values=params.defaults,
        outputs=F["outputs"], output_names=out_names, jump_order=order,
    )
    symbols = MappingProxyType(dict(t=t, z=z, p=p, **{f"sig_{k}": v for k, v in
                                                     dict(Ya=Ya, Ys=Ys, Yc=Yc, e_m=e_m, e_u=e_u).items()}))
    return ClosedLoop(name, dynamics, status, performance, trust, commander, plant_trigger, commander_trigger,
                      params, MappingProxyType(slices), MappingProxyType(F), hybrid, symbols, record,
                      MappingProxyType(dict(outputs or {})))
