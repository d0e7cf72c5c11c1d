"""The two motion controllers of paper §2.3 (Fig. 4).

* :class:`ContactMotion` — subtasks 1 and 2 (reach contact, execute): eq. 14 adds to the
  planner's linear velocity ``v_B`` the admittance-C correction along the tool axis,
  ``Δv = R_E S_z Δv_z``; the angular velocity is the planner's ``ω_d``; eq. 15 commands
  ``ξ_c = ξ_e + ξ̇_cf · dt`` from the *measured* pose ``ξ_e``.
* :class:`InteractionMotion` — subtask 3 (a human holds the tool): eq. 18 commands
  ``ξ_c = ξ_e + dt (ξ̇_ch + ξ̇_d)``, the planner's twist plus the admittance-A twist
  driven by the operator's wrench (eq. 3 discretisation of eq. 1).

Poses are the tool tip {E} in {B}; twists are ``[v, ω]`` of the tip in {B} axes, the
angular velocity a world-frame vector, integrated as ``q_c = exp(ω dt / 2) ⊗ q_e``.
Both controllers run the same way whatever the planner (DS, DMP, offline playback).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from posedyn_cli.control.admittance import Admittance6D, AdmittanceParams
from posedyn_cli.control.force_admittance import AdmittanceC, AdmittanceCParams, MeasuredMotion
from posedyn_cli.control.kernels import (
    CMD_ANGULAR,
    CMD_CORRECTION,
    CMD_LINEAR,
    CMD_POSITION,
    CMD_QUATERNION,
    command_kernel,
)
from posedyn_cli.geometry.quaternion import tool_axis
from posedyn_cli.geometry.quaternion_jit import qexp_step
from posedyn_cli.geometry.vector import norm
from posedyn_cli.interfaces.planner import PlannerStep


@dataclass(frozen=True)
class SpeedLimits:
    """Caps on the commanded twist of the tool tip (a safety bound of both controllers).

    Attributes
    ----------
    linear : float
        Largest commanded linear speed, m/s.
    angular : float
        Largest commanded angular speed, rad/s.
    enabled : bool
        ``False``: no cap (``[reproduce] controller_speed_caps = false``, the paper's form).
    """

    linear: float = 0.25
    angular: float = 1.0
    enabled: bool = True

    def __post_init__(self) -> None:
        if not (0 < self.linear < math.inf and 0 < self.angular < math.inf):
            raise ValueError("speed limits must be finite and > 0")

    def apply(self, linear: np.ndarray, angular: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scale each part down to its cap (direction kept); unchanged when not enabled."""
        v = np.asarray(linear, float)
        w = np.asarray(angular, float)
        if not self.enabled:
            return v, w
        nv, nw = norm(v), norm(w)
        if nv > self.linear:
            v = v * (self.linear / nv)
        if nw > self.angular:
            w = w * (self.angular / nw)
        return v, w


class MotionCommand(NamedTuple):
    """One commanded pose and the twist it came from, all in {B} (a named tuple: one is
    built every control period).

    Attributes
    ----------
    position : ndarray, shape (3,)
        Commanded tool-tip position, m.
    quaternion : ndarray, shape (4,)
        Commanded orientation, unit ``(w, x, y, z)``.
    linear_velocity, angular_velocity : ndarray, shape (3,)
        The commanded twist ``ξ̇`` (m/s, rad/s) after the speed caps.
    correction : ndarray, shape (6,)
        What the admittance added to the planner twist: ``[R_E S_z Δv_z, 0]`` for
        :class:`ContactMotion`, the admittance-A twist for :class:`InteractionMotion`.
    """

    position: np.ndarray
    quaternion: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray
    correction: np.ndarray


def integrate_pose(
    position: np.ndarray,
    quaternion: np.ndarray,
    linear: np.ndarray,
    angular: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance a pose by a constant twist over ``dt`` (eq. 15 / eq. 18, first line).

    ``p + dt v`` and ``exp(ω dt / 2) ⊗ q`` normalised
    (:func:`posedyn_cli.geometry.quaternion_jit.qexp_step`, the step of the compiled
    :func:`posedyn_cli.control.kernels.command_kernel` too).

    Parameters
    ----------
    position : ndarray, shape (3,)
        Start position in {B}, m.
    quaternion : ndarray, shape (4,)
        Start orientation in {B}, unit ``(w, x, y, z)``.
    linear, angular : ndarray, shape (3,)
        Linear (m/s) and world-frame angular (rad/s) velocity.
    dt : float
        Period, s.
    """
    p = np.asarray(position, float) + dt * np.asarray(linear, float)
    q = np.empty(4)
    qexp_step(np.asarray(quaternion, float), np.asarray(angular, float), dt, q)
    return p, q


@dataclass(frozen=True)
class NormalAxis:
    """Who moves the tool along its axis z_E: the planner, admittance C, or both.

    Attributes
    ----------
    mode : {"shared", "force"}
        ``"shared"`` (eq. 14 as printed, the default): the planner's velocity is used
        whole. ``"force"``: hybrid force/position selection (Raibert and Craig 1981) —
        while executing, the planner's component along z_E is dropped and admittance C
        alone moves the tool along the axis it regulates; while reaching, the tool
        approaches the surface along z_E at ``approach_speed`` (a guarded move: the
        planner steers the tangent motion, its resume gate holds the progress while the
        tool is still far off the path) until the contact rule ends the reach; during an
        interaction the planner's part of eq. 18 may bring the tool towards the surface,
        at most at ``approach_speed``, but not away from it. See :class:`ContactMotion`
        for why.
    approach_speed : float
        The approach speed towards the surface with ``mode = "force"``, m/s. A tool that
        meets the mold at speed ``v`` through a loop delay ``τ`` overshoots the contact
        force by about ``k v τ`` (``k`` the tool's normal stiffness) before any
        controller can react; choose ``v`` so that this stays below the task's force.
    """

    mode: str = "shared"
    approach_speed: float = math.inf

    def __post_init__(self) -> None:
        if self.mode not in ("shared", "force"):
            raise ValueError("normal_axis must be 'shared' or 'force'")
        if not self.approach_speed > 0:
            raise ValueError("approach_speed must be > 0")

    def planner_velocity(
        self, linear: np.ndarray, z_axis: np.ndarray | tuple[float, float, float], subtask: str
    ) -> tuple[np.ndarray, float]:
        """The planner's linear velocity as used, and its component along z_E (m/s).

        ``subtask`` is ``"execute"``, ``"reach"`` or ``"interact"``.
        """
        v = np.asarray(linear, float)
        if self.mode == "shared":
            return v, 0.0
        z_axis = np.asarray(z_axis, float)
        vn = float(v.dot(z_axis))
        if subtask == "execute":
            keep = 0.0
        elif subtask == "reach":
            keep = self.approach_speed if math.isfinite(self.approach_speed) else max(vn, 0.0)
        else:
            keep = min(max(vn, 0.0), self.approach_speed)
        return v + (keep - vn) * z_axis, vn


@dataclass
class ContactMotion:
    """Motion controller of subtasks 1–2: planner twist + admittance C along z_E (eqs. 14–15).

    Attributes
    ----------
    admittance : AdmittanceC
        Controller C; :meth:`reset` zeroes its state (on contact and when reaching starts).
    limits : SpeedLimits
        Caps on the commanded twist.
    normal_axis : NormalAxis
        Who moves the tool along its axis z_E. ``"shared"`` (eq. 14 as printed): the
        planner's velocity plus the admittance-C correction. ``"force"``: while
        executing, the planner's component along z_E is dropped (``(I − z zᵀ) v_B``) and
        admittance C alone moves the tool along the axis it regulates. On a cell
        whose mold is where its file says, the planner's normal component is only the
        path's own (near zero, the reference z_E is the surface normal); on a mold
        registered a millimetre off, it is a position loop pulling the tool back to the
        file's surface against the force loop, and near the attractor (where the DS's
        gain grows as 1/‖x‖) it wins: the tool lifts off or presses far over ``f_d``.
        Dropping the planner's normal velocity alone leaves the planner seeing the
        offset for ever (the force loop holds the tool there): its pull back onto the
        path then leaks into the tangent plane through the map's Jacobian and the resume
        gate reads it as "off the path", and progress stalls. So while executing the
        planner is fed a *virtual* pose along z_E (:meth:`planner_position`): the measured
        position plus ``normal_offset``, which integrates the planner's own normal
        velocity. The planner's normal loop is then closed on its own output (no arm
        delay in it) and converges onto the path; its tangential loop stays closed on the
        measured pose. This is hybrid control's split, applied to the planner's input:
        in the force-controlled direction the position planner runs feed-forward.
    normal_offset : float
        The virtual pose's offset from the measured one along z_E, m (0 unless
        ``normal_axis = "force"`` and executing; reset with the admittance).
    motion : MeasuredMotion or None
        What eq. 17 as printed reads of the measured tool (``discretisation =
        "printed"``; None otherwise): fed every period by :meth:`observe`, in every
        subtask, so its differences never span a gap.
    """

    admittance: AdmittanceC = field(default_factory=AdmittanceC)
    limits: SpeedLimits = field(default_factory=SpeedLimits)
    normal_axis: NormalAxis = field(default_factory=NormalAxis)
    normal_offset: float = 0.0
    motion: MeasuredMotion | None = None

    @classmethod
    def from_params(
        cls, params: AdmittanceCParams, limits: SpeedLimits, normal_axis: NormalAxis | None = None
    ) -> ContactMotion:
        """Build from the ``[control.admittance_c]`` gains and the speed caps.

        With ``limits.enabled`` false, admittance C's ``max_speed`` is lifted as well.
        """
        printed = params.discretisation == "printed"
        return cls(
            admittance=AdmittanceC(params, capped=limits.enabled),
            limits=limits,
            normal_axis=normal_axis or NormalAxis(),
            motion=MeasuredMotion(params.derivative_cutoff) if printed else None,
        )

    def observe(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        command_position: np.ndarray,
        command_velocity: np.ndarray,
        dt: float,
    ) -> None:
        """Take this period's measured tool pose and the previous command's position and
        linear velocity (all {B}) for eq. 17 as printed; nothing for the other steps."""
        if self.motion is not None:
            self.motion.observe(
                position, np.array(tool_axis(quaternion)), command_position, command_velocity, dt
            )

    def reset(self, rate: float = 0.0) -> None:
        """Reset admittance C (accumulated correction to zero, correction speed to ``rate``)
        and the planner's virtual normal offset."""
        self.admittance.reset(rate)
        self.normal_offset = 0.0

    def planner_position(
        self, position: np.ndarray, quaternion: np.ndarray, executing: bool
    ) -> np.ndarray:
        """The position the planner is evaluated at (and the done rule reads).

        The measured position, except with ``normal_axis = "force"`` while executing:
        then moved by ``normal_offset`` along the tool axis (see the class docstring).
        """
        if self.normal_axis.mode != "force" or not executing:
            return position
        z0, z1, z2 = tool_axis(quaternion)
        p0, p1, p2 = np.asarray(position, float).tolist()
        c = self.normal_offset
        return np.array([p0 + c * z0, p1 + c * z1, p2 + c * z2])

    def command(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        step: PlannerStep,
        desired_force: float,
        contact_force: float,
        dt: float,
        executing: bool = True,
    ) -> MotionCommand:
        """One period of eqs. 14–15.

        Parameters
        ----------
        position, quaternion : ndarray
            Measured tool-tip pose ``ξ_e`` in {B}.
        step : PlannerStep
            The planner's output for this period (``v_B``, ``ω_d``).
        desired_force : float
            ``f_d`` of eq. 13 (``α F_demo,z``), N.
        contact_force : float
            Measured normal contact force ``f_e`` along +z_E (pressing > 0), N.
        dt : float
            Control period, s.
        executing : bool
            Subtask 2 (in contact) rather than 1 (reaching); used by ``normal_axis =
            "force"`` only.
        """
        if self.motion is not None:
            dvz = self.admittance.update_printed(desired_force - contact_force, dt, self.motion)
        else:
            dvz = self.admittance.update(desired_force - contact_force, dt)
        if self.normal_axis.mode == "shared":
            v_plan = step.linear_velocity
        else:
            v_plan, vn = self.normal_axis.planner_velocity(
                step.linear_velocity, tool_axis(quaternion), "execute" if executing else "reach"
            )
            if executing:
                self.normal_offset += vn * dt
        # eq. 14 (v_B + R_E S_z Δv_z), the caps and eq. 15 in one compiled call: the same
        # values as ``limits.apply`` and ``integrate_pose`` (tests/test_control_kernels.py)
        return _command(position, quaternion, v_plan, step.angular_velocity, dvz, self.limits, dt)


