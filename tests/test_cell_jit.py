"""The cell's compiled kernels against MuJoCo's own kinematics, contact forces and checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from posedyn_cli.config import load_pipeline
from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul
from posedyn_cli.sim import cell_jit
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.cell_jit import SerialChain, site_kinematics, state_code
from posedyn_cli.sim.ik import DlsIk
from posedyn_cli.sim.operator import ConstantWrench
from posedyn_cli.sim.setup import cell_from_pipeline

DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # tool z along -z_B


@pytest.fixture(scope="module")
def cell(repo_root) -> Cell:
    c = cell_from_pipeline(load_pipeline(repo_root / "pipelines" / "layup.toml"), seed=0)
    c.set_noise(0.0, 0.0)
    return c


def _mujoco_site(model: mujoco.MjModel, site: int, q: np.ndarray):
    d = mujoco.MjData(model)
    d.qpos[: len(q)] = q
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, d, jp, jr, site)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, d.site_xmat[site])
    return d.site_xpos[site].copy(), quat, np.vstack([jp, jr])[:, : len(q)]


def _kernel_site(chain: SerialChain, q: np.ndarray):
    jac, pos, quat = np.empty((6, len(q))), np.empty(3), np.empty(4)
    site_kinematics(q, chain.packed, chain.site, jac, pos, quat)
    return pos, quat, jac


@pytest.mark.parametrize("site", ["tip", "s_in", "grip", "flange"])
def test_site_kinematics_match_mujoco(cell, site) -> None:
    m = cell.model
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    chain = SerialChain.from_model(m, sid, 6)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        p_ref, q_ref, j_ref = _mujoco_site(m, sid, q)
        p, quat, jac = _kernel_site(chain, q)
        assert np.abs(p - p_ref).max() < 1e-12
        assert min(np.abs(quat - q_ref).max(), np.abs(quat + q_ref).max()) < 1e-12
        assert abs(np.linalg.norm(quat) - 1.0) < 1e-14
        assert np.abs(jac - j_ref).max() < 1e-12


def test_off_centre_hinges_and_reference_angles_match_mujoco() -> None:
    xml = """<mujoco><worldbody>
      <body pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2">
        <joint type="hinge" axis="0 1 1" pos="0.05 -0.02 0.1" ref="0.4"/>
        <geom size="0.1"/>
        <body pos="0.3 0 0" euler="0.3 0.2 0.1">
          <joint type="hinge" axis="1 0.5 0" pos="0 0.1 0"/><geom size="0.1"/>
          <body pos="0 0 0.2"><geom size="0.05"/><site name="s" pos="0.01 0.02 0.05"
            euler="0.5 0 0.2"/></body>
        </body>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    chain = SerialChain.from_model(m, 0, 2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = m.qpos0[:2] + rng.uniform(-2, 2, 2)
        p_ref, q_ref, j_ref = _mujoco_site(m, 0, q)
        p, quat, jac = _kernel_site(chain, q)
        assert np.abs(p - p_ref).max() < 1e-12
        assert min(np.abs(quat - q_ref).max(), np.abs(quat + q_ref).max()) < 1e-12
        assert np.abs(jac - j_ref).max() < 1e-12


def test_chain_with_other_joints_is_refused(cell) -> None:
    m = cell.model
    xml = """<mujoco><worldbody><body><joint type="slide"/><geom size="0.1"/>
      <site name="s"/></body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match="other than one hinge"):
        SerialChain.from_model(mujoco.MjModel.from_xml_string(xml), 0, 1)
    with pytest.raises(ValueError, match="other than one hinge of the first 5"):
        SerialChain.from_model(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip"), 5)


def _numpy_dls(model, site, q0, position, quaternion, lam, iters):
    """The DLS iteration written with MuJoCo's kinematics and numpy (a reference)."""
    q = q0.copy()
    lo, hi = model.jnt_range[:6, 0], model.jnt_range[:6, 1]
    for _ in range(iters):
        p, quat, jac = _mujoco_site(model, site, q)
        dq = np.zeros(4)
        neg = np.zeros(4)
        mujoco.mju_negQuat(neg, quat)
        mujoco.mju_mulQuat(dq, quaternion, neg)
        rot = np.zeros(3)
        mujoco.mju_quat2Vel(rot, dq, 1.0)
        e = np.concatenate([position - p, rot])
        q = np.clip(q + jac.T @ np.linalg.solve(jac @ jac.T + lam**2 * np.eye(6), e), lo, hi)
    return q


def test_dls_iterations_match_a_numpy_reference(cell) -> None:
    m = cell.model
    ik = DlsIk(m, "tip", 0.01)
    rng = np.random.default_rng(7)
    q0 = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    for _ in range(10):
        target_q = quat_mul(quat_from_rotvec(rng.uniform(-0.3, 0.3, 3)), DOWN)
        target_p = np.array([0.45, 0.0, 0.3]) + rng.uniform(-0.05, 0.05, 3)
        for iters in (1, 3):
            res = ik.solve(q0, target_p, target_q, max_iter=iters, tol_position=0, tol_rotation=0)
            ref = _numpy_dls(m, ik.site, q0, target_p, target_q, 0.01, iters)
            assert np.abs(res.q - ref).max() < 1e-9


def test_dls_reaches_poses_and_reports_its_errors(cell) -> None:
    m = cell.model
    ik = DlsIk(m, "tip", 0.01)
    rng = np.random.default_rng(11)
    q_start = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    for _ in range(10):
        q_true = q_start + rng.uniform(-0.3, 0.3, 6)
        p, quat, _ = _mujoco_site(m, ik.site, q_true)
        res = ik.solve(q_start, p, -quat, max_iter=200, tol_position=1e-9, tol_rotation=1e-8)
        assert res.position_error < 1e-9 and res.rotation_error < 1e-8
        p_got, q_got, _ = _mujoco_site(m, ik.site, res.q)
        assert np.abs(p_got - p).max() < 1e-9
        assert min(np.abs(q_got - quat).max(), np.abs(q_got + quat).max()) < 1e-8
    # an unreachable pose: the errors it reports are the ones left
    far = np.array([3.0, 0.0, 0.3])
    res = ik.solve(q_start, far, DOWN, max_iter=20)
    p_got, _, _ = _mujoco_site(m, ik.site, res.q)
    assert res.position_error == pytest.approx(np.linalg.norm(far - p_got), rel=1e-12)
    assert res.position_error > 1.0
    assert np.all(res.q >= m.jnt_range[:6, 0]) and np.all(res.q <= m.jnt_range[:6, 1])


def _numpy_readings(cell: Cell) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S_in, S_out and the total contact force from mj_contactForce, in numpy."""
    m, d = cell.model, cell.data
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    forces, points = [], []
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if tip not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(m, d, i, f6)
        f = c.frame.reshape(3, 3).T @ f6[:3]
        forces.append(-f if c.geom1 == tip else f)
        points.append(c.pos.copy())
    forces_a = np.array(forces).reshape(-1, 3)
    points_a = np.array(points).reshape(-1, 3)
    total = forces_a.sum(axis=0)
    out = []
    for name, with_hand in (("s_in", True), ("s_out", False)):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        r, o = d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid]
        f, tau = total.copy(), np.cross(points_a - o, forces_a).sum(axis=0)
        if with_hand and cell._hand is not None:
            w = cell.hand_wrench
            handle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "handle")
            f = f + w[:3]
            tau = tau + w[3:] + np.cross(d.xipos[handle] - o, w[:3])
        out.append(np.concatenate([r.T @ f, r.T @ tau]))
    return out[0], out[1], total


@pytest.mark.parametrize("hand", [None, (8.0, -5.0, 20.0, 0.3, -0.2, 0.1)])
def test_contact_wrenches_match_mj_contact_force(cell, hand) -> None:
    p = np.array([0.45, 0.02, 0.0])
    q = quat_mul(quat_from_rotvec(np.array([0.15, -0.1, 0.0])), DOWN)
    p[2] = float(np.asarray(cell.mold.height(p[None, :2])).ravel()[0]) + 0.03
    cell.set_hand(None)
    cell.reset(p, q)
    for _ in range(36):  # press about 6 mm into the mold
        p[2] -= 0.001
        cell.command(p, q)
    if hand is not None:
        cell.set_hand(ConstantWrench(np.array(hand)))
        for _ in range(3):
            cell.command(p, q)
    assert cell.data.ncon > 0
    w_in, w_out = cell.true_wrenches()
    ref_in, ref_out, ref_total = _numpy_readings(cell)
    assert np.linalg.norm(ref_total) > 1.0
    np.testing.assert_allclose(w_in, ref_in, rtol=0, atol=1e-9)
    np.testing.assert_allclose(w_out, ref_out, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cell.contact_force(), ref_total, rtol=0, atol=1e-9)
    st = cell.read()  # noise-free here: the reading is the true wrench
    np.testing.assert_allclose(st.wrench_inner, ref_in, rtol=0, atol=1e-9)
    cell.set_hand(None)


def test_state_code_names_the_first_violation() -> None:
    lo, hi = -np.ones(6), np.ones(6)
    warn_idx = np.array([1, 2], dtype=np.int64)
    counts = np.zeros(8, dtype=np.int32)
    ok = np.zeros(7)
    assert state_code(ok, ok, counts, warn_idx, lo, hi, -0.5) == cell_jit.STATE_OK
    bad = ok.copy()
    bad[3] = np.nan
    assert state_code(bad, ok, counts, warn_idx, lo, hi, -0.5) == cell_jit.STATE_NON_FINITE
    assert state_code(ok, bad, counts, warn_idx, lo, hi, -0.5) == cell_jit.STATE_NON_FINITE
    warned = counts.copy()
    warned[2] = 1
    assert state_code(ok, ok, warned, warn_idx, lo, hi, -0.5) == cell_jit.STATE_WARNING
    warned = counts.copy()
    warned[0] = 1  # not an instability warning
    assert state_code(ok, ok, warned, warn_idx, lo, hi, -0.5) == cell_jit.STATE_OK
    for j in range(6):
        for sign in (-1.0, 1.0):
            q = ok.copy()
            q[j] = 1.01 * sign
            assert state_code(q, ok, counts, warn_idx, lo, hi, -0.5) == (
                cell_jit.STATE_JOINT_LIMIT + j
            )
    edge = ok.copy()
    edge[0] = 1.0  # on the bound is inside
    assert state_code(edge, ok, counts, warn_idx, lo, hi, -0.5) == cell_jit.STATE_OK
    pad = ok.copy()
    pad[6] = -0.5
    assert state_code(pad, ok, counts, warn_idx, lo, hi, -0.5) == cell_jit.STATE_PAD_BOTTOMED


def test_warm_up_runs() -> None:
    assert cell_jit.warm_up() >= 0.0


@pytest.mark.parametrize("n", [1, 10])
def test_servo_setpoints_are_the_numpy_ramp_bit_for_bit(n) -> None:
    rng = np.random.default_rng(5)
    lead = rng.uniform(0.01, 0.05, 6)
    period, max_step = 0.002 * n, 0.002 * n * np.pi
    for _ in range(20):
        q_ref = rng.uniform(-3, 3, 6)
        q_target = q_ref + rng.normal(0.0, 2 * max_step, 6)  # some increments clipped
        q1, ctrl = np.empty(6), np.empty((n, 6))
        cell_jit.servo_setpoints(q_ref, q_target, max_step, lead, period, q1, ctrl)
        want = q_ref + np.minimum(np.maximum(q_target - q_ref, -max_step), max_step)
        assert np.array_equal(q1, want)
        dq = want - q_ref
        ff = lead * (dq / period)
        for k in range(n):
            assert np.array_equal(ctrl[k], q_ref + dq * ((k + 1) / n) + ff)
        assert np.all(np.abs(q1 - q_ref) <= max_step * (1 + 1e-12))


def test_period_readings_add_the_noise_only_to_a_noisy_cell() -> None:
    rng = np.random.default_rng(9)
    lo, hi = -np.ones(6), np.ones(6)
    ints = np.zeros(0, dtype=np.int32)
    warn = np.zeros(8, dtype=np.int32)
    hand = np.array([0.0, 1.0, 2.0, 0.1, -0.2, 0.3])
    noise, sigma = rng.normal(size=12), np.full(12, 0.5)
    for noisy in (False, True):
        wrenches, reading = np.empty(15), np.empty(12)
        code, count = cell_jit.period_readings(
            np.zeros(0), ints, ints, ints, np.zeros((0, 9)), np.zeros((0, 3)), 0, np.zeros(3),
            np.eye(3).ravel(), np.zeros(3), np.eye(3).ravel(), hand, np.zeros(3), True,
            np.zeros(7), np.zeros(7), warn, np.zeros(1, dtype=np.int64), lo, hi, -0.5, noisy,
            noise, sigma, wrenches, reading,
        )  # fmt: skip
        assert (code, count) == (cell_jit.STATE_OK, 0)
        want = wrenches[:12] + noise * sigma if noisy else wrenches[:12]
        assert np.array_equal(reading.view(np.int64), want.view(np.int64))  # bit for bit
        assert np.array_equal(wrenches[:6], hand)  # S_in: the hand alone, at its origin
