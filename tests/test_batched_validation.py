"""The validation layer on the batched engine gives the results of one run at a time (issue 9).

Validations, the boundary search and the sweep's tasks simulate their runs together
(``hai_analysis.validate._batched_runs.run_grouped``: one ``run_batch`` call per simulator).
Each test compares with one run at a time: for the validations, the loop that simulated each
arc as soon as its random numbers were drawn (the code before batching, kept here as the
reference), arc by arc and field by field; for the boundary and the sweep (no random draws),
the same functions with ``run_grouped`` replaced by single runs.  Sizes are small: a few arcs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hai_analysis.certify import Certificate, LinearLoop, SmallGainCertificate, load_certificate
from hai_analysis.validate import _batched_runs, _cert_validation, _linear_validation, _sweep_runs
from hai_analysis.validate import SweepSpec, empirical_boundary, validate_certificate, validate_linear_certificate
from hai_analysis.validate._arc_parts import ArcParts
from hai_analysis.validate._cert_loops import context_for
from hai_analysis.validate._cert_validation import RANDOM_PERIOD_MIN, _check_arc, _simulators

ROOT = Path(__file__).resolve().parents[1]
CERTS = ROOT / "certificates"


def serial(runs, t_span, *, threads=None):
    """``run_grouped`` one run at a time (the reference)."""
    return [sim.run(x0, t_span, params=p) for sim, x0, p in runs]


def assert_same_arcs(got, want):
    """Two sequences of :class:`ArcResult` equal field by field (arrays exactly, NaN equal to NaN)."""
    assert len(got) == len(want)
    for a, b in zip(got, want):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), (a.arc, f.name)
            elif isinstance(x, float):
                assert x == y or (np.isnan(x) and np.isnan(y)), (a.arc, f.name, x, y)
            else:
                assert x == y, (a.arc, f.name, x, y)


def reference_arcs(c, cert, sims, *, runs, seed, horizon, patterns, keep_arcs):
    """The arcs of a validation, each simulated as soon as its draws are made (the loop before batching)."""
    rng = np.random.default_rng(seed)
    out = []
    for arc in range(runs):
        pattern = patterns[arc % len(patterns)]
        order = (arc // len(patterns)) % 2
        taus = dict(cert.taus)
        if pattern == "random":
            taus = {k: v * rng.uniform(RANDOM_PERIOD_MIN, 1.0) for k, v in taus.items()}
        z0 = c.initial_state(rng)
        traj = sims[(pattern, order)].run(z0, (0.0, horizon), params=c.params_with(taus))
        res = _check_arc(c, arc, pattern, order, taus, traj)
        if arc >= keep_arcs and not any(res.failed.values()):
            res = res.without_series()
        out.append(res)
    return out


@pytest.fixture(scope="module")
def small_gain():
    cert = SmallGainCertificate.load(CERTS / "linear_hai" / "design.json")
    c = context_for(cert, None, None)
    return cert, c, _simulators(c)


def test_small_gain_validation_equals_the_arc_by_arc_loop(small_gain):
    """12 arcs (two part batches, every pattern and both jump orders), 2 s each; series kept for 7 of them."""
    cert, c, sims = small_gain
    runs, horizon, patterns = 12, 2.0, _cert_validation.PATTERNS
    batched = _cert_validation.run_arcs(c, cert, sims, c.trigger_loop.hybrid.n_x, runs=runs, seed=4,
                                        horizon=horizon, patterns=patterns, keep_arcs=7)
    want = reference_arcs(c, cert, sims, runs=runs, seed=4, horizon=horizon, patterns=patterns, keep_arcs=7)
    assert_same_arcs(batched.arcs, want)
    assert {a.pattern for a in want} == set(patterns) and any(a.t.size for a in want)


def test_resumed_small_gain_validation_equals_the_uninterrupted_one(small_gain, tmp_path):
    """A stored first batch is replayed (its draws only); the second batch is simulated in one batch call."""
    cert, c, sims = small_gain
    kw = dict(runs=14, seed=1, horizon=1.0, patterns=("periodic", "random"), keep_arcs=12)
    whole = _cert_validation.run_arcs(c, cert, sims, 0, **kw)
    parts = ArcParts(tmp_path / "parts", "d")
    parts.save(0, list(whole.arcs[:10]))
    resumed = _cert_validation.run_arcs(c, cert, sims, 0, parts=ArcParts(tmp_path / "parts", "d"), **kw)
    assert_same_arcs(resumed.arcs, whole.arcs)
    assert_same_arcs(whole.arcs, reference_arcs(c, cert, sims, **kw))


def test_validate_certificate_makes_one_batch_call_per_simulator(small_gain, monkeypatch):
    cert, _, _ = small_gain
    calls = []
    real = _batched_runs.run_grouped

    def spy(runs, t_span, **kw):
        calls.append(len({id(r[0]) for r in runs}))
        return real(runs, t_span, **kw)

    monkeypatch.setattr(_cert_validation, "run_grouped", spy)
    rep = validate_certificate(cert, runs=6, seed=0, horizon=0.5)
    assert len(rep.arcs) == 6 and calls == [4]    # trigger and periodic (random shares it), both orders


def test_two_timer_validation_equals_the_arc_by_arc_loop(monkeypatch):
    import hai_analysis.validate._tt_validation as tt

    cert = load_certificate(CERTS / "search_and_rescue" / "two_timer.json")
    seen = {}

    def keep(c, cert_, sims, n_x, **kw):           # the context and simulators of this validation
        seen.update(c=c, sims=sims)
        return _cert_validation.run_arcs(c, cert_, sims, n_x, **kw)

    monkeypatch.setattr(tt, "run_arcs", keep)
    batched = tt.validate_two_timer(cert, runs=3, seed=2, horizon=1.0)
    want = reference_arcs(seen["c"], cert, seen["sims"], runs=3, seed=2, horizon=1.0, patterns=tt.TT_PATTERNS,
                          keep_arcs=12)
    assert_same_arcs(batched.arcs, want)


def reference_linear_arcs(cert, loop, *, runs, seed):
    """The linear validation's arcs, each simulated as soon as its draws are made."""
    U_of, low_of, kappa, lag = _linear_validation._lyapunov(cert)
    tau = float(cert.tau_star)
    horizon = _linear_validation.LINEAR_HORIZON_PERIODS * tau
    from hai_analysis.library import classical_etc_loop
    from hai_analysis.simulate import SimulationSettings, Simulator

    sim = Simulator(classical_etc_loop(loop.A, loop.B, loop.K, tau=tau, sigma=0.0),
                    SimulationSettings(max_step=tau / 20))
    rng, n, out = np.random.default_rng(seed), loop.n_states, []
    for arc in range(runs):
        period = tau if arc % 2 == 0 else tau * rng.uniform(RANDOM_PERIOD_MIN, 1.0)
        x0 = rng.normal(size=n)
        x0 /= np.linalg.norm(x0)
        traj = sim.run(np.r_[x0, x0, 0.0], (0.0, horizon), params={"tau": period, "sigma": 0.0})
        out.append(_linear_validation._linear_arc(arc, period, traj, U_of, low_of, kappa, lag, n=n, horizon=horizon))
    return out


