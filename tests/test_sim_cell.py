"""The MuJoCo cell: sensor model (signs, frames), gravity, IK/servo tracking, blow-ups."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest

from posedyn_cli.config import load_pipeline, section
from posedyn_cli.control.sensing import contact_wrench
from posedyn_cli.errors import SimulationError
from posedyn_cli.geometry.quaternion import matrix_from_quat, quat_from_rotvec, quat_mul
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.config import OperatorConfig
from posedyn_cli.sim.operator import ConstantWrench, Grip, RelativeScript
from posedyn_cli.sim.setup import cell_from_pipeline

DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # tool z along -z_B


@pytest.fixture(scope="module")
def cell(repo_root) -> Cell:
    c = cell_from_pipeline(load_pipeline(repo_root / "pipelines" / "layup.toml"), seed=0)
    c.set_noise(0.0, 0.0)
    return c


def _hold(cell: Cell, p: np.ndarray, q: np.ndarray, n: int) -> None:
    for _ in range(n):
        cell.command(p, q)


def _mujoco_sensor(cell: Cell, site: str, body: str) -> np.ndarray:
    """MuJoCo's own force/torque sensor, gravity removed, as the external wrench (static)."""
    m, d = cell.model, cell.data
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    sensors = cell.mujoco_sensors()
    r = d.site_xmat[sid].reshape(3, 3)
    g = m.opt.gravity * m.body_subtreemass[bid]
    lever = d.subtree_com[bid] - d.site_xpos[sid]
    f = -sensors[f"{site}_force"] - r.T @ g
    tau = -sensors[f"{site}_torque"] - r.T @ np.cross(lever, g)
    return np.concatenate([f, tau])


@pytest.mark.parametrize("rotvec", [(0, 0, 0), (0.35, 0, 0), (0, -0.4, 0.6), (0.2, 0.3, 2.0)])
def test_gravity_compensated_readings_are_zero_at_rest(cell, rotvec):
    q = quat_mul(quat_from_rotvec(np.array(rotvec, float)), DOWN)
    p = np.array([0.45, 0.08, 0.32])
    cell.set_hand(None)
    cell.reset(p, q)
    _hold(cell, p, q, 25)
    st = cell.read()
    assert np.abs(st.wrench_inner[:3]).max() < 0.1
    assert np.abs(st.wrench_outer[:3]).max() < 0.1
    # MuJoCo's own sensors, compensated with the model's masses, agree at rest
    assert np.abs(_mujoco_sensor(cell, "s_in", "handle")[:3]).max() < 0.1
    assert np.abs(_mujoco_sensor(cell, "s_out", "tool")[:3]).max() < 0.1
    assert np.linalg.norm(st.position - p) < 1e-4


def test_known_push_on_the_handle_reads_back_through_both_sensors(cell):
    q = quat_mul(quat_from_rotvec(np.array([0.3, 0.0, 0.5])), DOWN)
    p = np.array([0.5, -0.05, 0.3])
    cell.reset(p, q)
    wrench = np.array([4.0, -3.0, 2.0, 0.1, 0.05, -0.2])  # {B}, at the grip point C0
    cell.set_hand(ConstantWrench(wrench))
    _hold(cell, p, q, 40)
    st = cell.read()
    r = matrix_from_quat(q)
    tool = cell.tool
    # S_in: the push in the S_in frame about its origin (C0 is handle - inner_sensor below)
    lever_b = r @ np.array([0.0, 0.0, tool.handle - tool.inner_sensor])
    f_s = r.T @ wrench[:3]
    tau_s = r.T @ (wrench[3:] + np.cross(lever_b, wrench[:3]))
    np.testing.assert_allclose(st.wrench_inner[:3], f_s, atol=0.02)
    np.testing.assert_allclose(st.wrench_inner[3:], tau_s, atol=0.005)
    # a hand pulling along +x_B reads +x_B: the convention of interfaces/robot.py
    np.testing.assert_allclose(r @ st.wrench_inner[:3], wrench[:3], atol=0.02)
    # S_out sees no hand
    assert np.abs(st.wrench_outer).max() < 0.02
    # and MuJoCo's own (static) sensor reading agrees with the cell's sensor model
    np.testing.assert_allclose(_mujoco_sensor(cell, "s_in", "handle"), st.wrench_inner, atol=0.05)
    cell.set_hand(None)


