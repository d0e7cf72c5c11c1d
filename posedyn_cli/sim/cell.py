"""The simulated UR5e cell: implements :class:`posedyn_cli.control.robot.Robot`.

One :meth:`Cell.command` takes the commanded tool-tip pose in {B}, turns it into joint
targets by damped-least-squares IK (warm-started from the previous targets, rate-limited
to the joint speed limit), and advances the physics by one control period. Inside the
period the joint target is ramped linearly and tracked by a PD servo with velocity
feed-forward, gravity compensated, torque-limited (like a position-controlled UR's servoj).

Readings follow the wrench sign convention of :mod:`posedyn_cli.control.robot`: S_in and
S_out report the external wrench on the parts below them, in their own frame about their
origin, with the weight of those parts removed, plus seeded Gaussian noise. MuJoCo's
``force``/``torque`` sensors give the wrench the parent exerts on the child body; in
static balance that is ``−(external + gravity)``, so the cell reports
``−reading − gravity-wrench`` (computed from the model's masses: a real cell would use an
identified payload).

A run that leaves the valid range — non-finite state, a tip contact force above
``max_contact_force``, a joint at its limit, an unreachable pose, a MuJoCo instability
warning — raises :class:`~posedyn_cli.errors.SimulationError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from posedyn_cli.control.robot import RobotState, ToolGeometry
from posedyn_cli.errors import SimulationError
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.ik import DlsIk
from posedyn_cli.sim.mold_field import MoldField
from posedyn_cli.sim.ur5e import JOINT_NAMES, JOINT_SPEED, build_model

#: A configuration with the tool pointing down over +x of the base: the IK seed.
SEED_JOINTS = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
#: Bodies reported by :meth:`Cell.link_poses`, base first.
LINK_BODIES = ("base", "link1", "link2", "link3", "link4", "link5", "link6", "handle", "tool")


class HandModel(Protocol):
    """Something that grips the handle: the wrench it applies at each physics step."""

    def wrench(
        self, t: float, position: np.ndarray, quaternion: np.ndarray,
        linear_velocity: np.ndarray, angular_velocity: np.ndarray,
    ) -> np.ndarray:
        """Force and torque ``[f, τ]`` in {B} at the grip point C0 (N, N·m).

        Parameters are the grip point's pose in {B} and its velocity (m/s, rad/s, {B}).
        """
        ...


@dataclass(frozen=True)
class LinkPoses:
    """Poses of the arm's bodies in {B}: names, positions (n, 3) m, quaternions (n, 4)."""

    names: tuple[str, ...]
    positions: np.ndarray
    quaternions: np.ndarray