@pytest.mark.parametrize("method", ["closed-form", "tight"])
def test_linear_validation_equals_the_arc_by_arc_loop(method):
    loop = LinearLoop.from_file(CERTS / "linear" / "tabuada2007.loop.json")
    cert = Certificate.load(CERTS / "linear" / f"tabuada2007.{method}.json")
    rep = validate_linear_certificate(cert, loop, runs=13, seed=6)
    assert_same_arcs(rep.arcs, reference_linear_arcs(cert, loop, runs=13, seed=6))


def test_boundary_equals_one_run_at_a_time(monkeypatch):
    """The grid in one batch per jump order, then each bisection point: the same result as single runs."""
    from hai_analysis.library import classical_etc_loop
    from hai_analysis.simulate import SimulationSettings

    system = classical_etc_loop(np.array([[0.0, 1.0], [-2.0, 3.0]]), np.array([[0.0], [1.0]]),
                                np.array([[1.0, -4.0]]), sigma=0.0)

    def check(traj, z0):                 # verdict by tau (so that bisection runs), metric from the arc
        return float(traj.params[0]) <= 0.55 and traj.success, float(np.linalg.norm(traj.x[-1, :2]))

    x0s = [[1.0, 0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0, 0.0]]
    kw = dict(tau_lo=0.1, tau_hi=1.0, tol=0.05, horizon=4.0, patterns=("nominal", "reversed"), grid_points=5,
              criterion=(check, 0.5, "final norm"), settings=SimulationSettings(max_step=0.05, event_tol=1e-9))
    steps = []
    batched = empirical_boundary(system, x0s, progress=lambda n=1, expect=0: steps.append((n, expect)), **kw)
    monkeypatch.setattr(_batched_runs, "run_grouped", serial)
    alone = empirical_boundary(system, x0s, **kw)
    assert batched.status == alone.status and batched.status.startswith("bracketed")
    assert batched.tau == alone.tau and batched.bracket == alone.bracket
    assert np.array_equal(batched.taus, alone.taus) and np.array_equal(batched.stable, alone.stable)
    assert np.array_equal(batched.worst_metric, alone.worst_metric)
    assert len(alone.taus) > kw["grid_points"]                       # bisection points too
    runs = len(alone.taus) * 2 * len(x0s)
    assert sum(n for n, _ in steps) == sum(e for _, e in steps) == runs    # one step per run, as announced


