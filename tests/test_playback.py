"""The offline baseline: the demo played back against time."""

from __future__ import annotations

import numpy as np
import pytest

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import (
    angular_distance,
    make_continuous,
    quat_from_rotvec,
    quat_mul,
    quat_slerp,
)
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.playback import OfflinePlanner


def make_demo(n: int = 201, wrench: bool = True) -> Trajectory:
    """4 s demo, slightly uneven sampling, 0.2 m of travel and 90° about a turning axis."""
    rng = np.random.default_rng(7)
    t = np.cumsum(np.r_[0.0, 0.02 + 0.002 * rng.uniform(-1, 1, n - 1)])
    s = t / t[-1]
    pos = np.stack([0.5 + 0.2 * s, 0.05 * np.sin(2 * np.pi * s), 0.1 * s**2], axis=1)
    axis = np.stack([np.cos(s), np.sin(s), np.ones_like(s)], axis=1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q = make_continuous(quat_mul(quat_from_rotvec(axis * (0.5 * np.pi * s)[:, None]), [0, 0, 1, 0]))
    extra: dict[str, np.ndarray] = {}
    if wrench:
        zero = np.zeros(n)
        fz = 8.0 + 2.0 * s + 0.4 * rng.standard_normal(n)
        extra = {"fx": zero, "fy": zero, "fz": fz, "tx": zero, "ty": zero, "tz": zero}
    return Trajectory(pose_frame(t, pos, q, **extra), kind="demo")


@pytest.fixture(scope="module")
def demo() -> Trajectory:
    return make_demo()


def test_plays_back_the_demo_poses_at_the_demo_times(demo: Trajectory) -> None:
    planner = OfflinePlanner.from_demo(demo)
    planner.reset(demo.positions[0], demo.quaternions[0])
    far_p, far_q = np.array([9.0, 9.0, 9.0]), np.array([0.0, 0.0, 0.0, 1.0])
    for k in range(1, len(demo)):
        # the measured pose is ignored: feed something far away
        s = planner.step(far_p, far_q, float(demo.t[k] - demo.t[k - 1]))
        np.testing.assert_allclose(s.position, demo.positions[k], atol=1e-12)
        assert angular_distance(s.quaternion, demo.quaternions[k]) < 1e-7
        assert s.demo_index == pytest.approx(k)
        assert not s.done


def test_velocity_is_the_demo_velocity_between_samples(demo: Trajectory) -> None:
    planner = OfflinePlanner.from_demo(demo)
    planner.reset(demo.positions[0], demo.quaternions[0])
    dt = 0.007  # not the demo period
    t_prev = 0.0
    t0 = demo.t - demo.t[0]
    for _ in range(300):
        s = planner.step(demo.positions[0], demo.quaternions[0], dt)
        t_now = t_prev + dt
        expected = np.stack([np.interp(t_now, t0, demo.positions[:, i]) for i in range(3)])
        np.testing.assert_allclose(s.position, expected, atol=1e-12)
        i = min(int(np.searchsorted(t0, t_now, side="right")) - 1, len(t0) - 2)
        frac = (t_now - t0[i]) / (t0[i + 1] - t0[i])
        if t_now < t0[-1]:
            q_exp = quat_slerp(demo.quaternions[i], demo.quaternions[i + 1], frac)
            assert angular_distance(s.quaternion, q_exp) < 1e-7
            assert s.demo_index == pytest.approx(i + frac)
        # velocity times dt carries the previous reference pose onto the new one
        p_prev, q_prev, _ = planner.reference(t_prev)
        np.testing.assert_allclose(p_prev + dt * s.linear_velocity, s.position, atol=1e-12)
        q_next = quat_mul(quat_from_rotvec(dt * s.angular_velocity), q_prev)
        assert angular_distance(q_next, s.quaternion) < 1e-9
        t_prev = t_now


def test_after_the_demo_it_holds_the_last_pose(demo: Trajectory) -> None:
    planner = OfflinePlanner.from_demo(demo)
    planner.reset(demo.positions[0], demo.quaternions[0])
    last_p, last_q = demo.positions[-1], demo.quaternions[-1]
    s = planner.step(last_p + [0.01, 0, 0], last_q, planner.duration + 1.0)
    assert not s.done  # time is over but the robot is 10 mm off the end
    s = planner.step(last_p + [0.002, 0, 0], last_q, 0.02)
    assert s.done
    np.testing.assert_allclose(s.linear_velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.angular_velocity, 0.0, atol=1e-12)
    assert s.demo_index == len(demo) - 1
    planner.reset(last_p, last_q)
    assert planner.time == 0.0
    assert not planner.step(last_p, last_q, 0.02).done  # at the end but early


def test_desired_force_is_the_smoothed_demo_force(demo: Trajectory) -> None:
    planner = OfflinePlanner.from_demo(demo)
    expected = ForceProfile.fit(demo.t, demo.wrench[:, 2]).values
    assert planner.desired_force(0.0) == pytest.approx(expected[0])
    assert planner.desired_force(57.6) == pytest.approx(expected[58])
    assert planner.desired_force(-3.0) == pytest.approx(expected[0])
    clean = 8.0 + 2.0 * (demo.t / demo.t[-1])
    raw = demo.wrench[:, 2]
    assert np.sqrt(np.mean((expected - clean) ** 2)) < 0.5 * np.sqrt(np.mean((raw - clean) ** 2))


def test_without_wrench_there_is_no_desired_force() -> None:
    planner = OfflinePlanner.from_demo(make_demo(n=30, wrench=False))
    assert planner.force is None
    with pytest.raises(DataError, match="no wrench"):
        planner.desired_force(1.0)


def test_wrench_must_be_the_contact_wrench_in_the_tool_frame(demo: Trajectory) -> None:
    inner = Trajectory(demo.data, kind="demo", fields={"fx": {"frame": "S_in"}})
    with pytest.raises(DataError, match="frame 'S_in', expected the contact wrench in"):
        OfflinePlanner.from_demo(inner)
    tool = Trajectory(demo.data, kind="demo", fields={"fx": {"frame": "E"}})
    assert OfflinePlanner.from_demo(tool).force is not None


def test_bad_inputs(demo: Trajectory) -> None:
    with pytest.raises(DataError, match="at least 2"):
        OfflinePlanner(demo.t[:1], demo.positions[:1], demo.quaternions[:1])
    with pytest.raises(DataError, match="strictly increasing"):
        OfflinePlanner(demo.t[::-1], demo.positions, demo.quaternions)
    short_force = ForceProfile.fit(demo.t[:50], demo.wrench[:50, 2])
    with pytest.raises(DataError, match="force profile has 50 samples"):
        OfflinePlanner(demo.t, demo.positions, demo.quaternions, force=short_force)
    planner = OfflinePlanner.from_demo(demo)
    with pytest.raises(ValueError, match="dt must be > 0"):
        planner.step(demo.positions[0], demo.quaternions[0], 0.0)