class Cell:
    """A UR5e with the two-sensor tool stack over the mold, in MuJoCo.

    Parameters
    ----------
    config : CellConfig
        The ``[cell]`` table.
    mold : MoldField
        The mold heights in {B} (see :func:`posedyn_cli.sim.mold_field.sample_mold`).
    seed : int
        Seed of the sensor noise.

    Attributes
    ----------
    tool : ToolGeometry
        The tool stack offsets along the flange z axis.
    control_period : float
        Duration of one :meth:`command`, s.
    """

    def __init__(self, config: CellConfig, mold: MoldField, seed: int = 0) -> None:
        self.config = config
        self.mold = mold
        self.tool: ToolGeometry = config.tool
        self.control_period: float = config.control_period
        self.model = build_model(config, mold)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._ik = DlsIk(m, "tip", config.ik_damping)
        sid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
        bid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
        self._tip = sid("tip")
        self._grip = sid("grip")
        self._s_in = sid("s_in")
        self._s_out = sid("s_out")
        self._handle = bid("handle")
        self._toolbody = bid("tool")
        self._links = np.array([bid(n) for n in LINK_BODIES])
        self._tip_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self._mold_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "mold")
        adr = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i): m.sensor_adr[i]
               for i in range(m.nsensor)}
        self._adr_in = (adr["s_in_force"], adr["s_in_torque"])
        self._adr_out = (adr["s_out_force"], adr["s_out_torque"])
        self._kp = np.asarray(config.kp)
        self._kv = np.asarray(config.kv)
        self._lead = self._kv / self._kp  # s: velocity feed-forward through the set-point
        self._q_lo = m.jnt_range[:, 0] + 1e-3
        self._q_hi = m.jnt_range[:, 1] - 1e-3
        self._n = config.substeps
        self._hand: HandModel | None = None
        self._hand_wrench = np.zeros(6)
        self._velbuf = np.zeros(6)
        self._quatbuf = np.zeros(4)
        self.set_noise(config.noise_force, config.noise_torque, seed)
        self._q_ref = SEED_JOINTS.copy()
        self._state: RobotState | None = None
        self.data.qpos[:] = SEED_JOINTS
        mujoco.mj_forward(m, self.data)

    # ------------------------------------------------------------------ Robot interface
    def read(self) -> RobotState:
        """The state at the end of the last control period (see :class:`RobotState`)."""
        if self._state is None:
            self._state = self._measure()
        return self._state

    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Command the tool-tip pose in {B} and advance the physics by one control period.

        Raises
        ------
        SimulationError
            If the pose is unreachable or the simulation leaves its valid range.
        """
        q_target = self._solve_ik(position, quaternion)
        step = self.control_period * JOINT_SPEED
        q1 = self._q_ref + np.clip(q_target - self._q_ref, -step, step)
        self._advance(q1)

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    # ------------------------------------------------------------------ sim-only extras
    def reset(self, position: np.ndarray, quaternion: np.ndarray, time: float = 0.0) -> None:
        """Put the arm at rest with the tool tip at the given pose in {B} (by IK).

        Also clears the hand's wrench history (the hand stays attached).

        Raises
        ------
        SimulationError
            If the pose is unreachable from the standard seed configuration.
        """
        res = self._ik.solve(SEED_JOINTS, position, quaternion, max_iter=200,
                             tol_position=1e-9, tol_rotation=1e-8)
        if res.position_error > 1e-6 or res.rotation_error > 1e-5:
            raise SimulationError(
                f"reset pose {np.round(position, 4).tolist()} is out of the arm's reach "
                f"(IK error {res.position_error * 1e3:.2f} mm, "
                f"{np.degrees(res.rotation_error):.2f} deg)"
            )
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = res.q
        d.ctrl[:] = res.q
        d.time = time
        self._q_ref = res.q.copy()
        self._hand_wrench[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self._state = self._measure()

    def set_hand(self, hand: HandModel | None) -> None:
        """Attach (or with ``None`` detach) the operator's hand on the handle."""
        self._hand = hand
        if hand is None:
            self._hand_wrench[:] = 0.0
            self.data.xfrc_applied[self._handle] = 0.0

    def set_noise(self, force: float, torque: float, seed: int | None = None) -> None:
        """Set the sensor noise (standard deviations, N and N·m); reseed if ``seed``."""
        self._sigma = np.array([force] * 3 + [torque] * 3, dtype=np.float64)
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def set_friction(self, mu: float) -> None:
        """Set the sliding friction coefficient between tip and mold."""
        self.model.geom_friction[self._mold_geom, 0] = mu
        self.model.geom_friction[self._tip_geom, 0] = mu

    @property
    def hand_wrench(self) -> np.ndarray:
        """The wrench the hand applied in the last physics step, {B} at C0 (N, N·m)."""
        return self._hand_wrench.copy()

    def joint_positions(self) -> np.ndarray:
        """Measured joint angles, rad, shoulder pan to wrist 3."""
        return self.data.qpos.copy()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the six joints."""
        return JOINT_NAMES

    def link_poses(self) -> LinkPoses:
        """Poses in {B} of the base, the six links, the handle and the tool (for Rerun)."""
        d = self.data
        return LinkPoses(LINK_BODIES, d.xpos[self._links].copy(), d.xquat[self._links].copy())

    def flange_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Flange {J} position (m) and orientation in {B}."""
        pos = self.read().position - self.read_rotation()[:, 2] * self.tool.tip
        return pos, self.read().quaternion.copy()

    def read_rotation(self) -> np.ndarray:
        """Rotation matrix of the tool in {B} (columns: tool x, y, z axes)."""
        return self.data.site_xmat[self._tip].reshape(3, 3).copy()

    def contact_force(self) -> np.ndarray:
        """Noise-free total force of the mold on the tool tip in {B}, N."""
        d = self.data
        total = np.zeros(3)
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} != {self._tip_geom, self._mold_geom}:
                continue
            mujoco.mj_contactForce(self.model, d, i, f6)
            frame = c.frame.reshape(3, 3)  # rows: contact normal and tangents, {B}
            f = frame.T @ f6[:3]  # force on geom2 by geom1... sign fixed below
            total += f if c.geom2 == self._tip_geom else -f
        return total

    def true_wrenches(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free gravity-compensated S_in and S_out readings (sensor frames)."""
        return self._compensated(self._s_in, self._handle, self._adr_in), \
            self._compensated(self._s_out, self._toolbody, self._adr_out)

    # ------------------------------------------------------------------ internals
    def _solve_ik(self, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
        res = self._ik.solve(self._q_ref, position, quaternion)
        if res.position_error > 1e-4 or res.rotation_error > 1e-3:
            res = self._ik.solve(res.q, position, quaternion, max_iter=50)
            if res.position_error > 1e-3 or res.rotation_error > 1e-2:
                raise SimulationError(
                    f"t={self.time:.3f} s: commanded tool pose "
                    f"{np.round(np.asarray(position), 4).tolist()} m is unreachable "
                    f"(IK error {res.position_error * 1e3:.1f} mm, "
                    f"{np.degrees(res.rotation_error):.2f} deg)"
                )
        return res.q

    def _advance(self, q1: np.ndarray) -> None:
        m, d = self.model, self.data
        q0 = self._q_ref
        dq = q1 - q0
        qd_ref = dq / self.control_period
        n = self._n
        ff = self._lead * qd_ref
        hand = self._hand
        for k in range(n):
            d.ctrl[:] = q0 + dq * ((k + 1) / n) + ff
            if hand is None:
                mujoco.mj_step(m, d)
                continue
            mujoco.mj_step1(m, d)
            self._apply_hand(hand)
            mujoco.mj_step2(m, d)
        self._q_ref = q1.copy()
        mujoco.mj_forward(m, d)
        self._check()
        self._state = self._measure()

    def _apply_hand(self, hand: HandModel) -> None:
        d = self.data
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._grip,
                                 self._velbuf, 0)
        mujoco.mju_mat2Quat(self._quatbuf, d.site_xmat[self._grip])
        w = np.asarray(hand.wrench(d.time, d.site_xpos[self._grip].copy(), self._quatbuf.copy(),
                                   self._velbuf[3:].copy(), self._velbuf[:3].copy()),
                       dtype=np.float64)
        self._hand_wrench[:] = w
        d.xfrc_applied[self._handle] = w

    def _compensated(self, site: int, body: int, adr: tuple[int, int]) -> np.ndarray:
        m, d = self.model, self.data
        r = d.site_xmat[site].reshape(3, 3)
        g = m.opt.gravity * m.body_subtreemass[body]  # weight of the parts below, {B}
        lever = d.subtree_com[body] - d.site_xpos[site]
        f = -d.sensordata[adr[0]:adr[0] + 3] - r.T @ g
        tau = -d.sensordata[adr[1]:adr[1] + 3] - r.T @ np.cross(lever, g)
        return np.concatenate([f, tau])

    def _measure(self) -> RobotState:
        d = self.data
        w_in, w_out = self.true_wrenches()
        if self._sigma.any():
            w_in = w_in + self._rng.normal(0.0, 1.0, 6) * self._sigma
            w_out = w_out + self._rng.normal(0.0, 1.0, 6) * self._sigma
        mujoco.mju_mat2Quat(self._quatbuf, d.site_xmat[self._tip])
        q = self._quatbuf.copy()
        return RobotState(
            t=float(d.time), position=d.site_xpos[self._tip].copy(),
            quaternion=q if q[0] >= 0 else -q, wrench_inner=w_in, wrench_outer=w_out,
        )

    def _check(self) -> None:
        d = self.data
        t = float(d.time)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationError(f"t={t:.3f} s: the simulation diverged (non-finite joint state)")
        for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                  mujoco.mjtWarning.mjWARN_BADQVEL):
            if d.warning[w].number > 0:
                raise SimulationError(f"t={t:.3f} s: the simulation became unstable ({w.name})")
        if np.any(d.qpos < self._q_lo) or np.any(d.qpos > self._q_hi):
            j = int(np.argmax((d.qpos < self._q_lo) | (d.qpos > self._q_hi)))
            raise SimulationError(
                f"t={t:.3f} s: joint {JOINT_NAMES[j]} reached its limit "
                f"({np.degrees(d.qpos[j]):.1f} deg)"
            )
        if d.ncon:
            f = float(np.linalg.norm(self.contact_force()))
            if f > self.config.max_contact_force:
                raise SimulationError(
                    f"t={t:.3f} s: runaway contact force {f:.0f} N at the tool tip "
                    f"(limit [cell].max_contact_force = {self.config.max_contact_force:g} N)"
                )
