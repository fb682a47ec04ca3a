"""Property-based tests (hypothesis) of the simulator and of certificate files (issue 10).

1. Simulator invariants on random hybrid systems and random sampling: small linear plants (stable or not)
   held by one or two samplers with random periods (periodic, or time-regularised event triggers with a
   maximum interval), optional flow margins (a timer bound, a state ball), random settings and initial
   timers.  On every trajectory: ``t`` and ``j`` are monotone, every jump keeps ``t`` and steps ``j`` by
   one, each timer has reached its period at every sample of its sampler and is reset, a jump happens only
   where its guard holds, the arc flows only in ``C`` and only where no guard holds (jumps have priority),
   and the termination cause is a :class:`TerminationCause`.
2. Certificate files of every kind: load -> save -> load is the identity on ``to_dict()``; random edits of
   the JSON give a clean :class:`CertificateError` / :class:`ParameterError` naming the file, or a loadable
   certificate that saves and reloads again -- never another exception.

The input layer on random malformed files is in ``test_properties_files.py``.
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, example, given, settings
from hypothesis import strategies as st

from hai_analysis._errors import CertificateError, ParameterError
from hai_analysis.certify import certify_linear, load_certificate, random_loop
from hai_analysis.simulate import HybridSystem, JumpComponent, SimulationSettings, TerminationCause, simulate

CERTS = Path(__file__).resolve().parent.parent / "certificates"

#: Rounding slack of a guard or margin recomputed with the system's own Functions on a recorded state
#: (the simulator evaluates the same expressions in a compiled, mapped and CSE'd form).
VALUE_TOL = 1e-9
#: Rounding slack of a timer compared with its period (relative to the period).
TIMER_TOL = 1e-12

#: ``HAI_PROP_EXAMPLES=2000`` runs a long random search (no shrinking) instead of the quick derandomised one.
_HUNT = int(os.environ.get("HAI_PROP_EXAMPLES", 0))
_SIM = settings(max_examples=_HUNT or 60, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=not _HUNT, **({"phases": [Phase.generate]} if _HUNT else {}))


# ============================================================== 1. the simulator
@st.composite
def hybrid_systems(draw):
    """A random sampled linear loop as a HybridSystem, with the data needed to check it.

    State ``q = (x_1..x_n, u, tau_1[, v, tau_2])``: ``x' = A x + B u (+ E v)``, ``u`` held by sampler 1
    (``u+ = K x``), ``v`` held by sampler 2 (``v+ = L x``), timers ``tau_k' = 1`` reset to 0.
    """
    n = draw(st.integers(1, 3))
    # entries on a 1e-6 grid: CVODES stops with CV_TOO_MUCH_WORK on coefficients near 1e-150 (their squares
    # are subnormal), an integrator limit outside what is checked here
    entry = st.floats(-2.0, 2.0).map(lambda v: round(v, 6))
    A = np.array(draw(st.lists(entry, min_size=n * n, max_size=n * n))).reshape(n, n)
    B = np.array(draw(st.lists(entry, min_size=n, max_size=n)))
    K = np.array(draw(st.lists(entry, min_size=n, max_size=n)))
    two = draw(st.booleans())
    E = np.array(draw(st.lists(entry, min_size=n, max_size=n))) if two else np.zeros(n)
    L = np.array(draw(st.lists(entry, min_size=n, max_size=n))) if two else np.zeros(n)
    periods = [draw(st.floats(0.03, 0.5)) for _ in range(2 if two else 1)]
    triggered = [draw(st.booleans()) for _ in periods]              # time-regularised event trigger
    stretch = [draw(st.floats(0.0, 1.0)) for _ in periods]          # maximum interval = T (1 + stretch)
    timer_margin = draw(st.booleans())                              # C within {tau_1 <= Tmax_1}
    ball = draw(st.sampled_from([None, 2.0, 5.0]))                  # C within {|x| <= R}: may end LEFT_FLOW_SET
    sigma = draw(st.floats(0.05, 0.9))

    nq = n + 2 + (2 if two else 0)
    t, q, p = ca.SX.sym("t"), ca.SX.sym("q", nq), ca.SX.sym("p", len(periods))
    x, u, tau1 = q[:n], q[n], q[n + 1]
    v, tau2 = (q[n + 2], q[n + 3]) if two else (ca.SX(0), None)
    fun = lambda name, e: ca.Function(name, [t, q, p], [e])  # noqa: E731
    xdot = ca.mtimes(ca.DM(A), x) + ca.DM(B) * u + ca.DM(E) * v
    flow = ca.vertcat(xdot, 0, 1, *([0, 1] if two else []))
    timers, held, gains = [n + 1, n + 3], [n, n + 2], [K, L]
    jumps, guards = [], []
    for k, T in enumerate(periods):
        tau = q[timers[k]]
        d = tau - p[k]
        if triggered[k]:
            err = q[held[k]] - ca.dot(ca.DM(gains[k]), x)
            ev = err ** 2 - sigma ** 2 * ca.sumsqr(x)
            d = ca.fmin(d, ca.fmax(ev, tau - p[k] * (1 + stretch[k])))
        g = ca.SX(q)
        g[held[k]] = ca.dot(ca.DM(gains[k]), x)
        g[timers[k]] = 0
        guard = fun(f"d{k}", d)
        guards.append(guard)
        jumps.append(JumpComponent(["plant", "commander"][k], guard, fun(f"g{k}", g)))
    margins = []
    if timer_margin:
        margins.append(p[0] * (1 + stretch[0]) - tau1)
    if ball is not None:
        margins.append(ball ** 2 - ca.sumsqr(x))
    margin = fun("c", ca.vertcat(*margins)) if margins else None
    order = tuple(draw(st.permutations(range(len(jumps)))))
    system = HybridSystem("random", tuple(f"q{i}" for i in range(nq)), fun("f", flow), tuple(jumps),
                          flow_margin=margin, param_names=tuple(f"T{k}" for k in range(len(periods))),
                          param_values=np.array(periods), jump_order=order)
    x0 = draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))
    q0 = list(x0) + [draw(st.floats(-1, 1)), draw(st.floats(0.0, 1.2)) * periods[0]]
    if two:
        q0 += [draw(st.floats(-1, 1)), draw(st.floats(0.0, 1.2)) * periods[1]]
    if timer_margin:
        q0[n + 1] = min(q0[n + 1], periods[0] * (1 + stretch[0]))          # start in C u D
    if ball is not None and float(np.sum(np.square(x0))) > ball ** 2:
        q0[:n] = [0.0] * n
    info = {"n": n, "periods": periods, "timers": timers[:len(periods)], "triggered": triggered,
            "guards": guards, "margin": margin}
    return system, np.array(q0), info


@st.composite
def sim_settings(draw):
    max_step = draw(st.sampled_from([0.005, 0.01, 0.02, 0.05]))
    return SimulationSettings(
        integrator=draw(st.sampled_from(["cvodes", "rk"])),
        flow_solver=draw(st.sampled_from(["integrate", "auto"])),   # the drawn systems are affine: auto is exact
        rtol=1e-10, atol=1e-12, max_step=max_step,
        event_tol=draw(st.sampled_from([1e-12, 1e-9, 1e-6])),
        event_location=draw(st.sampled_from(["dense", "reintegrate"])),
        chunk_steps=draw(st.sampled_from([1, 7, 100])),
        max_jumps=draw(st.sampled_from([0, 3, 25] + [100_000] * 8)),
    )


def _value(fun, t, x, p) -> np.ndarray:
    return np.asarray(fun(t, x, p), dtype=float).ravel()


@_SIM
@given(case=hybrid_systems(), opts=sim_settings(), horizon=st.floats(0.05, 1.5), t0=st.sampled_from([0.0, 3.25]))
def test_simulator_invariants(case, opts, horizon, t0):
    system, q0, info = case
    traj = simulate(system, q0, (t0, t0 + horizon), settings=opts)
    t, j, x, p = traj.t, traj.j, traj.x, traj.params
    M = traj.n_jumps
    event(f"termination {traj.termination.name}")
    event(f"jumps {'0' if M == 0 else '1-9' if M < 10 else '10+'}")

    # termination: one of the causes; a clean end reaches tf
    assert isinstance(traj.termination, TerminationCause)
    assert traj.termination in (TerminationCause.END_OF_HORIZON, TerminationCause.MAX_JUMPS,
                                TerminationCause.LEFT_FLOW_SET), traj.message
    if traj.termination is TerminationCause.END_OF_HORIZON:
        assert t[-1] == pytest.approx(t0 + horizon, abs=1e-12)
    assert M <= opts.max_jumps
    if traj.termination is TerminationCause.MAX_JUMPS:
        assert M == opts.max_jumps

    # hybrid time domain: t and j monotone, j steps by one, starts at (t0, 0) and ends at j = number of jumps
    assert t[0] == t0 and j[0] == 0 and j[-1] == M
    assert np.all(np.diff(t) >= 0)
    assert np.all(np.isin(np.diff(j), (0, 1)))
    assert np.all(t >= t0) and np.all(t <= t0 + horizon + 1e-12)
    np.testing.assert_array_equal(traj.sample_j, np.arange(M))

    # at each jump: t unchanged, j + 1, the logged states are the arc's
    first = np.searchsorted(j, np.arange(1, M + 1))             # arc index of the first point of j = s + 1
    for s in range(M):
        i = first[s]
        assert j[i] == s + 1 and j[i - 1] == s
        assert t[i] == t[i - 1] == traj.sample_t[s]
        np.testing.assert_array_equal(x[i - 1], traj.sample_x_before[s])
        np.testing.assert_array_equal(x[i], traj.sample_x_after[s])

    # each timer >= its period at every sample of its sampler, and reset there; late by at most the
    # locator's tolerance for a periodic sampler whose period was crossed while flowing
    for k, (T, it) in enumerate(zip(info["periods"], info["timers"])):
        mine = traj.sample_component == k
        before, after = traj.sample_x_before[mine, it], traj.sample_x_after[mine, it]
        assert np.all(before >= T * (1 - TIMER_TOL)), (k, T, before)
        assert np.all(after == 0.0)
        if not info["triggered"][k] and before.size:
            crossed = before[1:] if q0[it] >= T else before          # an initial timer beyond T jumps at once
            slack = 8 * opts.event_tol + 1e-9
            assert np.all(crossed <= T + slack), (k, T, crossed - T)

    # jumps only from D: the guard of the component that jumped holds on the state before the jump
    for s in range(M):
        k = traj.sample_component[s]
        d = _value(info["guards"][k], traj.sample_t[s], traj.sample_x_before[s], p)
        assert d[0] >= -VALUE_TOL, (s, k, d)

    # flows only in C and only where no guard holds (jumps have priority), except at the located event
    # points (the point before each jump) and a final point where the solution left C
    exempt = np.zeros(t.size, dtype=bool)
    exempt[first - 1] = True
    if traj.termination is not TerminationCause.END_OF_HORIZON:
        exempt[-1] = True
    for i in np.flatnonzero(~exempt):
        if info["margin"] is not None:
            c = _value(info["margin"], t[i], x[i], p)
            assert np.all(c >= -VALUE_TOL), (i, t[i], c)
        if i + 1 < t.size and j[i + 1] == j[i]:                    # the arc flows on from here
            for g in info["guards"]:
                d = _value(g, t[i], x[i], p)
                assert d[0] < VALUE_TOL, (i, t[i], d)


# ============================================================== 2. certificate files
CERT_FILES = sorted(p for p in CERTS.rglob("*.json") if not p.name.endswith(".loop.json"))
KINDS = {"two-block-small-gain", "two-timer", "linear-closed-form", "linear-tight", "linear-lifted"}
CLEAN = (CertificateError, ParameterError)


def test_every_kind_is_shipped():
    kinds = {load_certificate(p).kind for p in CERT_FILES}
    assert kinds == KINDS


def _roundtrip(cert, folder: Path) -> None:
    path = folder / "roundtrip.json"
    cert.save(path)
    again = load_certificate(path)
    assert type(again) is type(cert)
    assert again.to_dict() == cert.to_dict()
    again.save(path)                                            # and a second save writes the same bytes
    text = path.read_text()
    cert.save(path)
    assert path.read_text() == text


@pytest.mark.parametrize("path", CERT_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_certificate_round_trip(path, tmp_path):
    cert = load_certificate(path)
    assert cert.to_dict() == json.loads(path.read_text())      # nothing lost or added on reading
    _roundtrip(cert, tmp_path)


@settings(max_examples=3, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 3),
       method=st.sampled_from(["closed-form", "tight", "lifted"]), factor=st.sampled_from([None, 1.0, 50.0]))
@example(seed=1, n=2, method="tight", factor=None)
def test_random_linear_certificate_round_trip(tmp_path_factory, seed, n, method, factor):
    """Certificates of random stable LQR loops (searched, or at a requested tau: certified or not)."""
    loop = random_loop(np.random.default_rng(seed), n, 1, name=f"random-{seed}")
    tau = None
    if factor is not None or method == "lifted":                # the lifted search takes ~40 s: a requested tau
        tau = (factor or 1.0) * certify_linear(loop, method="closed-form").tau_star
    cert = certify_linear(loop, method=method, tau=tau)
    assert cert.kind == f"linear-{method}"
    event(f"{method} {cert.status.value}")
    _roundtrip(cert, tmp_path_factory.mktemp("cert"))


# --- random edits of certificate files
_BASES = {p: json.loads(p.read_text()) for p in CERT_FILES}
#: the smaller file of each kind (edits of a 170 kB file are slow to write and read, not more telling)
_EDIT_BASES = {}
for _p, _d in sorted(_BASES.items(), key=lambda kv: len(json.dumps(kv[1]))):
    _kind = _d.get("kind") or f"linear-{_d.get('method')}"
    _EDIT_BASES.setdefault(_kind, _p)
for _extra in ("search_and_rescue/forced.json", "search_and_rescue/reference.json"):
    _EDIT_BASES[_extra] = CERTS / _extra


def _paths(node, prefix=()):
    """Every key path of a JSON tree (dict keys and list indices), the top level included."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node[:4]):                      # a few rows of each matrix are enough
            yield from _paths(v, prefix + (i,))