SWEEP = {
    "model": {"name": "search_and_rescue", "settings": {"n_agents": 3, "n_survivors": 2}},
    "sweep": {"missions": ["A"], "tau": [0.5, 2.0], "horizon": 2.0, "chunk_size": 3},
    "commanders": {"n": 3, "seed": 7, "kappa": {"trust_rate": {"dist": "uniform", "lo": 0.25, "hi": 1.0}}},
    "simulation": {"rtol": 1e-6, "atol": 1e-8, "max_step": 0.05, "event_tol": 1e-6},
}


def test_sweep_task_equals_one_run_at_a_time(monkeypatch):
    """One task (3 commanders x 2 taus), in batches of 4 runs: the same rows as single runs."""
    spec = SweepSpec.from_dict(SWEEP)
    monkeypatch.setattr(_sweep_runs, "SWEEP_BATCH", 4)
    batched = _sweep_runs.simulate_chunk(spec, "A", (0, 1, 2))
    monkeypatch.setattr(_batched_runs, "run_grouped", serial)
    alone = _sweep_runs.simulate_chunk(spec, "A", (0, 1, 2))
    assert len(alone) == 6
    pd.testing.assert_frame_equal(batched, alone)


def test_run_grouped_keeps_the_order_of_the_runs():
    from hai_analysis.library import tabuada_loop
    from hai_analysis.simulate import SimulationSettings, Simulator

    hybrid = tabuada_loop().hybrid
    settings = SimulationSettings(max_step=0.05, event_tol=1e-9)
    a, b = Simulator(hybrid, settings), Simulator(hybrid.with_jump_order((0,)), settings)
    x0 = np.zeros(hybrid.n_x)
    x0[0] = 1.0
    runs = [(a, x0, None), (b, 2 * x0, None), (a, 3 * x0, None), (b, 4 * x0, None)]
    got = _batched_runs.run_grouped(runs, 1.0)
    for (sim, z, p), traj in zip(runs, got):
        assert np.array_equal(traj.x, sim.run(z, 1.0, params=p).x)
    assert _batched_runs.run_grouped([], 1.0) == []
