"""The offline baseline: the demonstration itself played back against time.

The paper's "offline motion planning" experiment (§3.2, Fig. 10) takes the demo trajectory
as the reference. :class:`OfflinePlanner` offers it through the common planner step
interface (:mod:`posedyn_cli.interfaces.planner`):

- its clock starts at the demo's first sample on :meth:`OfflinePlanner.reset` and advances
  by ``dt`` on every :meth:`OfflinePlanner.step`, whatever the measured pose does;
- the step's pose is the demo pose at the new time (positions interpolated linearly,
  orientations by slerp between the neighbouring samples);
- the step's velocity is the demo's own velocity over that period, the finite difference
  of those interpolated poses (``(p(t+dt) − p(t))/dt`` and the rotation vector of
  ``q(t+dt) ⊗ q(t)*`` over ``dt``, world frame {B}).

Three modes (``[reproduce] offline_playback``):

``"reference"`` (the paper's form: the demo "as a reference trajectory", §3.2)
    The demo is a time-indexed reference with position feedback: the step's velocity is
    the demo's own velocity plus ``feedback_gain`` × the error from the measured pose to the
    reference pose of the current time — the position error in the plane normal to the
    measured tool axis (the tool axis is force-controlled by admittance C, which a position
    feedback along it would fight) and the whole orientation error. After a release the
    tool is pulled back to where the reference is *now*, not to where it was let go.
``"feed-forward"``
    The demo's velocity alone, no feedback from the measured pose: a robot pushed off the
    path is not pulled back (the variant this project used first).
``"printed"`` (the paper's offline experiment as printed: no eq. 15, no feedback gain)
    The demo is the reference trajectory of a classic admittance loop: the control loop
    commands the demo pose of the current time plus what admittance C (and, while a human
    holds the tool, admittance A) accumulated, never the measured pose plus an increment
    (:class:`posedyn_cli.interfaces.planner.ReferencePlanner`). The step's velocity is the
    demo's own, as in ``"feed-forward"``; the loop adds it to its previous command.

After the demo's duration the reference stays at the last sample with zero velocity. Any
correction along the tool axis belongs to the controller. Speed caps (``inf``: none) scale
the step's velocities down, direction kept, as for the DS and the DMP.
"""

from __future__ import annotations

import math

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import (
    Quat,
    make_continuous,
    quat_from_rotvec_one,
    quat_mul_one,
    quat_normalize,
    quat_normalize_one,
    quat_slerp_one,
    rotvec_between,
    tool_axis,
)
from posedyn_cli.geometry.vector import norm
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.force_profile import ForceProfile, demo_force_profile

#: Distance to the last demo position under which a finished rollout counts as done, m.
GOAL_TOLERANCE = 0.003
#: The playback modes (see the module docstring).
MODES = ("reference", "feed-forward", "printed")
#: Default gain of the reference mode's feedback, 1/s (a 0.2 s time constant).
DEFAULT_FEEDBACK_GAIN = 5.0


