"""Everything a certificate validation builds once: the model, its coordinates, the certified functions.

:class:`CertificateContext` holds the loop (rebuilt from the certificate's
record for built-in models, or given), the offset coordinates at the
certified set, the blocks' coordinates and completion hook, the Lyapunov
functions the certificate claims, and two re-assemblies of the model's own
blocks: with the certificate's trigger rules (sampler ``i`` samples when
``eta_i >= tau_i`` and ``xi_i' Gamma_i xi_i >= 0``) and with periodic ones
(``V = W = 0``: a sample every ``tau_i``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._errors import CertificateError, ParameterError
from ..blocks import TriggerRule
from ..certify import BlockCoordinates, CertificateLyapunov, CertifySettings, problem_blocks

__all__ = ["CertificateContext", "context_for", "certificate_triggers", "periodic_rules", "PERIODIC_V"]


def _signal_of(oc, op, index: int, s):
    """The offset coordinate ``q[index]`` written with the signals ``s`` of a trigger rule."""
    for key, sl in oc.slices.items():
        if sl.start <= index < sl.stop:
            k = index - sl.start
            if key == "x_p":
                Xs = op.X(s.t, s.params.symbol) if isinstance(op.X, ca.Function) else ca.DM(np.ravel(op.X))
                return s.X[k] - Xs[k]
            if key == "x_c":
                star = np.r_[np.ravel(op.P), np.ravel(op.T)]
                return ca.vertcat(s.P, s.T)[k] - star[k]
            if key == "e_m":
                return s.e_m[k]
            if key == "e_u":
                return s.e_u[k]
            raise CertificateError(f"the certificate's trigger reads {oc.names[index]}, interface memory that a trigger "
                                   "rule cannot see; its own trigger cannot be simulated")
    raise CertificateError(f"index {index} is not a component of the offset coordinates")


def _form(rec: dict, y):
    """``xi' Gamma xi`` with the reduced ``xi`` of a block (decoupled state = isotropic remainder)."""
    G = np.asarray(rec["trigger"], float)
    coords = BlockCoordinates.from_dict(rec["coordinates"])
    if coords.decoupled is None and coords.scale is None:
        r = ca.mtimes(ca.DM(np.asarray(coords.lift, float)).T, y)
        return ca.bilin(ca.DM(G), r, r)
    xi = coords.xi_sym(y)
    return ca.bilin(ca.DM(G), xi, xi)


def certificate_triggers(cert, loop, oc, op):
    """``(plant_rule, commander_rule)`` implementing the certificate's trigger forms on ``loop``'s samplers."""
    rules = []
    for smp in loop.samplers:
        rec = cert.blocks[smp.name]
        idx = list(rec["coordinates"]["q_index"])

        def V(s, rec=rec, idx=idx):
            y = ca.vertcat(*[_signal_of(oc, op, i, s) for i in idx])
            return -_form(rec, y)             # sample when -form <= 0, i.e. xi' Gamma xi >= 0

        rules.append(TriggerRule(V, lambda e: ca.SX(0), tau=smp.tau, name=smp.name))
    return tuple(rules)


