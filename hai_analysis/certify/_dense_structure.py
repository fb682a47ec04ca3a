"""Which offset components the dense blocks keep, found from the loop itself (no model hook).

Three generic reductions of the block states ``[x_p, e_m, w_p]``, ``[x_c, e_u, w_c]``,
each checked, each stated in the certificate's region record:

``fixed`` (given by the problem)
    components held at zero: the certificate is about the subspace where they
    vanish.  Its invariance is proved structurally: with those components set
    to zero, their flow and every jump's value for them are CasADi expressions
    that are identically zero (e.g. the example's likelihoods ``S1' = 0``,
    ``S1+ = S1 ⊙ Ya_1`` on ``S1 = 0``: "every survivor found").
``copies`` (found)
    an interface state that holds a copy of the sample, ``w_k' = 0`` and
    ``w_k+ = y_k`` at a plant sample while the error is reset (a ZOH component
    of a custom protocol, such as the example's held cohesion ``S2``).  Then
    ``w_k - S*_k = e_k + y_k(x) - S*_k`` holds after the first plant sample
    (its flow and its jumps keep it), so ``w_k`` is not a state of its own:
    it is substituted, and the jumps become reset/keep maps.  The jump
    identity is checked at :data:`JUMP_CHECK_POINTS` random points.
``dropped`` (found)
    a component that no other kept component reads, in its flow or in any
    jump (structural dependence in CasADi, repeated until every kept
    component is read by another): the kept components evolve without it,
    so the certificate is about the others and says nothing about it (the
    example's survivor errors, driven by the path and read by nothing once
    ``S1 = 0``).  The trigger rules of design mode use kept components only.
    A component that is read but whose flow does not vanish on the set
    leaves the set non-invariant, and the pipeline says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._errors import CertificateError, ParameterError

__all__ = ["DenseStructure", "dense_structure", "block_indices", "COPY_TOL", "JUMP_CHECK_POINTS", "JUMP_CHECK_SEED"]

#: A held-copy identity holds when it matches to this, relative to ``max(1, |q|)``.
COPY_TOL = 1e-12
#: Random points of the box at which the reset/keep structure of every jump is checked.
JUMP_CHECK_POINTS = 64
#: Seed of those points.
JUMP_CHECK_SEED = 0


def block_indices(oc) -> dict[str, tuple[int, ...]]:
    """Indices into ``q`` of ``xi_p = [x_p, e_m, w_p]`` and ``xi_c = [x_c, e_u, w_c]``."""
    s = oc.slices

    def rng(*keys):
        return tuple(i for k in keys for i in range(s[k].start, s[k].stop))

    return {"plant": rng("x_p", "e_m", "w_p"), "commander": rng("x_c", "e_u", "w_c")}


@dataclass(frozen=True)
class DenseStructure:
    """The kept block states and how the others are determined.

    Attributes
    ----------
    plant, commander : tuple of int
        Indices into ``q`` of the kept block states.
    fixed : tuple of int
        Components held at zero (the problem's invariant subspace).
    copies : dict
        ``{w index: (e index, y index)}``: ``w = e + y(x) - S*``.
    dropped : tuple of int
        Components read by no kept one.
    """

    plant: tuple[int, ...]
    commander: tuple[int, ...]
    fixed: tuple[int, ...]
    copies: dict
    dropped: tuple[int, ...]

    @property
    def kept(self) -> tuple[int, ...]:
        """Plant then commander indices."""
        return self.plant + self.commander

    def embed(self, loop, oc, t, xi, params):
        """``q`` (SX) from the kept states ``xi``: fixed and dropped at 0, copies substituted."""
        q = ca.SX.zeros(len(oc.names))
        for k, i in enumerate(self.kept):
            q[i] = xi[k]
        if self.copies:
            y = _outputs(loop, oc, t, q, params)
            for w, (e, j) in self.copies.items():
                q[w] = q[e] + y[j] - float(oc.operating_point.S[w - oc.slices["w_p"].start])
        return q

    def record(self, names) -> dict:
        """JSON-ready description for the certificate's region record."""
        return {"fixed": [names[i] for i in self.fixed], "dropped": [names[i] for i in self.dropped],
                "copies": {names[w]: names[e] for w, (e, _j) in self.copies.items()}}


def _outputs(loop, oc, t, q, params):
    """The plant output ``Ya`` at ``q`` (what a plant sample copies)."""
    z = oc.from_q(t, q, params)
    return loop.dynamics.h_a(z[loop.slices["X"]], params)


def _structurally_zero(expr) -> bool:
    return all(expr[k].is_zero() for k in range(expr.numel()))


def _resolve(oc, names) -> tuple[int, ...]:
    out = []
    for nm in names:
        if nm not in oc.names:
            raise ParameterError(f"fixed component {nm!r} is not a component of the offset coordinates; they are "
                                 f"{', '.join(oc.names)}")
        out.append(oc.names.index(nm))
    return tuple(out)


def dense_structure(loop, oc, params, fixed_names) -> DenseStructure:
    """Find the kept block states of ``loop`` in the offsets ``oc`` (module docstring)."""
    idx = block_indices(oc)
    n_q = len(oc.names)
    t, q = ca.SX.sym("t"), ca.SX.sym("q", n_q)
    p = np.asarray(params, float)
    fixed = _resolve(oc, fixed_names)
    zero_fixed = ca.substitute(q, ca.vertcat(*[q[i] for i in fixed]), ca.DM.zeros(len(fixed))) if fixed else q
    dq = oc.flow(t, zero_fixed, p)
    if fixed:
        bad = [oc.names[i] for i in fixed if not _structurally_zero(dq[i])]
        for smp in loop.samplers:
            qp = oc.jump(smp.name)(t, zero_fixed, p)
            bad += [f"{oc.names[i]} (at a {smp.name} sample)" for i in fixed if not _structurally_zero(qp[i])]
        if bad:
            raise CertificateError(f"the subspace where {', '.join(oc.names[i] for i in fixed)} vanish is not "
                                   f"invariant: with them at zero, {', '.join(bad)} is not identically zero")
    sw, se = oc.slices["w_p"], oc.slices["e_m"]
    copies = {}
    if loop.status.protocol.error == "held" and "plant" in loop.samplers.names:
        rng = np.random.default_rng(JUMP_CHECK_SEED)
        G = oc.jump("plant")
        n_s = min(sw.stop - sw.start, se.stop - se.start)
        for k in range(n_s):
            w, e = sw.start + k, se.start + k
            if w in fixed or not _structurally_zero(dq[w]):
                continue
            ok = True
            for _ in range(JUMP_CHECK_POINTS):
                qs = rng.uniform(-1.0, 1.0, n_q) * 0.1
                qs[list(fixed)] = 0.0
                tt = float(rng.uniform(0.0, 30.0))
                after = np.asarray(G(tt, qs, p)).ravel()
                y = np.asarray(_outputs(loop, oc, tt, after, p)).ravel()
                want = y[k] - float(oc.operating_point.S[k])
                if abs(after[w] - want) > COPY_TOL * max(1.0, np.linalg.norm(qs)) or abs(after[e]) > COPY_TOL:
                    ok = False
                    break
            if ok:
                copies[w] = (e, k)
    keep = [i for b in ("plant", "commander") for i in idx[b] if i not in fixed and i not in copies]
    dropped: list[int] = []
    while True:
        st = DenseStructure(tuple(i for i in idx["plant"] if i in keep),
                            tuple(i for i in idx["commander"] if i in keep), fixed, copies, tuple(dropped))
        reads = _readers(loop, oc, p, st)
        drop = [i for i in st.kept if not (reads[i] - {i})]
        if not drop:
            return st
        dropped += drop
        keep = [i for i in keep if i not in drop]


def _readers(loop, oc, p, st: DenseStructure) -> dict[int, set]:
    """``{j: kept components whose flow or jump depends on q_j}``, in the kept states (structural)."""
    t, xi = ca.SX.sym("t"), ca.SX.sym("xi", len(st.kept))
    q = st.embed(loop, oc, t, xi, p)
    kept = list(st.kept)
    exprs = [oc.flow(t, q, p)[kept]] + [oc.jump(s.name)(t, q, p)[kept] for s in loop.samplers]
    out = {j: set() for j in kept}
    for ex in exprs:
        rows, cols = ca.jacobian(ex, xi).sparsity().get_triplet()
        for i, j in zip(rows, cols):
            out[kept[j]].add(kept[i])
    return out
