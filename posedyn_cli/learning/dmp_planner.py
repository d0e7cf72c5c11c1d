"""The DMP baseline behind the common planner step interface (time-driven).

The canonical phase ``z = exp(−α_z t/τ)`` runs on the planner's own clock (``τ`` = the
demo's duration), so the phase keeps advancing while the robot is held still — the failure
the paper shows under interaction.

Coupling to the robot (the paper drives the DMP "as the motion generator" with the same
motion controller as the DS, eq. 15, commanded pose = measured pose + velocity · dt).
Here the DMP's *pose* state is the measured pose: each step starts the transformation
system at the measured pose, with the DMP's own velocity state and the phase of the
current time, integrates one period and returns the resulting displacement as the desired
velocity. So after an interaction the spring-damper and the forcing term of the current
phase act from wherever the robot was released, and once the phase has decayed only the
spring towards the goal is left (the behaviour of the paper's Figs. 16–17). The velocity
state is not reset from the measured motion, so a velocity the controller adds (the
admittance-C correction, the operator's admittance A) is not integrated into the DMP; the
displacement it causes is seen through the pose, as for the DS. While the robot is held,
the velocity state relaxes (time constant ``τ/α_y``) to the DMP's velocity at the held
pose and current phase. With a robot that follows the command exactly, the rollout is the
DMP's open-loop rollout.

Speed caps: ``DmpPlanner(max_linear_speed=…, max_angular_speed=…)`` scales the step's
velocities down to the caps (direction kept) as the DS planner does (``[reproduce]
planner_max_linear_speed`` etc., on when ``planner_speed_caps``); the pose one period ahead
is then the measured pose plus the capped velocity · dt. Infinite (the default) is no cap.

Integration: the position part (and the whole ``joint7`` vector) uses the corrected RK4
step of :mod:`posedyn_cli.learning.dmp_step`; the quaternion part of the ``cartesian``
variant is movement_primitives' own Euler integration on 1 ms sub-steps.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from movement_primitives.dmp import CartesianDMP

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import (
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    rotvec_between,
)
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.learning.dmp_step import rk4_step

if TYPE_CHECKING:
    from posedyn_cli.learning.dmp_model import DmpFit

#: ``done`` needs the measured position this close to the DMP's goal, m.
GOAL_TOLERANCE = 0.003


class DmpPlanner:
    """A fitted DMP behind the common planner step interface (time-driven).

    See the module docstring for how the DMP is coupled to the measured pose.

    Attributes
    ----------
    name : str
        ``"dmp-joint7"`` or ``"dmp-cartesian"``.
    fit : DmpFit
        The model.
    goal_tolerance : float
        ``done`` needs the measured position this close to the goal, m.
    max_linear_speed, max_angular_speed : float
        Caps on the step's velocities, m/s and rad/s (``inf``: none; see the module
        docstring).
    """

    def __init__(
        self,
        fit: DmpFit,
        goal_tolerance: float = GOAL_TOLERANCE,
        max_linear_speed: float = math.inf,
        max_angular_speed: float = math.inf,
    ) -> None:
        if not (max_linear_speed > 0.0 and max_angular_speed > 0.0):
            raise ValueError("speed caps must be > 0 (inf: no cap)")
        self.fit = fit
        self.name = f"dmp-{fit.variant}"
        self.goal_tolerance = float(goal_tolerance)
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        self._dmp = fit.build()
        self._goal_position = fit.goal_y[:3].copy()
        self._index = np.arange(len(fit.demo_t), dtype=np.float64)
        self._no_tracking_error = np.zeros(7)
        self._reset_state(fit.start_y[:3], fit.start_y[3:])

    @property
    def time(self) -> float:
        """The DMP clock, s since the last reset."""
        return float(self._dmp.t)

    @property
    def phase(self) -> float:
        """The canonical phase ``z`` at the current time (1 at the start, 0.01 at ``τ``)."""
        dmp = self._dmp
        ft = dmp.forcing_term_pos if isinstance(dmp, CartesianDMP) else dmp.forcing_term
        return float(ft.phase(dmp.t))

    def _align(self, quaternion: np.ndarray) -> np.ndarray:
        """Unit quaternion on the hemisphere of the DMP's current orientation."""
        q = np.array(quaternion, dtype=np.float64)
        q /= math.sqrt(float(q @ q))
        return -q if float(q @ self._dmp.current_y[3:]) < 0.0 else q

    def _reset_state(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        dmp = self._dmp
        q = quat_normalize(np.asarray(quaternion, dtype=np.float64))
        if float(np.dot(q, self.fit.start_y[3:])) < 0.0:
            q = -q
        start = np.concatenate([np.asarray(position, dtype=np.float64), q])
        dmp.configure(start_y=start)
        dmp.reset()
        dmp.initialized = True

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Restart the phase at ``t = 0`` with the given pose as the DMP start (velocity 0)."""
        self._reset_state(position, quaternion)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """Advance the DMP by ``dt`` from the measured pose.

        Parameters
        ----------
        position : ndarray, shape (3,)
            Measured tool-tip position in {B}, m.
        quaternion : ndarray, shape (4,)
            Measured orientation in {B}, unit ``(w, x, y, z)``.
        dt : float
            Period, s (> 0); may differ from the demo's sampling period.

        Returns
        -------
        PlannerStep
            Desired velocities (m/s; rad/s in {B}) = the DMP's displacement over the
            period divided by ``dt``; the pose one period ahead; ``demo_index``: the demo
            sample index of the DMP time after the step; ``done`` once ``t ≥ τ`` and the
            measured position is within ``goal_tolerance`` of the goal.
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        dmp = self._dmp
        p_meas = np.asarray(position, dtype=np.float64)
        q_meas = self._align(quaternion)
        y_meas = np.concatenate([p_meas, q_meas])
        dmp.dt_ = float(dt)
        if self.fit.variant == "joint7":
            dmp.last_t = dmp.t
            dmp.t += dmp.dt_
            dmp.current_y[:] = y_meas
            rk4_step(
                dmp.last_t,
                dmp.t,
                dmp.current_y,
                dmp.current_yd,
                dmp.goal_y,
                dmp.goal_yd,
                dmp.goal_ydd,
                dmp.start_y,
                dmp.start_yd,
                dmp.start_ydd,
                dmp.execution_time_,
                0.0,
                dmp.alpha_y,
                dmp.beta_y,
                dmp.forcing_term,
                coupling_term=None,
                int_dt=dmp.int_dt,
                p_gain=0.0,
                tracking_error=self._no_tracking_error,
                smooth_scaling=dmp.smooth_scaling,
            )
            qn = dmp.current_y[3:]
            qn /= math.sqrt(float(qn @ qn))
        else:
            dmp.step(y_meas, dmp.current_yd.copy(), step_function=rk4_step)
        p_next = dmp.current_y[:3].copy()
        q_next = dmp.current_y[3:].copy()
        v = (p_next - p_meas) / dt
        w = rotvec_between(q_next, q_meas) / dt
        nv, nw = math.sqrt(float(v @ v)), math.sqrt(float(w @ w))
        if nv > self.max_linear_speed:
            v *= self.max_linear_speed / nv
            p_next = p_meas + v * dt
        if nw > self.max_angular_speed:
            w *= self.max_angular_speed / nw
            q_next = quat_mul(quat_from_rotvec(w * dt), q_meas)
        t = float(dmp.t)
        index = float(np.interp(t, self.fit.demo_t, self._index))
        d = p_meas - self._goal_position
        done = t >= self.fit.execution_time and math.sqrt(float(d @ d)) < self.goal_tolerance
        return PlannerStep(
            linear_velocity=v,
            angular_velocity=w,
            position=p_next,
            quaternion=q_next,
            demo_index=index,
            done=bool(done),
        )

    @property
    def has_force(self) -> bool:
        """Whether a smoothed demo force is available for :meth:`desired_force`."""
        return self.fit.force is not None

    def desired_force(self, demo_index: float) -> float:
        """Smoothed demo normal force (N) at the demo sample nearest ``demo_index``.

        Raises
        ------
        DataError
            If the demo had no wrench columns.
        """
        if self.fit.force is None:
            raise DataError("the DMP model holds no demo force (the demo had no wrench columns)")
        return self.fit.force.at_index(demo_index)

    def rollout(
        self, position: np.ndarray, quaternion: np.ndarray, times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Kinematic rollout (the robot follows every command exactly) from a pose.

        Parameters
        ----------
        position, quaternion : ndarray
            Start pose in {B}.
        times : ndarray, shape (M,)
            Increasing times from 0, s; the steps are their differences.

        Returns
        -------
        positions : ndarray, shape (M, 3)
        quaternions : ndarray, shape (M, 4)
            Poses at ``times`` (the first is the start pose, on the demo's hemisphere).
        """
        times = np.asarray(times, dtype=np.float64)
        self.reset(position, quaternion)
        pos = np.empty((len(times), 3))
        quat = np.empty((len(times), 4))
        pos[0] = self._dmp.current_y[:3]
        quat[0] = self._dmp.current_y[3:]
        for k in range(1, len(times)):
            s = self.step(pos[k - 1], quat[k - 1], float(times[k] - times[k - 1]))
            pos[k] = s.position
            quat[k] = s.quaternion
        return pos, quat
