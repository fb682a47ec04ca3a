"""A human-autonomy loop written from the public API only, taken through the whole toolkit.

assemble -> simulate -> check-assumptions -> certify -> verify -> validate, for a small loop that is not
one of the built-in models: a vehicle that moves towards a commanded set-point, a commander whose
performance estimate saturates (tanh) and whose trust follows it, and two ZOH interfaces with their own
event-triggered samplers (tau parameters ``h_sense`` and ``h_act``).  See ``docs/own_model.md``.

Run:  python examples/own_model/own_model.py [--runs 100]
"""

from __future__ import annotations

import argparse

import casadi as ca
import numpy as np

from hai_analysis import assemble, check_assumptions
from hai_analysis.blocks import (CommanderInterface, CommanderTrust, Parameter, ParameterSet, PerformanceEstimation,
                                 StatusInterface, SystemDynamics, TriggerRule, zoh)
from hai_analysis.certify import CertificationProblem, CertifySettings, certify, verify_certificate
from hai_analysis.simulate import simulate
from hai_analysis.validate import validate_certificate

#: The model's constants, named once.
PARAMS = ParameterSet([
    Parameter("k", 2.0, "vehicle gain towards the set-point [1/s]"),
    Parameter("r_P", 1.0, "rate of the performance estimate [1/s]"),
    Parameter("scale", 4.0, "position at which the performance estimate saturates [m]"),
    Parameter("r_T", 0.5, "trust rate [1/s]"),
    Parameter("g", 1.0, "set-point per unit trust [m]"),
    Parameter("r0", 1.0, "set-point at zero trust [m]"),
    Parameter("h_sense", 0.2, "minimum inter-sample time of the status interface [s]"),
    Parameter("h_act", 0.5, "minimum inter-sample time of the intervention interface [s]"),
])


def build():
    """The closed loop: five blocks, two samplers (periodic rules: V = W = 0)."""
    p = PARAMS
    X, R = ca.SX.sym("X"), ca.SX.sym("R")
    dynamics = SystemDynamics.define(X, R, p["k"] * (R - X), X, params=p, state_names=["x"])
    S = ca.SX.sym("S")
    status = StatusInterface.define(zoh(1), S, S, params=p)
    P, Ys = ca.SX.sym("P"), ca.SX.sym("Ys")
    performance = PerformanceEstimation.define(P, Ys, p["r_P"] * (ca.tanh(Ys / p["scale"]) - P), params=p)
    T, P_in = ca.SX.sym("T"), ca.SX.sym("P_in")
    trust = CommanderTrust.define(T, P_in, Ys, p["r_T"] * (P_in - T), p["g"] * T + p["r0"], params=p)
    periodic = dict(V=lambda s: ca.SX(0), W=lambda e: ca.SX(0))
    return assemble("own_model", commander=CommanderInterface(zoh(1)), dynamics=dynamics, status=status,
                    performance=performance, trust=trust, params=p,
                    plant_trigger=TriggerRule(**periodic, tau="h_sense", name="plant"),
                    commander_trigger=TriggerRule(**periodic, tau="h_act", name="commander"))


def main(runs: int) -> None:
    loop = build()
    z0 = loop.initial_state([0.0], [0.0], [0.0])
    arc = simulate(loop.hybrid, z0, (0.0, 30.0))
    print(f"simulate: {arc.termination.name}, {arc.sample_count('plant')} plant and "
          f"{arc.sample_count('commander')} commander samples, x(30) = {arc.state('x')[-1]:.4f} m")
    report = check_assumptions(loop, [z0], n_samples=16)
    fails = [r for r in report.results if r.status.value == "fails" and r.reading == "basic conditions"]
    print(f"check-assumptions: {len(report.results)} conditions, {len(fails)} basic-condition failures")
    problem = CertificationProblem(guess=arc.x[-1], region_radius=0.05)      # equilibrium found by Newton
    cert = certify(loop, problem, CertifySettings(front=False))
    print("certify:", cert.summary())
    if not cert.certified:
        return
    print("verify:", verify_certificate(cert, loop, problem).message())
    rep = validate_certificate(cert, loop, problem, runs=runs, horizon=6.0)
    print("validate:", rep.summary().splitlines()[0])


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="arcs of the validation")
    main(ap.parse_args().runs)