def interpolate_pose(
    t_samples: np.ndarray, positions: np.ndarray, quaternions: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Pose of a sampled trajectory at time ``t`` (clamped to its time span).

    Parameters
    ----------
    t_samples : ndarray, shape (N,)
        Strictly increasing sample times, s.
    positions : ndarray, shape (N, 3)
        Positions, m.
    quaternions : ndarray, shape (N, 4)
        Hemisphere-continuous unit quaternions ``(w, x, y, z)``.
    t : float
        Query time, s, on the same clock as ``t_samples``.

    Returns
    -------
    position : ndarray, shape (3,)
        Linearly interpolated position.
    quaternion : ndarray, shape (4,)
        Slerp between the neighbouring samples.
    index : float
        Fractional sample index of ``t``, in ``[0, N-1]``.
    """
    n = len(t_samples)
    if t <= t_samples[0]:
        return positions[0].copy(), quaternions[0].copy(), 0.0
    if t >= t_samples[-1]:
        return positions[-1].copy(), quaternions[-1].copy(), float(n - 1)
    i = int(np.searchsorted(t_samples, t, side="right")) - 1
    i = min(max(i, 0), n - 2)
    s = (t - t_samples[i]) / (t_samples[i + 1] - t_samples[i])
    p = positions[i] + s * (positions[i + 1] - positions[i])
    # quat_normalize(quat_slerp(...)) for one pair, in plain floats (the same rounding)
    q = quat_slerp_one(_quat(quaternions[i]), _quat(quaternions[i + 1]), float(s))
    return p, np.array(quat_normalize_one(q)), float(i + s)


def _quat(q: np.ndarray) -> Quat:
    """One quaternion as a 4-tuple of floats."""
    w, x, y, z = np.asarray(q, dtype=np.float64).tolist()
    return (w, x, y, z)


class OfflinePlanner:
    """The demonstration played back against time (no feedback), as a Planner.

    Attributes
    ----------
    name : str
        ``"offline"``.
    t : ndarray, shape (N,)
        Demo sample times relative to the first sample, s.
    positions : ndarray, shape (N, 3)
        Demo tool-tip positions in {B}, m.
    quaternions : ndarray, shape (N, 4)
        Demo orientations in {B}, unit, hemisphere-continuous.
    force : ForceProfile or None
        Smoothed demo normal force (``None`` if the demo had no wrench).
    goal_tolerance : float
        ``done`` needs the measured position this close to the last demo sample, m.
    mode : {"feed-forward", "reference", "printed"}
        See the module docstring.
    feedback_gain : float
        Gain of the reference mode's pose feedback, 1/s.
    max_linear_speed, max_angular_speed : float
        Caps on the step's velocities, m/s and rad/s (``inf``: none).
    """

    name = "offline"

    def __init__(
        self,
        t: np.ndarray,
        positions: np.ndarray,
        quaternions: np.ndarray,
        force: ForceProfile | None = None,
        goal_tolerance: float = GOAL_TOLERANCE,
        mode: str = "feed-forward",
        feedback_gain: float = DEFAULT_FEEDBACK_GAIN,
        max_linear_speed: float = math.inf,
        max_angular_speed: float = math.inf,
    ) -> None:
        if mode not in MODES:
            raise ValueError(
                f"offline playback mode must be one of {', '.join(MODES)}, got {mode!r}"
            )
        if not (0.0 <= feedback_gain < math.inf):
            raise ValueError(f"feedback_gain must be finite and >= 0, got {feedback_gain}")
        if not (max_linear_speed > 0.0 and max_angular_speed > 0.0):
            raise ValueError("speed caps must be > 0 (inf: no cap)")
        self.mode = mode
        self.feedback_gain = float(feedback_gain)
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        t = np.asarray(t, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2:
            raise DataError(f"offline playback needs at least 2 demo samples, got {t.size}")
        if np.any(np.diff(t) <= 0):
            raise DataError("offline playback needs strictly increasing demo times")
        self.t = t - t[0]
        self.positions = np.asarray(positions, dtype=np.float64).reshape(len(t), 3)
        self.quaternions = make_continuous(
            quat_normalize(np.asarray(quaternions, dtype=np.float64).reshape(len(t), 4))
        )
        if force is not None and len(force.values) != len(t):
            raise DataError(f"force profile has {len(force.values)} samples, the demo has {len(t)}")
        self.force = force
        self.goal_tolerance = float(goal_tolerance)
        self._time = 0.0
        self._at_time = self.reference(0.0)  # the reference at ``_time``, reused by step

    @classmethod
    def from_demo(
        cls, demo: Trajectory, goal_tolerance: float = GOAL_TOLERANCE, **options: float | str
    ) -> OfflinePlanner:
        """Build the playback of a demonstration (with its smoothed force, if it has a wrench).

        ``options``: ``mode``, ``feedback_gain``, ``max_linear_speed``, ``max_angular_speed``.
        """
        return cls(
            demo.t,
            demo.positions,
            demo.quaternions,
            force=demo_force_profile(demo),
            goal_tolerance=goal_tolerance,
            **options,  # type: ignore[arg-type]
        )

    @property
    def time(self) -> float:
        """Playback clock, s since the last reset."""
        return self._time

    @property
    def duration(self) -> float:
        """Duration of the demo, s."""
        return float(self.t[-1])

    def reference(self, time: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Demo pose and fractional sample index at playback time ``time`` (s)."""
        return interpolate_pose(self.t, self.positions, self.quaternions, time)

    @property
    def commands_reference(self) -> bool:
        """Whether the loop commands the demo as a reference (the ``"printed"`` mode)."""
        return self.mode == "printed"

    def reference_start(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo's first pose (position m, unit quaternion), where the reference starts."""
        return self.positions[0].copy(), self.quaternions[0].copy()

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Restart the playback clock at the demo's first sample.

        The given pose is not used: offline playback always replays the demo from its
        own start.
        """
        self._time = 0.0
        self._at_time = self.reference(0.0)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """Advance the clock by ``dt`` and return the demo's motion over that period.

        Parameters
        ----------
        position, quaternion : ndarray
            Measured tool-tip pose in {B}; used only for ``done``.
        dt : float
            Period, s (> 0); may differ from the demo's sampling period.

        Returns
        -------
        PlannerStep
            Velocity: the demo's own linear (m/s) and angular (rad/s, {B}) velocity
            between the old and the new time (plus, in the reference mode, the feedback
            towards the reference pose of the old time), capped; pose: the demo pose at the
            new time (feed-forward) or the measured pose advanced by the velocity (reference);
            ``demo_index``: the fractional sample index of the new time; ``done`` once
            the demo time is over and the measured position is within
            ``goal_tolerance`` of the last demo sample.
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        p0, q0, _ = self._at_time
        self._time += dt
        self._at_time = p1, q1, index = self.reference(self._time)
        v = (p1 - p0) / dt
        w = rotvec_between(q1, q0) / dt
        p_meas = np.asarray(position, dtype=np.float64)
        if self.mode == "reference":
            q_meas = quat_normalize_one(_quat(quaternion))
            qm = np.array(q_meas)
            z = np.array(tool_axis(qm))
            e = p0 - p_meas
            e -= float(e.dot(z)) * z
            v = v + self.feedback_gain * e
            w = w + self.feedback_gain * rotvec_between(q0, qm)
        nv, nw = norm(v), norm(w)
        if nv > self.max_linear_speed:
            v = v * (self.max_linear_speed / nv)
        if nw > self.max_angular_speed:
            w = w * (self.max_angular_speed / nw)
        if self.mode == "reference":
            p1 = p_meas + v * dt
            wx, wy, wz = (w * dt).tolist()
            q1 = np.array(quat_mul_one(quat_from_rotvec_one(wx, wy, wz), q_meas))
        offset = p_meas - self.positions[-1]
        distance = norm(offset)
        done = self._time >= self.duration and distance < self.goal_tolerance
        return PlannerStep(
            linear_velocity=v,
            angular_velocity=w,
            position=p1,
            quaternion=q1,
            demo_index=index,
            done=bool(done),
        )

    @property
    def has_force(self) -> bool:
        """Whether a smoothed demo force is available for :meth:`desired_force`."""
        return self.force is not None

    def desired_force(self, demo_index: float) -> float:
        """Smoothed demo normal force (N) at the sample nearest ``demo_index``.

        Raises
        ------
        DataError
            If the demo had no wrench columns.
        """
        if self.force is None:
            raise DataError("the demo has no wrench columns, so there is no desired force")
        return self.force.at_index(demo_index)
