"""``check_model``: a human report of a model file (what it declares, what it builds, what looks wrong)."""

from __future__ import annotations

import numpy as np

from ._errors import ModelFileError, Where
from ._load import load_model

__all__ = ["check_model"]


def _dim(loop, part: str) -> int:
    s = loop.slices[part]
    return s.stop - s.start


def check_model(path) -> str:
    """Load a model file and describe it.

    The report lists the blocks with their dimensions, the samplers and tau
    parameters, ``kappa``, every parameter with value and unit, the missions
    (checked by building their initial state), the certification hints (with
    the flow residual at the guess: zero only at an equilibrium) and the
    fingerprint; warnings for parameters without a unit.

    Raises
    ------
    ModelFileError
        When the file does not load (the message names file, key, line, column).
    """
    mf = load_model(path)
    loop = mf.loop
    lines = [f"model {loop.name}: {mf.path}", *( [f"  {mf.description}"] if mf.description else [])]
    lines.append(f"state z: {loop.n_z} components: " + ", ".join(loop.state_names))
    lines.append("blocks: " + ", ".join(f"{k} {_dim(loop, k)}" for k in ("X", "S", "P", "T", "R"))
                 + f"; Ya {loop.dynamics.n_y}, Ys {len(loop.status.output_names)}, "
                 f"Yc {len(loop.trust.output_names)}")
    lines.append(f"status protocol: {loop.status.protocol.name} (error reading {loop.status.protocol.error}); "
                 f"commander protocol: {loop.commander.protocol.name}")
    p = loop.params.defaults
    lines.append("samplers: " + ", ".join(f"{s.name} (tau parameter {s.tau} = {p[loop.params.index(s.tau)]:g} s)"
                                         for s in loop.samplers))
    lines.append("kappa: " + (", ".join(loop.trust.kappa_names) or "(none)"))
    lines.append(f"parameters ({len(loop.params)}):")
    missing_units = []
    for par in loop.params:
        lines.append(f"  {par.name} = {par.default:g}  {par.description}")
        if not mf.units.get(par.name):
            missing_units.append(par.name)
    lines.append(f"missions ({len(mf.missions)}):")
    for name, m in mf.missions.items():
        z0 = mf.initial_state(name)
        if not np.all(np.isfinite(z0)):
            bad = [loop.state_names[i] for i in np.flatnonzero(~np.isfinite(z0))]
            raise ModelFileError(f"the initial state of mission {name!r} is not finite ({', '.join(bad[:5])})",
                                 Where(str(mf.path), f"missions.{name}"),
                                 fix="give finite initial values (an expression may divide by zero or overflow)")
        lines.append(f"  {name}: z0 built ({z0.size} entries, finite: {bool(np.all(np.isfinite(z0)))})"
                     + (f" - {m.description}" if m.description else ""))
    if mf.hints:
        lines.append("certification hints: " + ", ".join(f"{k} = {v}" for k, v in mf.hints.items()))
    if mf.missions or mf.hints.get("guess"):
        z = mf.guess()
        rows = [i for i, n in enumerate(loop.state_names) if n not in ("eta_p", "eta_c")]
        flow = np.asarray(loop.evaluate("flow", 0.0, z), float)[rows]
        if not np.all(np.isfinite(flow)):
            bad = [loop.state_names[rows[i]] for i in np.flatnonzero(~np.isfinite(flow))]
            raise ModelFileError(f"the flow at the certification guess is not finite in {', '.join(bad[:5])}",
                                 Where(str(mf.path), "certification.guess" if mf.hints.get("guess") else "missions"),
                                 fix="an expression takes sqrt or log of a non-positive value, divides by zero or "
                                     "overflows there: check the flow expressions of those states")
        res = float(np.linalg.norm(flow))
        lines.append(f"flow residual at the certification guess (t = 0): {res:.3g} (0 only at an equilibrium)")
    lines.append("outputs: " + ", ".join(loop.hybrid.output_names))
    lines.append(f"fingerprint: {loop.fingerprint()}")
    if missing_units:
        lines.append("warning: no unit for " + ", ".join(missing_units))
    lines.append("OK: the file parses, every expression builds and the loop assembles.")
    return "\n".join(lines)