def test_pressing_on_the_mold_reads_contact_with_documented_signs(cell):
    xy = np.array([0.5, 0.05])
    h = float(cell.mold.height(xy))
    cell.set_hand(None)
    cell.reset(np.array([xy[0], xy[1], h + 0.001]), DOWN)
    target = np.array([xy[0], xy[1], h - 0.004])  # 4 mm into the mold: the pad gives
    for k in range(60):
        a = min(1.0, k / 30)
        cell.command((1 - a) * np.array([xy[0], xy[1], h + 0.001]) + a * target, DOWN)
    st = cell.read()
    contact = cell.contact_force()  # force of the mold on the tip, {B}
    assert contact[2] > 5.0
    fe = contact_wrench(st, cell.tool)
    assert fe[2] > 5.0  # pressing: F_e,z > 0
    np.testing.assert_allclose(fe[2], contact[2], rtol=0.02)  # tool z = -z_B
    # the outer reading is the external force on the tool, in {F} (z_F = -z_B)
    np.testing.assert_allclose(st.wrench_outer[2], -contact[2], rtol=0.02)
    # S_in (no hand) sees the same contact force
    np.testing.assert_allclose(st.wrench_inner[:3], st.wrench_outer[:3], atol=1e-9)
    np.testing.assert_allclose(
        _mujoco_sensor(cell, "s_out", "tool")[:3], st.wrench_outer[:3], atol=0.3
    )


@pytest.mark.parametrize("rotvec", [(0.3, 0.0, 0.0), (0.0, -0.35, 0.4)])
def test_tilted_press_moments_agree_with_mujocos_own_sensors(cell, rotvec):
    # tilted, the contact force is not along the tool axis: its moment r × f about each
    # sensor is well away from zero and the sign of the cross product shows
    q = quat_mul(quat_from_rotvec(np.array(rotvec, float)), DOWN)
    xy = np.array([0.5, 0.05])
    h = float(cell.mold.height(xy))
    cell.set_hand(None)
    start, target = np.array([*xy, h + 0.002]), np.array([*xy, h - 0.004])
    cell.reset(start, q)
    for k in range(80):
        a = min(1.0, k / 30)
        cell.command((1 - a) * start + a * target, q)
    st = cell.read()
    assert np.linalg.norm(st.wrench_outer[3:]) > 0.2 and np.linalg.norm(st.wrench_inner[3:]) > 0.4
    np.testing.assert_allclose(_mujoco_sensor(cell, "s_out", "tool"), st.wrench_outer, atol=0.01)
    np.testing.assert_allclose(_mujoco_sensor(cell, "s_in", "handle"), st.wrench_inner, atol=0.01)


def test_servo_tracks_a_line_at_5_cm_per_s_within_2_mm(cell):
    cell.set_hand(None)
    p0 = np.array([0.5, -0.15, 0.3])
    cell.reset(p0, DOWN)
    dt = cell.control_period
    errs = []
    for k in range(150):
        pc = p0 + np.array([0.0, 0.05 * dt * (k + 1), 0.0])
        cell.command(pc, DOWN)
        errs.append(np.linalg.norm(cell.read().position - pc))
    assert max(errs) < 2e-3


def test_noise_is_seeded_and_has_the_configured_sigma(repo_root):
    pl = load_pipeline(repo_root / "pipelines" / "layup.toml")
    a, b = cell_from_pipeline(pl, seed=7), cell_from_pipeline(pl, seed=7)
    p = np.array([0.45, 0.0, 0.3])
    samples = []
    for c in (a, b):
        c.reset(p, DOWN)
        s = []
        for _ in range(200):
            c.command(p, DOWN)
            s.append(c.read().wrench_inner[:3])
        samples.append(np.array(s))
    np.testing.assert_array_equal(samples[0], samples[1])
    sigma = a.config.noise_force
    assert 0.8 * sigma < samples[0].std() < 1.2 * sigma