@dataclass
class InteractionMotion:
    """Motion controller of subtask 3: planner twist + admittance-A twist (eq. 18).

    Attributes
    ----------
    admittance : Admittance6D
        Controller A driven by the operator's wrench in {B} about the tool tip (paper
        M = diag(0.8, 0.8, 0.8, 0.1, 0.1, 0.1), B = 0.4).
    limits : SpeedLimits
        Caps on the commanded twist.
    normal_axis : NormalAxis
        With ``mode = "force"`` the planner's part of the twist may move the tool towards
        the surface at most at ``approach_speed`` and not away from it (the operator's
        admittance-A part is not limited): a tool let go above the mold is brought down
        by the planner while the release dwell runs.
    deadband : (float, float)
        Dead band on the operator's force and torque magnitudes (N, N·m) before admittance
        A: a wrench of magnitude ``|f|`` drives it with ``max(|f| − d, 0)`` in its own
        direction (0, 0: none, the paper's). Admittance A's damping (0.4 N·s/m) turns any
        steady force into a speed of f/B; on a sensor whose precision is 3.5 N (the UR5e's
        built-in one) the reading of a released handle is a few N of noise, which moved
        the tool at ~0.1 m/s into the mold. A hand-guiding dead band of the sensor's
        precision is what cobot hand-guiding uses; the operator's 10-50 N pulls pass.
    """

    admittance: Admittance6D = field(default_factory=Admittance6D)
    limits: SpeedLimits = field(default_factory=SpeedLimits)
    normal_axis: NormalAxis = field(default_factory=NormalAxis)
    deadband: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def from_params(
        cls,
        params: AdmittanceParams,
        limits: SpeedLimits,
        normal_axis: NormalAxis | None = None,
        deadband: tuple[float, float] = (0.0, 0.0),
    ) -> InteractionMotion:
        """Build from the ``[control.interaction]`` mass and damping and the speed caps."""
        return cls(
            admittance=Admittance6D(params),
            limits=limits,
            normal_axis=normal_axis or NormalAxis(),
            deadband=(float(deadband[0]), float(deadband[1])),
        )

    def reset(self) -> None:
        """Zero the admittance-A twist (when an interaction starts)."""
        self.admittance.reset()

    def command(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        step: PlannerStep,
        operator_wrench: np.ndarray,
        dt: float,
    ) -> MotionCommand:
        """One period of eq. 18.

        Parameters
        ----------
        position, quaternion : ndarray
            Measured tool-tip pose ``ξ_e`` in {B}.
        step : PlannerStep
            The planner's output for this period (``ξ̇_d = {v_B, ω_d}``).
        operator_wrench : ndarray, shape (6,)
            The operator's wrench in {B} about the tool tip (``S_in − S_out``, eqs. 2/7).
        dt : float
            Control period, s.
        """
        wrench = np.asarray(operator_wrench, float)
        if self.deadband[0] > 0 or self.deadband[1] > 0:
            wrench = np.concatenate(
                [_shrink(wrench[:3], self.deadband[0]), _shrink(wrench[3:], self.deadband[1])]
            )
        twist = self.admittance.update(wrench, dt)
        v_plan = np.asarray(step.linear_velocity, float)
        if self.normal_axis.mode != "shared":
            v_plan, _ = self.normal_axis.planner_velocity(v_plan, tool_axis(quaternion), "interact")
        cmd = _command(
            position,
            quaternion,
            v_plan + twist[:3],
            np.asarray(step.angular_velocity, float) + twist[3:],
            None,
            self.limits,
            dt,
        )
        return cmd._replace(correction=twist)