_PATHS = {name: list(_paths(_BASES[p]))[1:] for name, p in _EDIT_BASES.items()}

json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=False,
                      allow_infinity=False), st.text(max_size=8))
json_values = st.recursive(json_leaf, lambda inner: st.one_of(st.lists(inner, max_size=3),
                           st.dictionaries(st.text(max_size=5), inner, max_size=3)), max_leaves=8)
replacements = st.one_of(
    st.text(max_size=12),                                     # a string
    st.booleans(),                                            # a boolean
    json_values,                                              # a nested structure
    st.sampled_from([1e308, -1e308, 10 ** 30, 2 ** 1100, 0, -1, 1e-320, None, [], {}, [[]], {"": {}}]),
)


def _edit(data, path, op, new):
    data = copy.deepcopy(data)
    *head, last = path
    node = data
    for k in head:
        node = node[k]
    if op == "delete":
        del node[last]
    elif op == "insert" and isinstance(node, dict):
        node[f"{last}_extra"] = new
    else:
        node[last] = new
    return data


@st.composite
def edits(draw):
    name = draw(st.sampled_from(sorted(_EDIT_BASES)))
    base = _BASES[_EDIT_BASES[name]]
    n_edits = draw(st.integers(1, 3))
    data = base
    done = []
    for _ in range(n_edits):
        paths = list(_paths(data))[1:]
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["delete", "replace", "replace", "insert"]))
        new = draw(replacements)
        data = _edit(data, path, op, new)
        done.append((path, op, new))
    return name, data, done


