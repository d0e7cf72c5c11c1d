"""The realistic cell: the ideal :class:`~posedyn_cli.sim.cell.Cell` behind a UR5e's command
interface and force sensors, on a mis-calibrated mold.

What it adds (each configured by a ``[realism]`` sub-table, see
:mod:`posedyn_cli.sim.realism_config`):

* **Commands** go through the UR command model of :mod:`posedyn_cli.sim.servo`: each
  commanded tool pose arrives ``compute_delay + latency_periods · servo_period`` after it
  was sent and is held as the ``servoJ`` (joint targets from the cell's IK) or
  ``servoL`` (the pose itself) target; every servo period the look-ahead tracker moves the
  reference the joint servos follow. No rate limit of the cell's own is applied (the
  tracker stops at the joint speed limit).
* **Readings** of S_in and S_out pass through :class:`~posedyn_cli.sim.ft_sensor.FtSensor`
  models (noise, offset with random-walk drift, low-pass, saturation); :meth:`reset`
  zeroes both (``zeroFtSensor``, unloaded) so that drift accumulates only within a run.
* **Calibration**: the cell is built on the *real* surface (see
  :func:`~posedyn_cli.sim.calibration.true_field`; the caller passes it) and its tip sits
  ``tcp_error`` away from the nominal tip, which is what the robot reports and commands.

The controllers still see only :class:`~posedyn_cli.interfaces.robot.Robot`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from posedyn_cli.geometry.quaternion import quat_exp, quat_mul, rotvec_between
from posedyn_cli.interfaces.robot import RobotState
from posedyn_cli.sim.calibration import CalibrationDraw
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.ft_sensor import FtSensor
from posedyn_cli.sim.mold_field import MoldField
from posedyn_cli.sim.realism_config import RealismConfig
from posedyn_cli.sim.servo import CommandQueue, LookaheadTracker
from posedyn_cli.sim.ur5e import JOINT_SPEED


class RealisticCell(Cell):
    """A :class:`Cell` with the UR command model, sensor models and calibration error.

    Parameters
    ----------
    config : CellConfig
        The ``[cell]`` table (its Gaussian noise is added before the sensor models; a
        realistic pipeline sets it to 0).
    mold : MoldField
        The *real* surface (the nominal one moved and deformed by the calibration draw).
    realism : RealismConfig
        The ``[realism]`` tables.
    seed : int
        Seed of the sensors' streams (and of the ideal cell's noise).
    calibration : CalibrationDraw or None
        The TCP error is taken from it (the mold errors are in ``mold`` already).
    """

    def __init__(
        self,
        config: CellConfig,
        mold: MoldField,
        realism: RealismConfig,
        seed: int = 0,
        calibration: CalibrationDraw | None = None,
    ) -> None:
        super().__init__(config, mold, seed=seed)
        self.realism = realism
        self.calibration = calibration
        sv = realism.servo
        ratio = sv.servo_period / config.timestep
        self._ns = int(round(ratio))
        if abs(ratio - self._ns) > 1e-6 or self._ns < 1 or self._n % self._ns:
            raise ValueError(
                f"[realism.servo].servo_period {sv.servo_period} s must be a whole multiple "
                f"of [cell].timestep {config.timestep} s dividing the control period "
                f"{config.control_period} s"
            )
        m = self.model
        if calibration is not None and np.any(calibration.tcp_error):
            pad = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pad")
            m.body_pos[pad] += calibration.tcp_error
            mujoco.mj_forward(m, self.data)
            self._forwarded = True
        self._mode = sv.mode
        self._queue = CommandQueue(sv.compute_delay + sv.latency_periods * sv.servo_period)
        self._tracker = LookaheadTracker(
            sv.lookahead_time,
            sv.gain,
            sv.servo_period,
            speed_limit=JOINT_SPEED if sv.mode == "servoj" else None,
        )
        # the joint servos' integral action ([realism.servo] joint_integral_time; 0: none)
        self._integral = np.zeros(6)
        self._ki = sv.servo_period / sv.joint_integral_time if sv.joint_integral_time > 0 else 0.0
        self._ref_q = self._q_ref.copy()  # servoL: the Cartesian reference's orientation
        self._ref_p = np.zeros(3)
        base = np.random.SeedSequence([int(seed), 15485863])
        rng_in, rng_out = (np.random.default_rng(s) for s in base.spawn(2))
        self.sensor_in = FtSensor(realism.sensor_in, rng_in)
        self.sensor_out = FtSensor(realism.sensor_out, rng_out)

    # ------------------------------------------------------------------ Robot interface
    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Send the tool-tip pose as ``servoJ``/``servoL`` and advance one control period.

        Raises
        ------
        SimulationError
            If the pose is unreachable or the simulation leaves its valid range.
        """
        if self._mode == "ideal":
            super().command(position, quaternion)
            return
        if self._mode == "servoj":
            q_target = self._solve_ik(position, quaternion)
            self._q_ref = q_target  # warm start of the next IK
            self._queue.send(self.time, q_target)
        else:
            self._queue.send(
                self.time,
                (np.array(position, dtype=np.float64), np.array(quaternion, dtype=np.float64)),
            )
        self._advance_servo()

    # ------------------------------------------------------------------ sim-only extras
    def reset(self, position: np.ndarray, quaternion: np.ndarray, time: float = 0.0) -> None:
        """Put the arm at rest at the pose, hold it as the servo target, zero the sensors.

        The sensors are zeroed unloaded (as an operator does before moving into contact)
        and their filters start at the present load.
        """
        super().reset(position, quaternion, time)
        q = self.data.qpos[:6].copy()
        self._integral[:] = 0.0
        if self._mode == "servol":
            p0 = np.array(position, dtype=np.float64)
            q0 = np.array(quaternion, dtype=np.float64)
            self._ref_p, self._ref_q = p0.copy(), q0.copy()
            self._tracker.reset(np.zeros(6))
            self._queue.reset((p0, q0))
        else:
            self._tracker.reset(q)
            self._queue.reset(q)
        t = self.time
        self.sensor_in.zero(t)
        self.sensor_out.zero(t)
        w_in, w_out = self.true_wrenches()
        self.sensor_in.settle(t, w_in)
        self.sensor_out.settle(t, w_out)
        self._state = self._measure()

    # ------------------------------------------------------------------ internals
    def _servo_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """One servo period of the tracker: the joint reference and its velocity."""
        tr = self._tracker
        target = self._queue.at(self.time)
        if self._mode == "servoj":
            assert tr.r is not None
            v = tr.step(target - tr.r)
            tr.r = tr.r + v * tr.period
            return tr.r, v
        assert isinstance(target, tuple)  # servoL queues (position, quaternion) targets
        p_t, q_t = target
        err = np.empty(6)
        err[:3] = p_t - self._ref_p
        err[3:] = rotvec_between(q_t, self._ref_q)
        v = tr.step(err)
        self._ref_p = self._ref_p + v[:3] * tr.period
        self._ref_q = quat_mul(quat_exp(0.5 * v[3:] * tr.period), self._ref_q)
        q_prev = self._q_ref
        q = self._solve_ik(self._ref_p, self._ref_q)
        self._q_ref = q
        return q, (q - q_prev) / tr.period

    def _advance_servo(self) -> None:
        m, d = self.model, self.data
        for k in range(self._n):
            if k % self._ns == 0:
                ref, vel = self._servo_reference()
                if self._ki:
                    self._integral += self._ki * (ref - d.qpos[:6])
                    d.ctrl[:] = ref + self._lead * vel + self._integral
                else:
                    d.ctrl[:] = ref + self._lead * vel
            mujoco.mj_step(m, d)
        self._end_period()

    def _state_from(self, reading: np.ndarray) -> RobotState:
        """The state with the sensors' readings passed through their models (every reading
        of the cell, at the end of a period and after a reset, comes through here)."""
        st = super()._state_from(reading)
        return RobotState(
            t=st.t,
            position=st.position,
            quaternion=st.quaternion,
            wrench_inner=self.sensor_in.read(st.t, st.wrench_inner),
            wrench_outer=self.sensor_out.read(st.t, st.wrench_outer),
        )
