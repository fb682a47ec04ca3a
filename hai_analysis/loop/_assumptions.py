"""Checker of the paper's Assumptions 1–6 for a compiled closed loop.

Two readings (docs/model.md, assumption checker):

* **hybrid basic conditions** (Goebel–Sanfelice–Teel), the reading that
  makes the theory work and the one that decides ``holds``/``fails``:
  closed flow and jump sets, flow map continuous (hence outer
  semicontinuous, locally bounded and, being single-valued, convex-valued),
  jump maps continuous; ``h_a``, ``h_s``, ``h_c`` continuously
  differentiable (the error dynamics need their Jacobians).
* **literal convexity** ("jointly convex" maps), reported as information:
  midpoint convexity is tested on sampled pairs of points and the first
  violation is given as a witness.

Evidence is structural where it can be (the operations in the compiled
CasADi graph: ``sign``, ``floor``, ``if_else``, ``fmod``, comparisons, ...
are discontinuous; ``fabs``, ``fmin``, ``fmax``, ``sqrt`` may be
non-differentiable) and numerical where it must be (Jacobians evaluated at
sample points, non-finite entries giving a witness point).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ._closed_loop import ClosedLoop

__all__ = ["CheckStatus", "AssumptionResult", "AssumptionReport", "check_assumptions"]

#: CasADi operations whose result jumps (discontinuous maps).
DISCONTINUOUS_OPS = {getattr(ca, n): n[3:].lower() for n in (
    "OP_SIGN", "OP_FLOOR", "OP_CEIL", "OP_FMOD", "OP_REMAINDER", "OP_IF_ELSE_ZERO", "OP_LT", "OP_LE",
    "OP_EQ", "OP_NE", "OP_NOT", "OP_AND", "OP_OR", "OP_COPYSIGN") if hasattr(ca, n)}
#: Operations that are continuous but may fail to be differentiable somewhere.
NONSMOOTH_OPS = {getattr(ca, n): n[3:].lower() for n in ("OP_FABS", "OP_FMIN", "OP_FMAX", "OP_SQRT")
                 if hasattr(ca, n)}
#: Number of random pairs used by the literal-convexity test.
CONVEXITY_PAIRS = 200
#: Tolerance of the midpoint-convexity test.
CONVEXITY_TOL = 1e-9
#: Relative size of the sampling box around the given points.
SAMPLE_SPREAD = 1.0


class CheckStatus(enum.Enum):
    """Outcome of one check."""

    HOLDS = "holds"
    FAILS = "fails"
    NOT_CHECKED = "not checked here"


@dataclass(frozen=True)
class AssumptionResult:
    """One condition of one assumption.

    Attributes
    ----------
    assumption : int
        Paper's assumption number (1–7); 0 for the closed-loop basic
        conditions (which Assumptions 1–6 are meant to imply).
    block : str
        Subsystem or map concerned.
    condition : str
        What is checked.
    reading : str
        ``"basic conditions"`` (decides) or ``"literal convexity"`` (information).
    status : CheckStatus
    evidence : str
        Why: operations found, points tested, the violated inequality.
    witness : dict or None
        A point where the condition fails.
    """

    assumption: int
    block: str
    condition: str
    reading: str
    status: CheckStatus
    evidence: str
    witness: dict | None = None


@dataclass(frozen=True)
class AssumptionReport:
    """All results of :func:`check_assumptions`."""

    model: str
    results: tuple[AssumptionResult, ...] = field(default_factory=tuple)

    @property
    def holds(self) -> bool:
        """Whether every basic-conditions check holds."""
        return all(r.status is not CheckStatus.FAILS for r in self.results if r.reading == "basic conditions")

    def failures(self, reading: str = "basic conditions") -> tuple[AssumptionResult, ...]:
        """Results that fail under ``reading``."""
        return tuple(r for r in self.results if r.reading == reading and r.status is CheckStatus.FAILS)

    def to_pandas(self):
        """One row per result."""
        import pandas as pd

        return pd.DataFrame([{"assumption": r.assumption, "block": r.block, "condition": r.condition,
                              "reading": r.reading, "status": r.status.value, "evidence": r.evidence,
                              "witness": r.witness} for r in self.results])

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        def clean(w):
            return None if w is None else {k: np.asarray(v).tolist() for k, v in w.items()}
        return {"model": self.model, "holds": self.holds,
                "results": [{"assumption": r.assumption, "block": r.block, "condition": r.condition,
                             "reading": r.reading, "status": r.status.value, "evidence": r.evidence,
                             "witness": clean(r.witness)} for r in self.results]}

    def __str__(self) -> str:
        lines = [f"Assumptions 0 (closed loop) and 1-7 for '{self.model}' (basic conditions decide; literal convexity is information)"]
        for r in self.results:
            lines.append(f"  A{r.assumption} {r.block:<22} {r.condition:<38} [{r.reading}] {r.status.value}: {r.evidence}")
        return "\n".join(lines)


def _ops(fun: ca.Function, table: dict) -> list[str]:
    found = {table[fun.instruction_id(k)] for k in range(fun.n_instructions()) if fun.instruction_id(k) in table}
    return sorted(found)


def _continuity(assumption, block, name, fun) -> AssumptionResult:
    bad = _ops(fun, DISCONTINUOUS_OPS)
    if bad:
        return AssumptionResult(assumption, block, f"{name} continuous", "basic conditions", CheckStatus.FAILS,
                                f"discontinuous operations in {fun.name()}: {', '.join(bad)}")
    return AssumptionResult(assumption, block, f"{name} continuous", "basic conditions", CheckStatus.HOLDS,
                            f"{fun.name()} is built from continuous operations only")


def _samples(points: np.ndarray, n: int, rng) -> np.ndarray:
    scale = SAMPLE_SPREAD * (1.0 + np.abs(points).max(axis=0))
    base = points[rng.integers(0, len(points), n)]
    return base + scale * rng.uniform(-1.0, 1.0, base.shape)


def _call(fun: ca.Function, args) -> np.ndarray:
    """Evaluate ``fun`` and concatenate all its outputs into one vector."""
    out = fun(*args)
    outs = out if isinstance(out, tuple) else (out,)
    return np.concatenate([np.asarray(o, dtype=float).ravel() for o in outs])


def _differentiability(assumption, block, name, fun, arg_sets, rng) -> AssumptionResult:
    """``fun`` is C^1 in its first input: structural scan plus Jacobians at sample points."""
    x = ca.SX.sym("x", fun.size1_in(0))
    others = [ca.SX.sym(f"a{i}", fun.size1_in(i)) for i in range(1, fun.n_in())]
    out = fun(x, *others)
    out = ca.vertcat(*out) if isinstance(out, tuple) else out
    J = ca.Function("J", [x, *others], [ca.jacobian(out, x)])
    suspects = _ops(fun, NONSMOOTH_OPS)
    for point in arg_sets:
        val = np.asarray(J(*point))
        if not np.all(np.isfinite(val)):
            return AssumptionResult(assumption, block, f"{name} continuously differentiable", "basic conditions",
                                    CheckStatus.FAILS, f"Jacobian of {fun.name()} is not finite at the witness point"
                                    + (f" (non-smooth operations: {', '.join(suspects)})" if suspects else ""),
                                    {fun.name_in(0): point[0]})
    note = f"; operations that may be non-smooth: {', '.join(suspects)}" if suspects else ""
    return AssumptionResult(assumption, block, f"{name} continuously differentiable", "basic conditions",
                            CheckStatus.HOLDS, f"finite Jacobian at {len(arg_sets)} sample points{note}")


def _convexity(assumption, block, name, fun, arg_sets, rng) -> AssumptionResult:
    """Midpoint convexity, jointly in all non-parameter inputs, per output component."""
    n_in = fun.n_in() - 1  # last input is p
    for _ in range(CONVEXITY_PAIRS):
        a, b = arg_sets[rng.integers(len(arg_sets))], arg_sets[rng.integers(len(arg_sets))]
        p = a[-1]
        mid = [(a[i] + b[i]) / 2 for i in range(n_in)] + [p]
        fa, fb, fm = _call(fun, [*a[:n_in], p]), _call(fun, [*b[:n_in], p]), _call(fun, mid)
        gap = fm - (fa + fb) / 2
        k = int(np.argmax(gap)) if gap.size else 0
        if gap.size and gap[k] > CONVEXITY_TOL * (1 + abs(fm[k])):
            return AssumptionResult(assumption, block, f"{name} jointly convex", "literal convexity", CheckStatus.FAILS,
                                    f"component {k}: f(midpoint) exceeds the chord by {gap[k]:.3g}",
                                    {"a": np.concatenate([np.ravel(v) for v in a[:n_in]]),
                                     "b": np.concatenate([np.ravel(v) for v in b[:n_in]]), "component": np.array(k)})
    return AssumptionResult(assumption, block, f"{name} jointly convex", "literal convexity", CheckStatus.HOLDS,
                            f"midpoint convexity held on {CONVEXITY_PAIRS} sampled pairs")


def check_assumptions(loop: ClosedLoop, points=None, *, params=None, t: float = 0.0, n_samples: int = 64,
                      seed: int = 0) -> AssumptionReport:
    """Check Assumptions 1–6 (and name Assumption 7) for ``loop``.

    Parameters
    ----------
    loop : ClosedLoop
    points : array_like, optional
        States ``z`` (rows) around which to sample; they are also tested
        themselves (put the initial states of interest here: witnesses are
        often there).  Default: the zero state.
    params : mapping or array, optional
        Parameter values.
    t : float
        Time at which time-dependent inputs are evaluated.
    n_samples : int
        Number of random sample states.
    seed : int
        Seed of the sample generator.

    Returns
    -------
    AssumptionReport
    """
    rng = np.random.default_rng(seed)
    p = loop._p(params)
    pts = np.atleast_2d(np.zeros(loop.n_z) if points is None else np.asarray(points, dtype=float))
    zs = np.vstack([pts, _samples(pts, n_samples, rng)])
    sl, F = loop.slices, loop.functions
    sig = {k: np.array([np.asarray(F[k](t, z, p)).ravel() for z in zs]) for k in ("Ya", "Ys", "Yc", "E_a", "E_c")}
    part = {k: zs[:, s] for k, s in sl.items()}
    arg = {id(b): (p if b.params is not None else np.zeros(0)) for b in
           (loop.dynamics, loop.status, loop.performance, loop.trust, loop.status.protocol, loop.commander.protocol)}
    pa = lambda b: arg[id(b)]  # noqa: E731
    dyn, st, pe, tr, cp, sp = loop.dynamics, loop.status, loop.performance, loop.trust, loop.commander.protocol, loop.status.protocol
    rows = range(len(zs))
    maps = {
        "f_r": (cp.flow, [[sig["Yc"][i], part["R"][i], part["m_r"][i], t, pa(cp)] for i in rows]),
        "f_a": (dyn.f_a, [[(sig["Yc"] if cp.is_direct else part["R"])[i], sig["E_a"][i], part["X"][i], pa(dyn)]
                          for i in rows]),
        "h_a": (dyn.h_a, [[part["X"][i], pa(dyn)] for i in rows]),
        "f_s": (sp.flow, [[sig["Ya"][i], part["S"][i], part["m_s"][i], t, pa(sp)] for i in rows]),
        "h_s": (st.h_s, [[part["S"][i], pa(st)] for i in rows]),
        "f_p": (pe.f_p, [[sig["Ys"][i], part["P"][i], pa(pe)] for i in rows]),
        "f_c": (tr.f_c, [[part["P"][i], sig["E_c"][i], part["T"][i], pa(tr)] for i in rows]),
        "h_c": (tr.h_c, [[sig["Ys"][i], part["T"][i], pa(tr)] for i in rows]),
    }
    res: list[AssumptionResult] = []
    plan = [(1, "commander interface", ["f_r"], [], ["g_r"]),
            (2, "system dynamics", ["f_a", "h_a"], ["h_a"], []),
            (3, "status interface", ["f_s", "h_s"], ["h_s"], ["g_s"]),
            (4, "performance estimation", ["f_p"], [], []),
            (5, "commander trust", ["f_c"], [], []),
            (6, "commander intervention", ["h_c"], ["h_c"], [])]
    jump_funs = {"g_r": cp.jump, "g_s": sp.jump}
    for num, block, conts, diffs, jumps in plan:
        if num in (1, 3):
            res.append(AssumptionResult(num, block, "flow and jump sets closed", "basic conditions", CheckStatus.HOLDS,
                                        "C_i = {eta<=tau} ∪ {V>=W}, D_i = {eta>=tau} ∩ {V<=W} with continuous V, W, "
                                        "eta (time-regularised sets of docs/model.md, flow and jump sets; the typeset sets are not closed)"))
        for name in conts:
            res.append(_continuity(num, block, name, maps[name][0]))
        for name in jumps:
            res.append(_continuity(num, block, name, jump_funs[name]))
        for name in diffs:
            fun, args = maps[name]
            res.append(_differentiability(num, block, name, fun, args, rng))
        for name in conts:
            fun, args = maps[name]
            res.append(_convexity(num, block, name, fun, args, rng))
    for smp in loop.samplers:
        for name in (smp.V, smp.W):
            res.append(_continuity(7, "trigger functions", name, F[name]))
    hy = loop.hybrid
    maps0 = [("F (closed-loop flow)", hy.flow), ("flow-set margins", hy.flow_margin)]
    for smp in loop.samplers:
        jc = hy.jumps[smp.index]
        maps0 += [(f"{smp.jump} ({smp.name} jump)", jc.jump_map), (f"{smp.name} jump-set guard", jc.guard)]
    for name, fun in maps0:
        r = _continuity(0, "closed loop", name, fun)
        res.append(r)
    flows = np.array([np.asarray(hy.flow(t, z, p)).ravel() for z in zs])
    bounded = bool(np.all(np.isfinite(flows)))
    res.append(AssumptionResult(0, "closed loop", "F locally bounded, convex-valued", "basic conditions",
                                CheckStatus.HOLDS if bounded else CheckStatus.FAILS,
                                "single-valued continuous map (convex-valued); finite at every sample point"
                                if bounded else "non-finite flow at a sample point",
                                None if bounded else {"z": zs[int(np.argmax(~np.isfinite(flows).all(axis=1)))]}))
    res.append(AssumptionResult(7, "small gain", "V_p, V_c, chi_p, chi_c, rho exist", "basic conditions",
                                CheckStatus.NOT_CHECKED, "a certificate question: use hai_analysis.certify"))
    return AssumptionReport(loop.name, tuple(res))
