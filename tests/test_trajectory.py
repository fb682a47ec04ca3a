"""HybridTrajectory: access, sample counts, tables, storage and plots."""

from __future__ import annotations

import json

import casadi as ca
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from hai_analysis._errors import ParameterError  # noqa: E402
from hai_analysis.simulate import (  # noqa: E402
    HybridSystem,
    HybridTrajectory,
    JumpComponent,
    TerminationCause,
    simulate,
)

FAST, SLOW = 0.2, 0.5
HORIZON = 2.1


@pytest.fixture(scope="module")
def two_rate() -> HybridSystem:
    """Two periodic samplers (periods FAST, SLOW) of a decaying state z' = -z."""
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    z, tau_f, tau_s = x[0], x[1], x[2]

    def fun(name: str, expr: ca.SX) -> ca.Function:
        return ca.Function(name, [t, x, p], [expr])

    return HybridSystem(
        "two_rate",
        ("z", "tau_fast", "tau_slow"),
        fun("f", ca.vertcat(-z, 1, 1)),
        (
            JumpComponent("fast", fun("d_f", tau_f - p[0]), fun("g_f", ca.vertcat(z, 0, tau_s))),
            JumpComponent("slow", fun("d_s", tau_s - p[1]), fun("g_s", ca.vertcat(z, tau_f, 0))),
        ),
        param_names=("T_fast", "T_slow"),
        param_values=np.array([FAST, SLOW]),
        outputs=fun("y", ca.vertcat(2 * z, tau_f + tau_s)),
        output_names=("twice_z", "timers"),
    )


@pytest.fixture(scope="module")
def traj(two_rate: HybridSystem) -> HybridTrajectory:
    return simulate(two_rate, [1.0, 0.0, 0.0], (0.0, HORIZON))


def test_arc_layout_and_access(traj):
    assert traj.success and traj.termination is TerminationCause.END_OF_HORIZON
    assert np.all(np.diff(traj.t) >= 0)
    assert set(np.diff(traj.j)) <= {0, 1}
    # one extra point (t, j+1) per jump
    assert traj.j[-1] == traj.n_jumps
    np.testing.assert_allclose(traj.state("z"), np.exp(-traj.t), rtol=1e-10)
    np.testing.assert_allclose(traj.output("twice_z"), 2 * traj.state("z"), rtol=1e-14)
    with pytest.raises(ParameterError, match="not a state"):
        traj.state("w")
    with pytest.raises(ValueError):  # read-only arrays
        traj.x[0, 0] = 5.0


def test_sample_counts_and_periodic_comparison(traj):
    assert traj.sample_count("fast") == int(HORIZON / FAST) == 10
    assert traj.sample_count(1) == int(HORIZON / SLOW) == 4
    assert traj.sample_count() == 14
    np.testing.assert_allclose(traj.sample_times("slow"), SLOW * np.arange(1, 5), atol=1e-9)
    assert traj.periodic_sample_count(FAST) == traj.sample_count("fast")
    assert traj.periodic_sample_count(0.7) == 3  # 0.7, 1.4, 2.1 (horizon exactly 3 periods)
    with pytest.raises(ParameterError, match="period"):
        traj.periodic_sample_count(0.0)
    with pytest.raises(ParameterError, match="not a jump component"):
        traj.sample_times("medium")


def test_to_pandas_columns(traj):
    df = traj.to_pandas()
    assert list(df.columns) == ["t", "j", "z", "tau_fast", "tau_slow", "twice_z", "timers"]
    assert len(df) == traj.t.size
    samples = traj.samples_to_pandas()
    assert list(samples.columns[:4]) == ["t", "j", "component", "component_name"]
    assert "z_before" in samples and "tau_slow_after" in samples
    assert samples["component_name"].value_counts().to_dict() == {"fast": 10, "slow": 4}
    np.testing.assert_array_equal(samples["tau_fast_after"][samples["component_name"] == "fast"], 0.0)


def test_save_load_round_trip(traj, tmp_path):
    path = traj.save(tmp_path / "run.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no temp file left
    back = HybridTrajectory.load(path)
    for name in ("t", "j", "x", "y", "params", "sample_component", "sample_t", "sample_j",
                 "sample_x_before", "sample_x_after"):  # fmt: skip
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.state_names == traj.state_names and back.component_names == traj.component_names
    assert back.termination is traj.termination and back.message == traj.message
    with np.load(path, allow_pickle=False) as data:
        assert json.loads(str(data["metadata"]))["system_name"] == "two_rate"


def test_failed_save_leaves_no_file(traj, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        traj.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def test_empty_log_round_trip(tmp_path):
    flat = HybridTrajectory(t=[0.0, 1.0], j=[0, 0], x=[[1.0], [2.0]], y=[], state_names=("x",),
                            termination="STEP_FAILURE")  # fmt: skip
    assert flat.n_jumps == 0 and flat.y.shape == (2, 0) and flat.sample_x_before.shape == (0, 1)
    back = HybridTrajectory.load(flat.save(tmp_path / "flat.npz"))
    assert back.termination is TerminationCause.STEP_FAILURE and back.samples_to_pandas().empty


def test_inconsistent_arrays_are_rejected():
    with pytest.raises(ParameterError, match="inconsistent"):
        HybridTrajectory(t=[0.0, 1.0], j=[0], x=[[1.0], [2.0]], y=[], state_names=("x",))


def test_plot_returns_artists_without_global_state(traj):
    before = dict(plt.rcParams)
    fig, ax = plt.subplots()
    lines = traj.plot(["z", "timers"], ax=ax)
    assert len(lines) == 2 and all(line.axes is ax for line in lines)
    # jumps are breaks (NaN), not drawn segments
    assert np.isnan(lines[1].get_ydata()).sum() == traj.n_jumps
    events = traj.plot_samples()
    assert len(events) == 2
    np.testing.assert_allclose(sorted(events[1].get_positions()), traj.sample_times("slow"))
    assert dict(plt.rcParams) == before
    with pytest.raises(ParameterError, match="neither a state nor an output"):
        traj.plot(["nope"], ax=ax)
    plt.close("all")