@dataclass
class CertificateContext:
    """Built once per certificate (see the module docstring)."""

    cert: object
    loop: object
    oc: object
    op: object
    params: np.ndarray
    data: object
    lyap: CertificateLyapunov
    trigger_loop: object
    periodic_loop: object

    @property
    def timers(self) -> tuple[str, ...]:
        """Timer state names, in sampler order."""
        return tuple(s.timer for s in self.loop.samplers)

    @property
    def block_index(self) -> list[int]:
        """Indices of ``q`` that the two blocks' coordinates use."""
        return list(self.lyap.plant.coords.q_index) + list(self.lyap.commander.coords.q_index)

    @property
    def n_directions(self) -> int:
        """Dimension of the space initial directions are drawn from."""
        return len(self.block_index)

    def params_with(self, taus: dict) -> np.ndarray:
        """The parameter vector with the samplers' taus set."""
        return self.loop.param_values({**dict(zip(self.loop.params.names, self.params)), **self.loop.tau_overrides(taus)})

    def q_rows(self, traj) -> np.ndarray:
        """Offset coordinates of every point of an arc."""
        F = self.oc.to_q.map(traj.t.size)
        return np.asarray(F(traj.t[None, :], traj.x.T, self.params)).T

    def region_norm(self, q: np.ndarray) -> np.ndarray:
        """The region's norm of its components, per row."""
        reg = self.cert.region
        idx = [self.oc.names.index(n) for n in reg["components"]]
        x = np.atleast_2d(q)[:, idx]
        return np.max(np.abs(x), axis=1) if reg["norm"] == "max" else np.linalg.norm(x, axis=1)

    def state_from(self, direction: np.ndarray, level: float) -> np.ndarray:
        """The state ``z`` with block coordinates along ``direction`` at ``U = level * sublevel`` (timers 0)."""
        q = np.zeros(len(self.oc.names))
        q[self.block_index] = direction
        if self.data.complete is not None:
            q = self.data.complete(q, self.params)
        q[self.block_index] *= np.sqrt(level * self.cert.region["sublevel"] / max(float(self.lyap.U(q)[0]), 1e-300))
        if self.data.complete is not None:
            q = self.data.complete(q, self.params)
        return np.asarray(self.oc.from_q(0.0, q, self.params)).ravel()

    def initial_state(self, rng) -> np.ndarray:
        """A random state with ``U(q0) <= sublevel`` (uniform level)."""
        n = self.n_directions
        return self.state_from(rng.normal(size=n) / np.sqrt(n), rng.uniform() ** (1.0 / n))


#: ``V`` of the periodic re-assembly (``W = 0``): the guard ``min(eta - tau, W - V)`` is ``min(eta - tau, 1)``,
#: so a sample is due exactly when the timer reaches ``tau``.  With ``V = W = 0`` the guard was 0 on the whole
#: jump side, which gave the dense event locator a zero slope and a bisection of about 34 steps per event
#: (measured: about half the simulation time of a validation; sample times move by 3e-12 s).
PERIODIC_V = -1.0


def periodic_rules(loop) -> tuple:
    """Trigger rules that sample every sampler of ``loop`` exactly every ``tau_i``."""
    return tuple(TriggerRule(lambda s: ca.SX(PERIODIC_V), lambda e: ca.SX(0), tau=smp.tau, name=smp.name)
                 for smp in loop.samplers)


def context_for(cert, loop=None, problem=None) -> CertificateContext:
    """Build the :class:`CertificateContext` of a certified two-sampler certificate."""
    if loop is None:
        from ..library import rebuild

        _spec, loop, problem = rebuild(cert.model, mode=cert.mode)
    if len(loop.samplers) != 2:
        raise ParameterError(f"{loop.name} has {len(loop.samplers)} sampler(s); this validator is for two-sampler "
                             "certificates (one-sampler loops: validate_linear_certificate)")
    from ..certify import CertificationProblem

    problem = problem or CertificationProblem()
    if loop.fingerprint(problem.params) != cert.fingerprint:
        raise ParameterError("the certificate's fingerprint does not match the model; verify it first")
    settings = CertifySettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in cert.settings.items()})
    p, op, oc, data = problem_blocks(loop, problem, settings, float(cert.region["radius"]))
    lyap = CertificateLyapunov.from_certificate(cert, oc)
    # check mode certifies the model's own trigger rules; design mode the certificate's
    trig = loop if cert.mode == "check" else loop.with_triggers(*certificate_triggers(cert, loop, oc, op))
    per = loop.with_triggers(*periodic_rules(loop))
    return CertificateContext(cert, loop, oc, op, p, data, lyap, trig, per)
