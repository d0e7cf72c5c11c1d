"""The simulated UR5e cell: implements :class:`posedyn_cli.interfaces.robot.Robot`.

One :meth:`Cell.command` takes the commanded tool-tip pose in {B}, turns it into joint
targets by damped-least-squares IK (warm-started from the previous targets, rate-limited
to the joint speed limit), and advances the physics by one control period. Inside the
period the joint target is ramped linearly and tracked by a PD servo with velocity
feed-forward, gravity compensated, torque-limited (like a position-controlled UR's servoj).

The tool's rounded tip sits on a compliant pad (a spring-damper slide joint along the
tool axis below S_out, like the rubber of a layup tool): the reported tool tip {E} is the
rigid tool's nominal tip, the pad deflects under the contact force. A stiff tip on a
stiff position servo would make the paper's admittance gains (m = 1 kg at 50 Hz) unstable
in contact (the loop needs ``k dt² / m`` well below 4).

Readings follow the wrench sign convention of :mod:`posedyn_cli.interfaces.robot`: S_in and
S_out report the external wrench on the parts below them (S_in: the hand's ``xfrc_applied``
on the handle plus the mold's contact forces on the tip; S_out: the contact forces), in
their own frame about their origin, i.e. an ideally gravity-compensated sensor, plus seeded
Gaussian noise. They are computed from the contact forces and the applied wrench, not from
MuJoCo's ``force``/``torque`` sensors: with the implicit servo damping those read the
explicit joint accelerations, which swing by hundreds of rad/s² and made an admittance
loop unstable. Left out, therefore: the inertial forces of the 0.7 kg tool stack (below
0.5 N at demonstration accelerations). The MuJoCo sensors stay in the model
(``s_in_force`` …) for inspection, but the cell's own steps do not compute them (they
would double the cost of a ``mj_forward``): :meth:`Cell.mujoco_sensors` evaluates them on
the present state.

The operator's hand (:meth:`Cell.set_hand`) is a wrench on the handle body
(``xfrc_applied`` at C0), evaluated at the end of each control period and held through the
next: the position-servoed arm feels it only through the controllers, which read it once
per period.

A run that leaves the valid range — non-finite state, a tip contact force above
``max_contact_force``, a joint at its limit, an unreachable pose, a MuJoCo instability
warning — raises :class:`~posedyn_cli.errors.SimulationError`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from posedyn_cli.errors import SimulationError
from posedyn_cli.interfaces.robot import RobotState, ToolGeometry
from posedyn_cli.sim.cell_jit import (
    STATE_JOINT_LIMIT,
    STATE_NON_FINITE,
    STATE_OK,
    STATE_WARNING,
    period_readings,
    servo_setpoints,
)
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.ik import DlsIk
from posedyn_cli.sim.mold_field import MoldField
from posedyn_cli.sim.ur5e import JOINT_NAMES, JOINT_SPEED, build_model

#: A configuration with the tool pointing down over +x of the base: the IK seed.
SEED_JOINTS = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
#: Bodies reported by :meth:`Cell.link_poses`, base first.
LINK_BODIES = ("base", "link1", "link2", "link3", "link4", "link5", "link6", "handle", "tool")


#: MuJoCo warnings that mean the simulation became unstable (see :meth:`Cell._check`).
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


class HandModel(Protocol):
    """Something that grips the handle: the wrench it applies, evaluated once per control
    period on the state the controllers are about to read and held through the next."""

    def wrench(
        self,
        t: float,
        position: np.ndarray,
        quaternion: np.ndarray,
        linear_velocity: np.ndarray,
        angular_velocity: np.ndarray,
    ) -> np.ndarray:
        """Force and torque ``[f, τ]`` in {B} at the grip point C0 (N, N·m).

        Parameters are the grip point's pose in {B} and its velocity (m/s, rad/s, {B}).
        """
        ...


@dataclass(frozen=True)
class _DataViews:
    """Views into an ``MjData``'s fixed-size arrays that the cell reads every period.

    ``MjData`` allocates these once, so the views stay valid for its lifetime; fetching
    them once saves an attribute lookup and a new array object per use (the contact and
    constraint arrays change length with the contacts and are fetched each period).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    warnings: np.ndarray
    tip_xpos: np.ndarray
    tip_xmat: np.ndarray
    in_xpos: np.ndarray
    in_xmat: np.ndarray
    out_xpos: np.ndarray
    out_xmat: np.ndarray
    handle_xipos: np.ndarray

    @classmethod
    def of(cls, d: mujoco.MjData, tip: int, s_in: int, s_out: int, handle: int) -> _DataViews:
        """The views of ``d`` for the given site and body ids."""
        return cls(
            qpos=d.qpos,
            qvel=d.qvel,
            warnings=d.warning.number,
            tip_xpos=d.site_xpos[tip],
            tip_xmat=d.site_xmat[tip],
            in_xpos=d.site_xpos[s_in],
            in_xmat=d.site_xmat[s_in],
            out_xpos=d.site_xpos[s_out],
            out_xmat=d.site_xmat[s_out],
            handle_xipos=d.xipos[handle],
        )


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
    model, data : mujoco.MjModel, mujoco.MjData
        The simulation, for inspection. Change it only through the methods above: a
        :meth:`command` starts from the kinematics and contacts of the last
        ``mj_forward`` the cell made.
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
        # MuJoCo's sensors are outputs only (nothing in the dynamics reads them), and no
        # reading uses them: skipping them leaves every step bit-for-bit the same
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        self._kp = np.asarray(config.kp)
        self._kv = np.asarray(config.kv)
        self._lead = self._kv / self._kp  # s: velocity feed-forward through the set-point
        self._q_lo = m.jnt_range[:6, 0] + 1e-3
        self._q_hi = m.jnt_range[:6, 1] - 1e-3
        self._pad_lo = float(m.jnt_range[6, 0])
        self._pad_floor = self._pad_lo + 1e-4  # the pad "bottomed out" below this
        self._warnings = np.array([int(w) for w in _INSTABILITY_WARNINGS], dtype=np.int64)
        self._wr = np.zeros(15)  # noise-free readings, see _sense
        self._reading = np.zeros(12)  # the sensors' readings of the period, noise included
        self._no_noise = np.zeros(12)
        self._n = config.substeps
        self._ctrl = np.zeros((self._n, 6))  # the period's ramp of set-points, see _advance
        self._max_step = self.control_period * JOINT_SPEED  # rad per period
        self._hand: HandModel | None = None
        self._hand_wrench = np.zeros(6)
        self._velbuf = np.zeros(6)
        self._quatbuf = np.zeros(4)
        self.set_noise(config.noise_force, config.noise_torque, seed)
        self._q_ref = SEED_JOINTS.copy()
        self._state: RobotState | None = None
        # mj_step2 may reuse the position/velocity stages of the last mj_forward (see
        # _advance); it integrates with Euler or implicit, never RK4
        self._split_step = m.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
        self._views = _DataViews.of(self.data, self._tip, self._s_in, self._s_out, self._handle)
        self.data.qpos[:6] = SEED_JOINTS
        mujoco.mj_forward(m, self.data)
        self._forwarded = True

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
        # the rate limit (joint increments clipped to the joint speed) and the ramp
        q1 = np.empty(6)
        servo_setpoints(
            self._q_ref, q_target, self._max_step, self._lead, self.control_period, q1,
            self._ctrl,
        )  # fmt: skip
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
        res = self._ik.solve(
            SEED_JOINTS, position, quaternion, max_iter=200, tol_position=1e-9, tol_rotation=1e-8
        )
        if res.position_error > 1e-6 or res.rotation_error > 1e-5:
            raise SimulationError(
                f"reset pose {np.round(position, 4).tolist()} is out of the arm's reach "
                f"(IK error {res.position_error * 1e3:.2f} mm, "
                f"{np.degrees(res.rotation_error):.2f} deg)"
            )
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:6] = res.q
        d.ctrl[:] = res.q
        d.time = time
        self._q_ref = res.q.copy()
        self._hand_wrench[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self._forwarded = True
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
        self._sigma12 = np.concatenate([self._sigma, self._sigma])  # S_in, then S_out
        self._noisy = bool(self._sigma.any())
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def set_friction(self, mu: float) -> None:
        """Set the sliding friction coefficient between tip and mold."""
        self.model.geom_friction[self._mold_geom, 0] = mu
        self.model.geom_friction[self._tip_geom, 0] = mu
        self._forwarded = False  # the contacts of the last mj_forward have the old friction

    def mujoco_sensors(self) -> dict[str, np.ndarray]:
        """MuJoCo's own sensor values (``s_in_force`` …) on the present state, by name.

        Evaluated on a copy of the state with the sensors enabled, so the simulation's
        data (and the solver's warm start) stay untouched.
        """
        m = self.model
        scratch = copy.copy(self.data)
        flags = m.opt.disableflags
        m.opt.disableflags = flags & ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            mujoco.mj_forward(m, scratch)
        finally:
            m.opt.disableflags = flags
        out = {}
        for i in range(m.nsensor):
            adr, dim = int(m.sensor_adr[i]), int(m.sensor_dim[i])
            out[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i)] = scratch.sensordata[
                adr : adr + dim
            ].copy()
        return out

    @property
    def hand_wrench(self) -> np.ndarray:
        """The wrench the hand applied in the last physics step, {B} at C0 (N, N·m)."""
        return self._hand_wrench.copy()

    def joint_positions(self) -> np.ndarray:
        """Measured joint angles, rad, shoulder pan to wrist 3."""
        return self.data.qpos[:6].copy()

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
        """Noise-free total force of the mold on the tip in {B}, N."""
        self._sense(noisy=False)
        return self._wr[12:15].copy()

    def true_wrenches(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free S_in and S_out readings (sensor frames, see the module docstring)."""
        self._sense(noisy=False)
        return self._wr[0:6].copy(), self._wr[6:12].copy()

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
        """The physics steps of one period towards ``q1`` along the ramp in ``_ctrl``."""
        m, d = self.model, self.data
        for k in range(self._n):
            d.ctrl[:] = self._ctrl[k]
            if k == 0 and self._forwarded and self._split_step:
                # The state has not moved since the mj_forward that produced the last
                # readings, so its position and velocity stages (kinematics, collisions,
                # passive and bias forces) are current: mj_step2 does the rest of mj_step
                # (actuation with the new ctrl, the new hand wrench, constraint solve,
                # integration). The state checks of mj_step1 still run first (a reset on a
                # bad state leaves a warning that _check turns into a SimulationError).
                mujoco.mj_checkPos(m, d)
                mujoco.mj_checkVel(m, d)
                mujoco.mj_step2(m, d)
            else:
                mujoco.mj_step(m, d)
        self._q_ref = q1
        self._end_period()

    def _end_period(self) -> None:
        """After the physics steps of a period: forward, the hand, the checks, the reading."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        self._forwarded = True
        if self._hand is not None:
            # The hand's wrench is evaluated once per control period, on the state the
            # controllers are about to read, and held on the handle through the next period.
            # The arm is position-servoed, so the wrench moves it only through the
            # controllers; its direct effect on the joints is micrometres.
            self._apply_hand(self._hand)
        code, count = self._sense(self._noisy)
        if code != STATE_OK:
            self._raise_state_error(code)
        if count > 0:
            self._check_contact_force()
        self._state = self._state_from(self._reading)

    def _apply_hand(self, hand: HandModel) -> None:
        d = self.data
        mujoco.mj_objectVelocity(
            self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._grip, self._velbuf, 0
        )
        mujoco.mju_mat2Quat(self._quatbuf, d.site_xmat[self._grip])
        w = np.asarray(
            hand.wrench(
                d.time,
                d.site_xpos[self._grip].copy(),
                self._quatbuf.copy(),
                self._velbuf[3:].copy(),
                self._velbuf[:3].copy(),
            ),
            dtype=np.float64,
        )
        self._hand_wrench[:] = w
        d.xfrc_applied[self._handle] = w

    def _sense(self, noisy: bool) -> tuple[int, int]:
        """The sensors on the present state: fills ``_wr`` and ``_reading``; returns the
        :func:`~posedyn_cli.sim.cell_jit.state_code` and the number of tip contacts.

        ``_wr`` holds the noise-free readings: S_in's wrench (its frame, about its origin:
        the contacts and, with a hand attached, the hand's wrench at the handle's centre of
        mass), S_out's (the contacts only) and the total force of the mold on the tip in
        {B}. A contact's force is MuJoCo's constraint force in the contact frame (elliptic
        cones: ``efc_force[efc_address:][:3]``, what ``mj_contactForce`` returns).
        ``_reading`` is S_in's and S_out's readings with, when ``noisy``, one draw of the
        sensor noise (12 normal draws: the same stream as two of 6, S_in then S_out).
        """
        d, v = self.data, self._views
        con = d.contact  # (its arrays are as long as this period's contact list)
        noise = self._rng.normal(0.0, 1.0, 12) if noisy else self._no_noise
        code, count = period_readings(
            d.efc_force, con.efc_address, con.geom1, con.geom2, con.frame, con.pos,
            self._tip_geom, v.in_xpos, v.in_xmat, v.out_xpos, v.out_xmat, self._hand_wrench,
            v.handle_xipos, self._hand is not None, v.qpos, v.qvel, v.warnings,
            self._warnings, self._q_lo, self._q_hi, self._pad_floor, noisy, noise,
            self._sigma12, self._wr, self._reading,
        )  # fmt: skip
        return int(code), int(count)

    def _measure(self) -> RobotState:
        """The state the controllers read, measured now (without the state checks of the
        end of a period)."""
        self._sense(self._noisy)
        return self._state_from(self._reading)

    def _state_from(self, reading: np.ndarray) -> RobotState:
        """A :class:`RobotState` of the present pose and the sensor ``reading`` (12,).

        Every reading the cell hands out is made here (a subclass with sensor models
        overrides it: :class:`posedyn_cli.sim.real_cell.RealisticCell`).
        """
        v = self._views
        mujoco.mju_mat2Quat(self._quatbuf, v.tip_xmat)
        q = self._quatbuf.copy()
        return RobotState(
            t=float(self.data.time),
            position=v.tip_xpos.copy(),
            quaternion=q if q[0] >= 0 else -q,
            wrench_inner=reading[:6].copy(),
            wrench_outer=reading[6:].copy(),
        )

    def _check_contact_force(self) -> None:
        """Raise :class:`SimulationError` if the contact force in ``_wr`` is above the limit."""
        total = self._wr[12:15]
        f = math.sqrt(total.dot(total))  # as np.linalg.norm computes it
        if f > self.config.max_contact_force:
            raise SimulationError(
                f"t={self.time:.3f} s: runaway contact force {f:.0f} N at the tool tip "
                f"(limit [cell].max_contact_force = {self.config.max_contact_force:g} N)"
            )

    def _raise_state_error(self, code: int) -> None:
        """The :class:`SimulationError` of a :func:`state_code` other than ``STATE_OK``."""
        d = self.data
        t = float(d.time)
        if code == STATE_NON_FINITE:
            raise SimulationError(f"t={t:.3f} s: the simulation diverged (non-finite joint state)")
        if code == STATE_WARNING:
            for w in _INSTABILITY_WARNINGS:
                if d.warning[w].number > 0:
                    raise SimulationError(f"t={t:.3f} s: the simulation became unstable ({w.name})")
        if code >= STATE_JOINT_LIMIT:
            j = code - STATE_JOINT_LIMIT
            raise SimulationError(
                f"t={t:.3f} s: joint {JOINT_NAMES[j]} reached its limit "
                f"({np.degrees(d.qpos[j]):.1f} deg)"
            )
        raise SimulationError(
            f"t={t:.3f} s: the compliant tip pad bottomed out "
            f"({-d.qpos[6] * 1e3:.1f} mm; force {-d.qpos[6] * self.config.pad_stiffness:.0f} N)"
        )