def test_relative_script_pulls_the_handle_and_lets_go(cell, repo_root):
    p = np.array([0.5, 0.0, 0.3])
    cell.set_hand(None)
    cell.reset(p, DOWN)
    t0 = cell.time
    script = RelativeScript(t0 + 0.1, [(0.5, np.array([0.0, 0.05, 0.0])), (1.0, np.zeros(3))])
    op = section(load_pipeline(repo_root / "pipelines" / "layup.toml"), "operator", OperatorConfig)
    cell.set_hand(Grip(op, script))
    fy = []
    for _ in range(40):
        cell.command(p, DOWN)  # the arm holds still: the hand's spring pulls on it
        fy.append(cell.hand_wrench[1])
    assert max(fy) > 0.05 * op.stiffness * 0.8  # pulled ~5 cm worth of spring along +y
    for _ in range(30):
        cell.command(p, DOWN)
    assert np.abs(cell.hand_wrench).max() == 0.0  # released
    cell.set_hand(None)


def test_runaway_contact_force_is_a_simulation_error(cell):
    xy = np.array([0.45, -0.1])
    h = float(cell.mold.height(xy))
    cell.set_hand(None)
    cell.reset(np.array([xy[0], xy[1], h + 0.001]), DOWN)
    with pytest.raises(SimulationError, match="runaway contact force|pad bottomed out"):
        for k in range(200):
            cell.command(np.array([xy[0], xy[1], h - 0.0005 * k]), DOWN)


def test_unreachable_pose_is_a_simulation_error(cell):
    cell.set_hand(None)
    with pytest.raises(SimulationError, match="out of the arm's reach"):
        cell.reset(np.array([1.5, 0.0, 0.3]), DOWN)
    cell.reset(np.array([0.5, 0.0, 0.3]), DOWN)
    with pytest.raises(SimulationError, match="unreachable"):
        cell.command(np.array([1.4, 0.0, 0.3]), DOWN)


def test_link_poses_cover_the_arm(cell):
    cell.reset(np.array([0.5, 0.0, 0.3]), DOWN)
    lp = cell.link_poses()
    assert lp.names[0] == "base" and lp.names[-1] == "tool"
    assert lp.positions.shape == (len(lp.names), 3)
    np.testing.assert_allclose(np.linalg.norm(lp.quaternions, axis=1), 1.0, atol=1e-9)
    assert cell.joint_positions().shape == (6,)


def test_hfield_matches_the_analytic_mold(cell, repo_root):
    sys.path.insert(0, str(repo_root / "datasets"))
    try:
        from make_mold import mold_height
    finally:
        sys.path.pop(0)
    m, d = cell.model, cell.data
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    for _ in range(10):
        x, y = rng.uniform(0.32, 0.68), rng.uniform(-0.28, 0.28)
        gid = np.zeros(1, np.int32)
        top = 0.17  # above the mold, below the raised tool
        dist = mujoco.mj_ray(m, d, np.array([x, y, top]), np.array([0, 0, -1.0]), None, 1, -1, gid)
        assert abs((top - dist) - mold_height(np.array(x - 0.5), np.array(y))) < 2e-4


def test_mujoco_sensors_leave_the_simulation_untouched(cell) -> None:
    p = np.array([0.45, 0.08, 0.32])
    cell.set_hand(None)
    cell.reset(p, DOWN)
    _hold(cell, p, DOWN, 5)
    d = cell.data
    before = {k: getattr(d, k).copy() for k in ("qpos", "qvel", "qacc", "qacc_warmstart")}
    flags = cell.model.opt.disableflags
    sensors = cell.mujoco_sensors()
    assert set(sensors) == {"s_in_force", "s_in_torque", "s_out_force", "s_out_torque"}
    assert all(v.shape == (3,) and np.isfinite(v).all() for v in sensors.values())
    assert np.abs(sensors["s_in_force"]).max() > 1.0  # the tool stack's weight, not zeros
    assert cell.model.opt.disableflags == flags
    assert flags & mujoco.mjtDisableBit.mjDSBL_SENSOR  # the cell's own steps skip them
    for k, v in before.items():
        assert np.array_equal(getattr(d, k), v), k


@pytest.mark.parametrize("damping", [0.0, -0.01, float("inf"), float("nan")])
def test_ik_damping_must_be_positive_and_finite(repo_root, damping) -> None:
    import dataclasses

    from posedyn_cli.sim.config import CellConfig

    cfg = section(load_pipeline(repo_root / "pipelines" / "layup.toml"), "cell", CellConfig)
    with pytest.raises(ValueError, match="ik_damping must be finite and > 0"):
        dataclasses.replace(cfg, ik_damping=damping)
