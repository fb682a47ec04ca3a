"""The paper's example: small-gain front, two-timer front and the empirical local boundary, side by side.

    python benchmarks/two_timer_front.py [--arcs 6] [--taus 8,16,32,64,128] [--out benchmarks/two_timer_front.json]

Reads the stored certificates ``certificates/search_and_rescue/forced.json`` (small gain) and
``two_timer.json`` (two timers), prints both ``(tau_p, largest tau_c)`` fronts, and measures the
empirical boundary *of the same claim*: arcs of the nonlinear model from the two-timer certificate's
sublevel set, both samplers periodic at ``tau`` (both jump orders) and at random asynchronous periods
in ``[tau/4, tau]``, ``HORIZON_PERIODS * tau`` long.  An arc converges when the block coordinates end
below ``CONVERGED_FRACTION`` of their start and never leave the region.  The boundary lies between the
last ``tau`` at which every arc converged and the first at which one did not.  (The README's mission
boundary, 1.03 s, is another claim: the paper's own triggers from the missions' far-away initial states.)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: Arc length in units of tau.
HORIZON_PERIODS = 10
#: An arc converged when |xi(end)| <= CONVERGED_FRACTION |xi(0)|.
CONVERGED_FRACTION = 1e-2


def local_boundary(cert, taus, arcs: int, seed: int = 0) -> list[dict]:
    """Per ``tau``: how many of ``arcs`` arcs converged (see the module docstring)."""
    from hai_analysis.simulate import SimulationSettings, Simulator
    from hai_analysis.validate._tt_validation import two_timer_context

    c = two_timer_context(cert)
    settings = SimulationSettings(max_step=0.05)
    sims = (Simulator(c.periodic_loop.hybrid, settings),
            Simulator(c.periodic_loop.hybrid.with_jump_order((1, 0)), settings))
    rng = np.random.default_rng(seed)
    rows = []
    for tau in taus:
        ok, t0 = 0, time.perf_counter()
        for k in range(arcs):
            periods = {"plant": tau, "commander": tau}
            if k % 2:
                periods = {s: tau * rng.uniform(0.25, 1.0) for s in periods}
            z0 = c.initial_state(rng)
            traj = sims[(k // 2) % 2].run(z0, (0.0, HORIZON_PERIODS * tau), params=c.params_with(periods))
            q = c.q_rows(traj)
            xi = np.linalg.norm(q[:, c.block_index], axis=1)
            inside = bool(np.max(c.region_norm(q)) <= cert.region["radius"])
            ok += bool(traj.success and inside and xi[-1] <= CONVERGED_FRACTION * xi[0])
        rows.append({"tau": float(tau), "arcs": arcs, "converged": ok, "seconds": time.perf_counter() - t0})
        print(f"tau = {tau:8.3f} s: {ok}/{arcs} arcs converged ({rows[-1]['seconds']:.1f} s)", flush=True)
    return rows


def main(argv=None) -> int:
    """Print the fronts and the empirical local boundary; write them as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arcs", type=int, default=6)
    ap.add_argument("--taus", default="8,16,32,64,128")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "two_timer_front.json"))
    args = ap.parse_args(argv)
    from hai_analysis.certify import load_certificate

    sg = load_certificate(ROOT / "certificates" / "search_and_rescue" / "forced.json")
    tt = load_certificate(ROOT / "certificates" / "search_and_rescue" / "two_timer.json")
    print(f"small gain: tau* = {sg.tau_p_star:.4g} s, front {sg.front}, decay {sg.small_gain['kappa']:.3g}/s")
    print(f"two timers: tau* = {tt.tau_p_star:.4g} s, front {tt.front}, decay {tt.decay_rate:.3g}/s")
    rows = local_boundary(tt, [float(x) for x in args.taus.split(",")], args.arcs)
    good = [r["tau"] for r in rows if r["converged"] == r["arcs"]]
    bad = [r["tau"] for r in rows if r["converged"] < r["arcs"]]
    out = {"small_gain": {"tau": sg.tau_p_star, "front": sg.front, "decay_rate": sg.small_gain["kappa"]},
           "two_timer": {"tau": tt.tau_p_star, "front": tt.front, "decay_rate": tt.decay_rate},
           "local_boundary": {"rows": rows, "all_converged_up_to": max(good) if good else None,
                              "first_failure": min(bad) if bad else None},
           "mission_boundary_paper_triggers": 1.03,
           "command": "python benchmarks/two_timer_front.py " + " ".join(argv or [])}
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