@settings(max_examples=_HUNT or 250, deadline=None, derandomize=not _HUNT, suppress_health_check=[HealthCheck.too_slow])
@given(case=edits())
def test_edited_certificate_is_refused_cleanly_or_loads(tmp_path_factory, case):
    name, data, done = case
    path = tmp_path_factory.mktemp("edit") / "cert.json"
    path.write_text(json.dumps(data))
    try:
        cert = load_certificate(path)
    except CLEAN as exc:
        event(f"{name}: refused")
        assert str(path) in str(exc), str(exc)                  # names the file
        assert len(str(exc)) > len(str(path)) + 10              # and the problem
        return
    event(f"{name}: loaded")
    # loadable: a certificate of a known kind whose claims are numbers, which saves and reloads
    assert cert.kind in KINDS
    taus = cert.taus
    if cert.certified:
        assert all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                   for v in taus.values()), taus
    if cert.kind.startswith("linear-"):
        assert isinstance(cert.summary(), str)                  # its statement can be printed
    _roundtrip(cert, path.parent)


@pytest.mark.parametrize("name", sorted(_EDIT_BASES))
def test_deleting_a_required_key_names_it(name, tmp_path):
    base = _BASES[_EDIT_BASES[name]]
    for key in base:
        if key in ("model", "kind") and "method" in base:      # optional in a linear certificate
            continue
        if key in ("search", "methods_tried") and "kind" in base:   # optional in a two-sampler certificate
            continue
        data = {k: v for k, v in base.items() if k != key}
        path = tmp_path / f"{key}.json"
        path.write_text(json.dumps(data))
        with pytest.raises(CertificateError) as err:
            load_certificate(path)
        assert str(path) in str(err.value)
        assert repr(key) in str(err.value) or key in str(err.value), str(err.value)
