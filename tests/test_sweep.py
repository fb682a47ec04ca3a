"""Sweeps: spec parsing and its errors, seeded commander draws, determinism across schedulers,
resume after an interruption, the Parquet round trip and the figures; a one-sampler model
(Tabuada's loop, tau parameter ``tau``) through the API and the CLI.

Speed: the sweeps here use a reduced model (``n_agents = 3``, ``n_survivors = 2``), a
short horizon and loose simulator tolerances (:data:`FAST_SIM`); the full-size sweep
(``examples/sweep_example.toml``, 3000 runs of the full model over 40 s) is measured in
``docs/sweeps.md``, not run here.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from click.testing import CliRunner

from hai_analysis.cli import main
from hai_analysis.library._search_rescue_params import CONVERGENCE_TOL
from hai_analysis.validate import (COLUMNS, EQUILIBRIUM_TOL, SweepResult, SweepSpec, SweepSpecError, run_sweep,
                                   settle_time)
from hai_analysis.validate import _sweep

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_example.toml"
#: Loose simulator settings: enough to compare tables between schedulers, not for accuracy.
FAST_SIM = {"rtol": 1e-6, "atol": 1e-8, "max_step": 0.05, "event_tol": 1e-6}
REDUCED = {"n_agents": 3, "n_survivors": 2}
KAPPA = {"trust_rate": {"dist": "uniform", "lo": 0.25, "hi": 1.0},
         "intervention_gain": {"dist": "normal", "mean": 1.5, "sd": 0.1, "lo": 1.3, "hi": 1.7},
         "performance_rate": {"dist": "lognormal", "mu": 0.0, "sigma": 0.1},
         "weight_found": {"dist": "fixed", "value": 0.9}}


#: Tabuada's loop: converges at 0.05 and 0.3 s, diverges at 0.8 s (exact periodic limit 0.5949 s).
TABUADA_TAUS = (0.05, 0.3, 0.8)


def tabuada_dict(taus=TABUADA_TAUS, missions=("unit_x1",), horizon=30.0):
    return {"model": {"name": "tabuada2007"},
            "sweep": {"missions": list(missions), "tau": list(taus), "horizon": horizon}}


def spec_dict(n=4, taus=(0.5, 2.0), horizon=3.0, chunk=2, missions=("A", "C"), seed=3):
    return {"model": {"name": "search_and_rescue", "settings": dict(REDUCED)},
            "sweep": {"missions": list(missions), "tau": list(taus), "horizon": horizon, "chunk_size": chunk},
            "commanders": {"n": n, "seed": seed, "kappa": copy.deepcopy(KAPPA)}, "simulation": dict(FAST_SIM)}


# ---------------------------------------------------------------- the spec
def test_example_spec_parses():
    spec = SweepSpec.from_toml(EXAMPLE)
    assert spec.missions == ("A", "B", "C") and len(spec.tau_pairs) == 20 and spec.n_commanders == 50
    assert spec.n_runs == 3000
    assert all(a == b for a, b in spec.tau_pairs)
    assert spec.tau_pairs[0][0] == pytest.approx(0.1) and spec.tau_pairs[-1][0] == pytest.approx(20.0)


def test_separate_grids_make_a_product():
    d = spec_dict()
    del d["sweep"]["tau"]
    d["sweep"]["tau_plant"], d["sweep"]["tau_commander"] = [0.1, 1.0], {"start": 0.5, "stop": 1.5, "num": 3}
    spec = SweepSpec.from_dict(d)
    assert spec.tau_pairs == ((0.1, 0.5), (0.1, 1.0), (0.1, 1.5), (1.0, 0.5), (1.0, 1.0), (1.0, 1.5))


def test_one_grid_keeps_the_other_sampler_at_its_model_value():
    d = spec_dict()
    del d["sweep"]["tau"]
    d["sweep"]["tau_plant"] = [0.1, 1.0]
    assert SweepSpec.from_dict(d).tau_pairs == ((0.1, None), (1.0, None))


def test_a_one_sampler_model_needs_no_commanders_and_has_no_commander_grid():
    spec = SweepSpec.from_dict(tabuada_dict())
    assert spec.n_commanders == 1 and spec.kappa == {} and spec.missions == ("unit_x1",)
    d = tabuada_dict()
    del d["sweep"]["tau"]
    d["sweep"]["tau_commander"] = [0.1]
    with pytest.raises(SweepSpecError, match=r"sweep.tau_commander.*no commander sampler.*Fix: use tau or tau_plant"):
        SweepSpec.from_dict(d)


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d.update(extra={}), "'extra'"),
    (lambda d: d["sweep"].update(taus=[1.0]), "'taus'"),
    (lambda d: d["sweep"].update(tau=[]), "sweep.tau"),
    (lambda d: d["sweep"].update(tau=[0.5, -1.0]), "sweep.tau"),
    (lambda d: d["sweep"].update(tau="1.0"), "sweep.tau"),
    (lambda d: d["sweep"].update(tau_plant=[1.0]), "either tau"),
    (lambda d: d["sweep"].update(tau_p=[1.0]), "'tau_p'"),            # renamed keys: the fix lists tau_plant
    (lambda d: d["sweep"].update(tau_c=[1.0]), "tau_plant, tau_commander"),
    (lambda d: d["sweep"].update(missions=["a"]), "sweep.missions"),  # names are exact
    (lambda d: d["sweep"].update(horizon="40"), "sweep.horizon"),
    (lambda d: d["sweep"].update(missions=["Z"]), "sweep.missions"),
    (lambda d: d["commanders"].update(n=0), "commanders.n"),
    (lambda d: d["commanders"].update(seed=1.5), "commanders.seed"),
    (lambda d: d["commanders"]["kappa"].update(k_p={"dist": "fixed", "value": 4.0}), "commanders.kappa.k_p"),
    (lambda d: d["commanders"]["kappa"].update(trust_rate={"dist": "beta", "a": 1}), "trust_rate.dist"),
    (lambda d: d["commanders"]["kappa"].update(trust_rate={"dist": "uniform", "lo": 1.0}), "needs hi"),
    (lambda d: d["commanders"]["kappa"].update(trust_rate={"dist": "uniform", "lo": 2.0, "hi": 1.0}), "below hi"),
    (lambda d: d["commanders"]["kappa"].update(trust_rate="uniform(0, 1)"), "'dist' key"),
    (lambda d: d["model"].update(name="nope"), "model.name"),
    (lambda d: d["model"]["settings"].update(n_agentz=3), "model.settings"),
    (lambda d: d["model"].pop("name"), "model.name"),
    (lambda d: d["simulation"].update(integrator="euler"), "[simulation]"),
])
def test_spec_errors_name_the_key_and_the_fix(mutate, key):
    d = spec_dict()
    mutate(d)
    with pytest.raises(SweepSpecError) as err:
        SweepSpec.from_dict(d)
    assert key in str(err.value) and "Fix:" in str(err.value)


def test_bad_toml_is_reported(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\nmissions = 1\n")
    with pytest.raises(SweepSpecError, match="not valid TOML"):
        SweepSpec.from_toml(bad)


def test_commander_draws_are_seeded_per_commander():
    small, big = SweepSpec.from_dict(spec_dict(n=3)), SweepSpec.from_dict(spec_dict(n=40))
    assert [small.commander_kappa(i) for i in range(3)] == [big.commander_kappa(i) for i in range(3)]
    other = SweepSpec.from_dict(spec_dict(n=3, seed=4))
    assert small.commander_kappa(0) != other.commander_kappa(0)
    draws = np.array([[big.commander_kappa(i)[k] for k in ("intervention_gain", "trust_rate")] for i in range(40)])
    assert np.all((draws[:, 0] >= 1.3) & (draws[:, 0] <= 1.7)) and np.all((draws[:, 1] >= 0.25) & (draws[:, 1] < 1.0))
    assert all(big.commander_kappa(i)["weight_found"] == 0.9 for i in range(40))


def test_settle_time():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert settle_time(t, np.array([1.0, 0.005, 0.02, 0.001]), 0.01) == 3.0
    assert np.isnan(settle_time(t, np.array([1.0, 0.0, 0.0, 0.5]), 0.01))
    assert settle_time(t, np.zeros(4), 0.01) == 0.0


# ---------------------------------------------------------------- running
@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    spec = SweepSpec.from_dict(spec_dict())
    out = tmp_path_factory.mktemp("small")
    return spec, run_sweep(spec, out, scheduler="synchronous"), out


def test_table_schema_and_facts(small_run):
    spec, res, _ = small_run
    t = res.table
    assert len(t) == spec.n_runs == 2 * 2 * 4
    kappa_cols = [c for c in t.columns if c.startswith("kappa_")]
    assert sorted(kappa_cols) == sorted("kappa_" + k for k in KAPPA)
    assert [c for c in t.columns if not c.startswith("kappa_")] == list(COLUMNS)
    assert t["certificate_margin"].isna().all()
    assert (t["termination"] == "END_OF_HORIZON").all()
    assert (t["tau_plant"] == t["tau_commander"]).all()
    assert (t["periodic_samples"] == np.floor(3.0 / t["tau_commander"] + 1e-9).astype(int)).all()
    assert np.allclose(t["commander_saved"], t["periodic_samples"] - t["commander_samples"])
    # the example's own criterion (registry hook): max(|P-P*|, |T-T*|) <= CONVERGENCE_TOL
    assert res.convergence == {"metric": "max(|P-P*|, |T-T*|) at horizon", "threshold": CONVERGENCE_TOL}
    assert t["metric"].notna().all() and (t["converged"] == (t["metric"] <= CONVERGENCE_TOL)).all()
    # A_c depends on the commander's traits: different commanders, different distances
    assert t.groupby("commander")["metric"].first().nunique() == spec.n_commanders
    assert list(t[["mission", "tau_plant", "commander"]].itertuples(index=False)) == sorted(
        t[["mission", "tau_plant", "commander"]].itertuples(index=False))


def test_same_seed_same_table_and_parquet_round_trip(small_run, tmp_path):
    spec, res, out = small_run
    again = run_sweep(spec, tmp_path, scheduler="synchronous")
    pd.testing.assert_frame_equal(res.table, again.table)
    loaded = SweepResult.load(out)
    pd.testing.assert_frame_equal(loaded.table, res.table)
    assert loaded.spec == spec and loaded.convergence == res.convergence
    summary = res.summary()
    assert len(summary) == 4 and (summary["runs"] == 4).all() and summary["certified_fraction"].isna().all()


def test_resume_after_interruption(small_run, tmp_path, monkeypatch):
    spec, uninterrupted, _ = small_run
    real, calls = _sweep.simulate_chunk, []

    def failing(spec_, mission, commanders):
        calls.append(mission)
        if len(calls) == 3:
            raise KeyboardInterrupt("interrupted in the third task")
        return real(spec_, mission, commanders)

    monkeypatch.setattr(_sweep, "simulate_chunk", failing)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, scheduler="synchronous")
    parts = sorted((tmp_path / f"parts-{spec.digest()}").glob("*.parquet"))
    assert len(parts) == 2 and not (tmp_path / "runs.parquet").exists()
    calls.clear()
    resumed = run_sweep(spec, tmp_path, scheduler="synchronous")
    assert len(calls) == 2  # only the two missing tasks ran
    pd.testing.assert_frame_equal(resumed.table, uninterrupted.table)
    meta = json.loads((tmp_path / "spec.json").read_text())
    assert meta["tasks_resumed"] == 2 and meta["tasks_run"] == 2


def test_certificate_hook_and_figures(small_run):
    import matplotlib.pyplot as plt

    _, res, _ = small_run
    cert = res.with_certificate_margins(lambda row: 1.0 - row["tau_commander"])
    s = cert.summary()
    assert np.allclose(s["certified_fraction"], (s["tau_commander"] < 1.0).astype(float))
    conv = cert.plot_convergence()
    assert len(conv["simulated"]) == 2 and len(conv["certified"]) == 2
    heat = res.plot_samples_saved()
    assert len(heat["meshes"]) == 1
    before = dict(plt.rcParams)
    assert dict(plt.rcParams) == before
    plt.close("all")


def test_unknown_scheduler(small_run, tmp_path):
    spec = SweepSpec.from_dict(spec_dict(n=1, missions=("A",), taus=(1.0,)))
    with pytest.raises(ValueError, match="scheduler must be"):
        run_sweep(spec, tmp_path, scheduler="gpu")


@pytest.mark.slow
def test_three_missions_20_taus_50_commanders_local_and_distributed_agree(tmp_path):
    """3 missions x 20 tau values x 50 commanders = 3000 runs, local default and a LocalCluster.

    Fast enough for the suite only because of the reduced model (3 agents, 2 survivors),
    a 3 s horizon and loose tolerances; the full-size timing is in docs/sweeps.md.
    """
    from distributed import Client, LocalCluster

    d = spec_dict(n=50, taus=(), horizon=3.0, chunk=25, missions=("A", "B", "C"))
    d["sweep"]["tau"] = {"start": 0.3, "stop": 3.0, "num": 20, "spacing": "log"}
    spec = SweepSpec.from_dict(d)
    assert spec.n_runs == 3000
    local = run_sweep(spec, tmp_path / "local")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dist = run_sweep(spec, tmp_path / "dist", scheduler=client)
    assert len(local.table) == 3000
    pd.testing.assert_frame_equal(local.table, dist.table)
    assert local.table["commander"].nunique() == 50 and local.table["tau_commander"].nunique() == 20


# ---------------------------------------------------------------- a one-sampler model
@pytest.fixture(scope="module")
def tabuada_run(tmp_path_factory):
    spec = SweepSpec.from_dict(tabuada_dict())
    return run_sweep(spec, tmp_path_factory.mktemp("tabuada"), scheduler="synchronous")


def test_tabuada_sweep_converges_below_the_periodic_limit_only(tabuada_run):
    """Generic criterion (no registry hook): distance to the operating point, here the origin."""
    t = tabuada_run.table
    assert [c for c in t.columns if not c.startswith("kappa_")] == list(COLUMNS)
    assert list(t["tau_plant"]) == list(TABUADA_TAUS) and t["tau_commander"].isna().all()
    assert list(t["converged"]) == [True, True, False]
    assert (t["metric"][:2] <= EQUILIBRIUM_TOL).all() and t["metric"].iloc[2] > 1e3
    assert (t["commander_samples"] == 0).all() and (t["commander_saved"] == 0).all()
    assert (t["plant_samples"] <= t["periodic_samples"]).all() and (t["plant_samples"] > 0).all()
    assert np.allclose(t["saved_fraction"], 1 - t["plant_samples"] / t["periodic_samples"])
    assert t["settle_time"][:2].between(0.0, 30.0).all() and np.isnan(t["settle_time"].iloc[2])
    assert tabuada_run.convergence["threshold"] == EQUILIBRIUM_TOL
    s = tabuada_run.summary()
    assert len(s) == 3 and list(s["converged_fraction"]) == [1.0, 1.0, 0.0]
    import matplotlib.pyplot as plt

    assert len(tabuada_run.plot_convergence()["simulated"]) == 1
    assert len(tabuada_run.plot_samples_saved()["meshes"]) == 1
    plt.close("all")


def test_cli_sweep_on_a_one_sampler_model(tmp_path):
    spec = tmp_path / "tabuada.toml"
    spec.write_text('[model]\nname = "tabuada2007"\n[sweep]\nmissions = ["unit_x1"]\ntau = [0.3, 0.8]\n'
                    'horizon = 30.0\n')
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--scheduler", "synchronous",
                                    "--no-progress", "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    assert [r["converged_fraction"] for r in rows] == [1.0, 0.0]
    assert (out / "runs.parquet").is_file() and (out / "spec.json").is_file()
    assert SweepResult.load(out).table["converged"].tolist() == [True, False]