def _command(
    position: np.ndarray,
    quaternion: np.ndarray,
    linear: np.ndarray,
    angular: np.ndarray,
    correction_rate: float | None,
    limits: SpeedLimits,
    dt: float,
) -> MotionCommand:
    """The capped, integrated command of a twist (:func:`command_kernel`).

    ``correction_rate`` (m/s along the tool axis of ``quaternion``) is added to ``linear``
    first, as admittance C's eq. 14; None adds nothing (a zero correction twist).
    """
    max_linear, max_angular = (limits.linear, limits.angular) if limits.enabled else _NO_CAPS
    out = command_kernel(
        np.ascontiguousarray(position, dtype=float),
        np.ascontiguousarray(quaternion, dtype=float),
        np.ascontiguousarray(linear, dtype=float),
        np.ascontiguousarray(angular, dtype=float),
        0.0 if correction_rate is None else float(correction_rate),
        correction_rate is not None,
        max_linear,
        max_angular,
        float(dt),
    )
    return MotionCommand(
        out[CMD_POSITION],
        out[CMD_QUATERNION],
        out[CMD_LINEAR],
        out[CMD_ANGULAR],
        out[CMD_CORRECTION],
    )


#: Caps of a :class:`SpeedLimits` that is not enabled.
_NO_CAPS = (math.inf, math.inf)


def _shrink(v: np.ndarray, band: float) -> np.ndarray:
    """``v`` shortened by ``band`` (zero inside it), direction kept."""
    n = norm(v)
    return v * (max(n - band, 0.0) / n) if n > band else np.zeros(3)
