"""The DMP baseline: fit, reproduction, time-driven stepping, model-file roundtrip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import (
    angular_distance,
    make_continuous,
    quat_from_rotvec,
    quat_mul,
)
from posedyn_cli.io.model_codecs import DMP_KIND as MODEL_KIND
from posedyn_cli.io.model_codecs import DMP_VERSION as MODEL_VERSION
from posedyn_cli.io.model_file import ModelFile, load_model, save_model
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.learning.dmp_fit import fit_dmp
from posedyn_cli.learning.dmp_model import DmpFit, load_dmp
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.models import load_model as load_model_any
from posedyn_cli.learning.models import load_planner
from posedyn_cli.learning.position_dmp import fit_position_dmp, rollout_position_dmp


def synthetic_demo(n: int = 501, duration: float = 10.0, wrench: bool = True) -> Trajectory:
    """A smooth 3-D pose demo: 0.32 m path, 60° of rotation about a turning axis, 50 Hz.

    Minimum-jerk timing, so it starts and ends at rest like a real demonstration.
    """
    t = np.linspace(0.0, duration, n)
    s = t / duration
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    pos = np.stack(
        [0.4 + 0.25 * m, 0.08 * np.sin(np.pi * m), 0.05 + 0.02 * np.sin(2 * np.pi * m)], axis=1
    )
    axis = np.stack([np.cos(0.5 * np.pi * m), np.sin(0.5 * np.pi * m), np.full_like(m, 0.3)], 1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q = quat_mul(quat_from_rotvec(axis * np.radians(60.0) * m[:, None]), [0.0, 1.0, 0.0, 0.0])
    q = make_continuous(q)
    extra: dict[str, np.ndarray] = {}
    if wrench:
        rng = np.random.default_rng(3)
        fz = 10.0 + np.sin(3.0 * t) + 0.3 * rng.standard_normal(n)
        zero = np.zeros(n)
        extra = {"fx": zero, "fy": zero, "fz": fz, "tx": zero, "ty": zero, "tz": zero}
    return Trajectory(pose_frame(t, pos, q, **extra), kind="demo")


@pytest.fixture(scope="module")
def demo() -> Trajectory:
    return synthetic_demo()


@pytest.fixture(scope="module", params=["joint7", "cartesian"])
def fit(request: pytest.FixtureRequest, demo: Trajectory) -> DmpFit:
    return fit_dmp(demo, variant=request.param, n_weights=50)


# Measured (movement_primitives 0.9.1, this demo, 50 weights): position RMSE 0.0016 mm
# for both; orientation RMSE 0.0003° (joint7) and 0.011° (cartesian, Euler on 1 ms
# sub-steps). The bounds leave ~10x headroom and still fail on a one-period time shift
# (0.73 mm), which the unpatched library RK4 step produced.
POSITION_RMSE_MM = 0.02
ORIENTATION_RMSE_DEG = {"joint7": 0.005, "cartesian": 0.05}


def test_reproduces_demo_from_its_start(fit: DmpFit, demo: Trajectory) -> None:
    # stats are SI (m, rad, s) like the DS's
    assert 1e3 * fit.stats["position_rms"] < POSITION_RMSE_MM
    assert np.degrees(fit.stats["orientation_rms"]) < ORIENTATION_RMSE_DEG[fit.variant]
    assert fit.stats["position_rms"] <= fit.stats["position_max"]
    assert fit.stats["orientation_rms"] <= fit.stats["orientation_max"]
    assert 1e3 * fit.stats["end_error"] < 0.01
    assert fit.stats["fit_time"] > 0.0
    # the same figure measured independently of the stats code
    pos, quat = fit.planner().rollout(demo.positions[0], demo.quaternions[0], fit.demo_t)
    e = np.linalg.norm(pos - demo.positions, axis=1)
    assert 1e3 * np.sqrt(np.mean(e**2)) < POSITION_RMSE_MM
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)


def test_control_period_may_differ_from_demo_period(fit: DmpFit, demo: Trajectory) -> None:
    times = np.arange(0.0, fit.execution_time + 1e-9, 0.002)
    pos, quat = fit.planner().rollout(demo.positions[0], demo.quaternions[0], times)
    ref = np.stack([np.interp(times, fit.demo_t, demo.positions[:, i]) for i in range(3)], 1)
    e = np.linalg.norm(pos - ref, axis=1)
    assert 1e3 * np.sqrt(np.mean(e**2)) < POSITION_RMSE_MM
    at_samples = np.rint(fit.demo_t / 0.002).astype(int)
    rot = np.degrees(angular_distance(quat[at_samples], demo.quaternions))
    assert np.sqrt(np.mean(rot**2)) < ORIENTATION_RMSE_DEG[fit.variant]


def test_save_load_roundtrip_reproduces_identically(fit: DmpFit, tmp_path: Path) -> None:
    path = fit.save(tmp_path / "model.npz", {"source": "test"})
    model = load_model(path, {MODEL_KIND: MODEL_VERSION})
    assert model.meta["source"] == "test"
    assert model.meta["dmp"]["variant"] == fit.variant
    loaded = load_dmp(model)
    np.testing.assert_array_equal(loaded.weights, fit.weights)
    assert loaded.stats == pytest.approx(fit.stats)
    assert loaded.force is not None and fit.force is not None
    np.testing.assert_array_equal(loaded.force.values, fit.force.values)
    times = np.arange(0.0, 3.0, 0.02)
    start_p = fit.demo_positions[0] + [0.01, -0.02, 0.005]
    start_q = quat_mul(quat_from_rotvec([0.1, 0.0, -0.2]), fit.demo_quaternions[0])
    a = fit.planner().rollout(start_p, start_q, times)
    planner = load_dmp(model).planner()
    b = planner.rollout(start_p, start_q, times)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert planner.name == f"dmp-{fit.variant}"


def test_phase_advances_while_the_robot_is_held(fit: DmpFit) -> None:
    planner = fit.planner()
    p0, q0 = fit.demo_positions[0], fit.demo_quaternions[0]
    planner.reset(p0, q0)
    steps = [planner.step(p0, q0, 0.02) for _ in range(150)]
    assert planner.time == pytest.approx(3.0)
    assert planner.phase < 0.5
    # progress follows time, not the (unmoved) pose: 3 s at the demo's 50 Hz is sample 150
    assert steps[-1].demo_index == pytest.approx(150.0)
    assert np.all(np.diff([s.demo_index for s in steps]) > 0)
    # the DMP keeps asking to move, and its next pose is not the held pose
    speeds = np.array([np.linalg.norm(s.linear_velocity) for s in steps])
    assert speeds[-1] > 0.005
    assert np.linalg.norm(steps[-1].position - p0) > 1e-5
    assert not any(s.done for s in steps)


def test_done_needs_time_over_and_goal_reached(fit: DmpFit) -> None:
    planner = fit.planner()
    goal_p, goal_q = fit.demo_positions[-1], fit.demo_quaternions[-1]
    planner.reset(fit.demo_positions[0], fit.demo_quaternions[0])
    # at the goal but early: not done
    assert not planner.step(goal_p, goal_q, 0.5).done
    while planner.time < fit.execution_time:
        far = planner.step(goal_p + [0.01, 0.0, 0.0], goal_q, 0.5)
    assert not far.done
    assert planner.step(goal_p + [0.002, 0.0, 0.0], goal_q, 0.5).done


def test_displaced_start_converges_to_goal(fit: DmpFit) -> None:
    planner = fit.planner()
    times = np.arange(0.0, fit.execution_time + 5.0, 0.02)
    start_p = fit.demo_positions[0] + [0.05, 0.05, 0.03]
    start_q = quat_mul(quat_from_rotvec([0.3, -0.2, 0.1]), fit.demo_quaternions[0])
    pos, quat = planner.rollout(start_p, start_q, times)
    assert np.linalg.norm(pos[-1] - fit.demo_positions[-1]) < 0.003
    assert np.degrees(angular_distance(quat[-1], fit.demo_quaternions[-1])) < 1.0


def test_velocity_matches_next_pose(fit: DmpFit) -> None:
    planner = fit.planner()
    p, q = fit.demo_positions[0], fit.demo_quaternions[0]
    planner.reset(p, q)
    for _ in range(100):
        s = planner.step(p, q, 0.02)
        np.testing.assert_allclose(p + 0.02 * s.linear_velocity, s.position, atol=1e-12)
        dq = quat_from_rotvec(0.02 * s.angular_velocity)
        assert angular_distance(quat_mul(dq, q), s.quaternion) < 1e-9
        p, q = s.position, s.quaternion


def test_desired_force_is_the_smoothed_demo_force(fit: DmpFit, demo: Trajectory) -> None:
    planner = fit.planner()
    expected = ForceProfile.fit(demo.t, demo.wrench[:, 2]).values
    assert planner.desired_force(0.0) == pytest.approx(expected[0])
    assert planner.desired_force(123.4) == pytest.approx(expected[123])
    assert planner.desired_force(1e6) == pytest.approx(expected[-1])
    # smoothed: much closer to the noise-free force than the raw samples are
    clean = 10.0 + np.sin(3.0 * demo.t)
    raw = demo.wrench[:, 2]
    assert np.sqrt(np.mean((expected - clean) ** 2)) < 0.5 * np.sqrt(np.mean((raw - clean) ** 2))


def test_demo_without_wrench_has_no_desired_force(tmp_path: Path) -> None:
    fit = fit_dmp(synthetic_demo(n=101, wrench=False), variant="joint7", n_weights=10)
    assert fit.force is None
    model = load_model(fit.save(tmp_path / "m.npz", {}), [MODEL_KIND])
    planner = load_dmp(model).planner()
    with pytest.raises(DataError, match="no demo force"):
        planner.desired_force(3.0)


def test_bad_variant_and_settings(demo: Trajectory) -> None:
    with pytest.raises(ValueError, match="'quaternion' is not a DMP variant"):
        fit_dmp(demo, variant="quaternion")
    with pytest.raises(ValueError, match="n_weights"):
        fit_dmp(demo, n_weights=1)
    with pytest.raises(ValueError, match="alpha_y"):
        fit_dmp(demo, alpha_y=-1.0)
    with pytest.raises(ValueError, match="regularization"):
        fit_dmp(demo, regularization="ridge")
    with pytest.raises(ValueError, match="regularization"):
        fit_dmp(demo, regularization=-1.0)


def test_bad_demos() -> None:
    short = synthetic_demo(n=9)
    with pytest.raises(DataError, match="9 samples"):
        fit_dmp(short)
    still = synthetic_demo(n=50)
    still.data[["x", "y", "z"]] = 0.3
    still.data[["qw", "qx", "qy", "qz"]] = [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(DataError, match="does not move"):
        fit_dmp(still)


def test_load_rejects_other_kinds_and_broken_files(tmp_path: Path, fit: DmpFit) -> None:
    with pytest.raises(DataError, match="expected 'model-dmp'"):
        load_dmp(ModelFile(kind="model-ds", version=1))
    with pytest.raises(DataError, match="version 3, expected 'model-dmp' version 1 or 2"):
        load_dmp(ModelFile(kind=MODEL_KIND, version=3))
    model = load_model(fit.save(tmp_path / "m.npz", {}), [MODEL_KIND])
    broken = dict(model.arrays)
    del broken["weights"]
    with pytest.raises(DataError, match="lacks weights"):
        load_dmp(ModelFile(MODEL_KIND, MODEL_VERSION, broken, model.meta))
    bad_shape = dict(model.arrays, weights=model.arrays["weights"][:, :-1])
    with pytest.raises(DataError, match="inconsistent shapes"):
        load_dmp(ModelFile(MODEL_KIND, MODEL_VERSION, bad_shape, model.meta))
    bad_meta = {**model.meta, "dmp": {**model.meta["dmp"], "variant": "other"}}
    with pytest.raises(DataError, match="bad settings"):
        load_dmp(ModelFile(MODEL_KIND, MODEL_VERSION, model.arrays, bad_meta))
    # a model file of another kind on disk is refused by the loader
    other = save_model(tmp_path / "ds.npz", "model-ds", 1, {"a": np.zeros(2)}, {})
    with pytest.raises(DataError, match="model kind is 'model-ds'"):
        load_model(other, {MODEL_KIND: MODEL_VERSION})


def test_version_1_files_load_with_their_stats_in_si(fit: DmpFit, tmp_path: Path) -> None:
    # a model-dmp/1 file: same arrays and settings, statistics in mm / deg / s-suffixed keys
    current = load_model(fit.save(tmp_path / "m2.npz", {}), [MODEL_KIND])
    s = fit.stats
    v1_stats = {
        "fit_time_s": s["fit_time"],
        "rmse_position_mm": 1e3 * s["position_rms"],
        "rmse_orientation_deg": float(np.degrees(s["orientation_rms"])),
        "max_position_mm": 1e3 * s["position_max"],
        "max_orientation_deg": float(np.degrees(s["orientation_max"])),
        "goal_position_mm": 1e3 * s["end_error"],
        "regularization": s["regularization"],
        "forcing_tail_ratio": 0.5,
    }
    old = save_model(
        tmp_path / "m1.npz", MODEL_KIND, 1, current.arrays, {**current.meta, "fit_stats": v1_stats}
    )
    loaded = load_model_any(old)
    assert isinstance(loaded, DmpFit)
    assert set(loaded.stats) == {
        "fit_time",
        "position_rms",
        "orientation_rms",
        "position_max",
        "orientation_max",
        "end_error",
        "regularization",
        "forcing_tail_ratio",
    }
    for key in (
        "fit_time",
        "position_rms",
        "orientation_rms",
        "position_max",
        "orientation_max",
        "end_error",
        "regularization",
    ):
        assert loaded.stats[key] == pytest.approx(s[key], rel=1e-12), key
    assert loaded.stats["forcing_tail_ratio"] == 0.5
    np.testing.assert_array_equal(loaded.weights, fit.weights)
    # and it plans exactly as the current file does
    a = load_planner(old).step(fit.demo_positions[0], fit.demo_quaternions[0], 0.02)
    b = load_planner(tmp_path / "m2.npz").step(fit.demo_positions[0], fit.demo_quaternions[0], 0.02)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.quaternion, b.quaternion)


def test_position_dmp_reproduces_a_2d_shape() -> None:
    t = np.linspace(0.0, 2.5, 1000)
    s = t / t[-1]
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    y = np.stack([-40.0 * (1 - m), 20.0 * np.sin(np.pi * m)], axis=1)  # mm, ends at 0
    dmp = fit_position_dmp(t, y, n_weights=50)
    rep = rollout_position_dmp(dmp, y[0], t)
    # measured 7e-5 mm RMSE; the unpatched library RK4 step (one period early) gives 0.067 mm
    assert np.sqrt(np.mean(np.sum((rep - y) ** 2, axis=1))) < 0.02
    moved = rollout_position_dmp(dmp, y[0] + [5.0, -5.0], t)
    assert np.linalg.norm(moved[-1]) < 0.5


def test_after_a_long_hold_it_cuts_straight_to_the_goal(fit: DmpFit) -> None:
    """The paper's DMP failure: once the phase has run out, the demo path is lost."""
    planner = fit.planner()
    p, q = fit.demo_positions[0], fit.demo_quaternions[0]
    planner.reset(p, q)
    for _ in range(int(fit.execution_time / 0.02)):
        planner.step(fit.demo_positions[0], fit.demo_quaternions[0], 0.02)  # held at the start
    path = []
    for _ in range(int(8.0 / 0.02)):
        s = planner.step(p, q, 0.02)
        p, q = s.position, s.quaternion
        path.append(p)
    off_path = [np.min(np.linalg.norm(fit.demo_positions - x, axis=1)) for x in path]
    assert np.linalg.norm(p - fit.demo_positions[-1]) < 0.01  # it still heads for the goal
    assert max(off_path) > 0.03  # but not along the demo (which bows out by 80 mm)
