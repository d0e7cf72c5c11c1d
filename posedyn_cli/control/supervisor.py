"""The subtask state machine of paper §3.2 and the safety stops.

States (:class:`~posedyn_cli.interfaces.subtask.Subtask`; the names are their labels):
``reach`` (subtask 1, free space → contact, α = 0.18), ``execute`` (subtask 2, in
contact, α = 1), ``interact`` (subtask 3, a human holds the tool), and the terminal states
``done`` (the end reached), ``incomplete`` (a time-driven planner finished its rollout but
the tool did not reach the end, or the run reached its time limit) and ``aborted`` (a
safety stop). Whether the *task* was done is decided from these and the metrics by
:func:`posedyn_cli.outcome.decide_outcome`.

Rules (thresholds from the ``[supervisor]`` table; paper values in brackets):

* reach/execute → interact when the operator force along the tool y axis exceeds
  ``enter_force_y`` [8 N] (or, if set, along x above ``enter_force_x``);
* interact → reach when ``|f_x| < release_force_x`` [4 N] and ``|f_y| < release_force_y``
  [2 N] have held continuously for ``release_dwell`` s (not in the paper; 0 releases at the
  first period below the thresholds), after which contact is sought again with α = 0.18.
  The dwell is cut short when the tool, having left contact during the interaction,
  touches again (``|f_z| ≥ contact_force``) while the operator force is below the
  thresholds: admittance A reads only the operator's wrench, so a tool let go onto the
  mold would otherwise press on it unregulated for the dwell;
* reach → execute when the contact force ``|f_z| ≥ contact_force`` [3 N];
* reach/execute → done when the tool tip is within ``done_distance`` [3 mm] of the end;
  while in contact (``|f_z| ≥ contact_force``) the distance is measured in the tool's
  tangent plane, as :meth:`Supervisor.end_distance` says why.

Which wrench the rules read: the interaction rules read the *operator's* wrench
``S_in − S_out`` (both moved to the tool tip, eqs. 2/7) by default, so the contact and
friction forces — which S_in also sees — do not trigger an interaction; with
``interaction_wrench = "inner"`` they read S_in alone as on a platform with one sensor.
``interaction_frame`` picks the axes: ``"E"`` (tool axes, default: y is the direction of
motion, like the sensor's own axes) or ``"B"``. The contact rule reads the normal contact
force from S_out (``F_e,z``, eq. 7).

Why a release dwell: under admittance A with the paper's damping (B = 0.4 N·s/m) the arm
is almost free, so a hand that still holds the handle needs almost no force once the arm
has caught up with it — holding the tool against the planner's velocity ``v`` (eq. 18
adds it to the admittance velocity) takes only ``B·v`` ≈ 0.4 · 0.04 = 0.02 N, well inside
the release thresholds and the sensor noise. Right after the interaction starts, the
admittance also overshoots the hand for a period or two and the force dips through zero.
Without a dwell each such dip is a "release": the reach controller drives the tool back
into the hand, the force passes ``enter_force_y`` again and the run logs dozens of
interactions per real one. A dwell filters the dips; it cannot tell a long, still hold
from a let-go (the force sensor sees the same near-zero wrench), so a hold longer than the
dwell ends as a release and, if the hand then resists the reach motion, a new interaction.
While the dwell runs (``release_pending``) the control loop stops admittance A from
coasting on the hand's last velocity (M/B = 2 s with the paper's values): a tool let go
mid-air would otherwise keep flying for the whole dwell and land on the mold unregulated.
Measured in the cell (ds, interaction, 10 repeats): supervisor interactions per run 4–6 →
2 (one per grab), the tool lands within 11 mm of the second let-go point in every repeat.

Safety stops (each aborts the run with a message): a contact-force magnitude over
``max_contact_force`` [the 50 N sensor range], no progress along the demo for
``stall_time`` outside an interaction. No completion within ``max_duration`` ends the run
as incomplete ("time limit: …"), not as a safety stop. A joint or
speed limit is reported by the robot (``SimulationError``) and handled by the caller via
:meth:`Supervisor.abort`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from posedyn_cli.geometry.vector import norm
from posedyn_cli.interfaces.events import Event
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import UR_SENSOR_FORCE

# the states under short names
REACH = Subtask.REACH
EXECUTE = Subtask.EXECUTE
INTERACT = Subtask.INTERACTION
DONE = Subtask.DONE
INCOMPLETE = Subtask.INCOMPLETE
ABORTED = Subtask.ABORTED

TERMINAL = (DONE, INCOMPLETE, ABORTED)


#: The largest force range of the sensors the cells model for S_out (the realistic cell's
#: external ATI Mini45-class sensor), N; the ideal cell's S_out reads the UR5e's 50 N.
OUTER_SENSOR_FORCE = 145.0

_THRESHOLD = Range(
    0, UR_SENSOR_FORCE, "N", "a switching force within the UR5e sensor's 50 N range", min_open=True
)
_ALPHA = Range(0, 2, "1", "a share of the demo's force (paper 0.18 and 1)", min_open=True)
_CONTACT_STOP = Range(
    0,
    OUTER_SENSOR_FORCE,
    "N",
    "at most the range of S_out, which reads it: 145 N (ATI Mini45 class), UR5e 50 N",
    min_open=True,
)


@dataclass(frozen=True)
class SupervisorParams:
    """The ``[supervisor]`` table: switching thresholds, frames and safety stops.

    Attributes
    ----------
    enter_force_y : float
        Operator force along y above which an interaction starts, N (paper 8).
    enter_force_x : float or None
        Optional threshold along x as well, N (the paper used y only).
    release_force_x, release_force_y : float
        The interaction ends when ``|f_x|`` and ``|f_y|`` are both below these, N (4, 2).
    release_dwell : float
        How long the release condition must hold without a break before the interaction
        ends, s (not in the paper; 0 = at once). See the module docstring.
    contact_force : float
        Normal contact force that counts as contact, N (3).
    done_distance : float
        Distance of the tool tip to the end point that counts as done, m (0.003); in
        contact, in the tool's tangent plane (:meth:`Supervisor.end_distance`).
    reach_force_floor : float
        Lowest desired force while reaching contact, N (not in the paper; 0 turns it off).
        The reach force ``α·F_demo`` (α = 0.18) must exceed ``contact_force`` for the
        reach to end by the contact rule; with the paper's demo forces it did, with a demo
        that presses 5–18 N it is 0.9–3.2 N and the tool slides along the mold in "reach",
        touching at 1–2.7 N, never counted as in contact. Default 1.5 × 3 N.
    reach_alpha, execute_alpha : float
        α of eq. 13 while reaching and while executing (0.18, 1).
    interaction_wrench : {"operator", "inner"}
        Read the interaction rules on ``S_in − S_out`` or on S_in alone.
    interaction_frame : {"E", "B"}
        Axes of the interaction rules: tool or base.
    max_contact_force : float
        Contact-force magnitude that aborts the run, N (the sensor range, 50).
    max_desired_force : float or None
        Desired forces above this are clipped to it, N (None: ``DESIRED_FORCE_SHARE`` ×
        ``max_contact_force``). A demo recorded on a real robot may press harder than the
        sensor range, or carry the impact of its touch-down; commanding that force would
        stop the run (or bottom out a compliant tool).
    stall_time : float
        Abort when the demo index has not advanced by ``stall_progress`` samples for this
        long outside an interaction, s.
    stall_progress : float
        Demo samples of progress that reset the stall timer.
    settle_time : float
        After the planner reports done, time allowed to come within ``done_distance``
        before the run ends as incomplete, s.
    """

    enter_force_y: Annotated[float, _THRESHOLD] = 8.0
    enter_force_x: Annotated[float | None, _THRESHOLD] = None
    release_force_x: Annotated[float, _THRESHOLD] = 4.0
    release_force_y: Annotated[float, _THRESHOLD] = 2.0
    release_dwell: Annotated[float, Range(0, 10, "s", "a hand lets go within seconds")] = 0.4
    contact_force: Annotated[float, _THRESHOLD] = 3.0
    done_distance: Annotated[
        float, Range(0, 0.1, "m", "a few mm; 10 cm is not at the end", min_open=True)
    ] = 0.003
    reach_alpha: Annotated[float, _ALPHA] = 0.18
    execute_alpha: Annotated[float, _ALPHA] = 1.0
    reach_force_floor: Annotated[
        float, Range(0, UR_SENSOR_FORCE, "N", "within the UR5e sensor's 50 N range; 0: off")
    ] = 4.5
    interaction_wrench: str = "operator"
    interaction_frame: str = "E"
    max_contact_force: Annotated[float, _CONTACT_STOP] = 50.0
    max_desired_force: Annotated[float | None, _CONTACT_STOP] = None
    stall_time: Annotated[
        float, Range(0, 600, "s", "a stop that waits 10 minutes is no stop", min_open=True)
    ] = 10.0
    stall_progress: Annotated[
        float, Range(0, 1e4, "1", "demo samples: a few; 1e4 is minutes of a demo", min_open=True)
    ] = 1.0
    settle_time: Annotated[float, Range(0, 60, "s", "an arm settles in seconds", min_open=True)] = (
        3.0
    )

    def __post_init__(self) -> None:
        if self.interaction_wrench not in ("operator", "inner"):
            raise ValueError("interaction_wrench must be 'operator' or 'inner'")
        if self.interaction_frame not in ("E", "B"):
            raise ValueError("interaction_frame must be 'E' or 'B'")
        positive = {
            "enter_force_y": self.enter_force_y,
            "release_force_x": self.release_force_x,
            "release_force_y": self.release_force_y,
            "contact_force": self.contact_force,
            "done_distance": self.done_distance,
            "reach_alpha": self.reach_alpha,
            "execute_alpha": self.execute_alpha,
            "max_contact_force": self.max_contact_force,
            "stall_time": self.stall_time,
            "settle_time": self.settle_time,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not self.reach_force_floor >= 0:
            raise ValueError(f"reach_force_floor must be >= 0, got {self.reach_force_floor}")
        if not self.release_dwell >= 0:
            raise ValueError(f"release_dwell must be >= 0, got {self.release_dwell}")
        if self.max_desired_force is not None and not (
            0 < self.max_desired_force <= self.max_contact_force
        ):
            raise ValueError("max_desired_force must be > 0 and at most max_contact_force")
        if not self.max_contact_force < np.inf:
            raise ValueError("max_contact_force must be finite (inf would turn the stop off)")
        if self.release_force_y >= self.enter_force_y:
            raise ValueError("release_force_y must be below enter_force_y (hysteresis)")


def initial_subtask(normal_force: float, params: SupervisorParams) -> Subtask:
    """The subtask a run starts in, from the contact force measured at its start pose.

    EXECUTE when the tool presses on the surface (``|f_z| ≥ contact_force``, the rule that
    ends a reach), REACH otherwise: a run that starts at the demo's first pose is not in
    contact because the scenario says so, e.g. when the demo starts with its approach
    above the surface.

    Parameters
    ----------
    normal_force : float
        The contact force along z_E at the start pose, N (``F_e,z``, read from S_out).
    params : SupervisorParams
        The thresholds (``contact_force``).
    """
    return EXECUTE if abs(float(normal_force)) >= params.contact_force else REACH


#: Share of ``max_contact_force`` that a desired force is clipped to by default: room for
#: the force controller's overshoot and the sensor noise below the safety stop.
DESIRED_FORCE_SHARE = 0.8


@dataclass
class Supervisor:
    """Decide the subtask each period from the sensed forces and the progress.

    Parameters
    ----------
    params : SupervisorParams
        Thresholds.
    end_position : ndarray, shape (3,)
        The demo's end point in {B}, m.
    max_duration : float
        Run time after which the run ends as incomplete (its time limit), s.
    last_index : float
        Demo index of the end sample (N − 1): a stall there ends the run as incomplete (a
        time-driven planner at the end of its rollout), a stall elsewhere aborts it.
    initial : Subtask
        Starting subtask, REACH or EXECUTE (EXECUTE when starting in contact).
    path : ndarray, shape (N, 3), optional
        The demo's positions in {B}, m: a stall message says how far off them the tool is.
    """

    params: SupervisorParams
    end_position: np.ndarray
    max_duration: float
    last_index: float = np.inf
    initial: Subtask = REACH
    path: np.ndarray | None = None
    subtask: Subtask = field(init=False)
    events: list[Event] = field(default_factory=list, init=False)
    abort_reason: str | None = field(default=None, init=False)
    _best_index: float = field(default=-np.inf, init=False)
    _progress_t: float = field(default=0.0, init=False)
    _planner_done_t: float | None = field(default=None, init=False)
    _release_t: float | None = field(default=None, init=False)
    _off_contact: bool = field(default=False, init=False)
    _last_release_t: float | None = field(default=None, init=False)
    #: periods whose desired force was clipped, and the largest force asked for (N)
    clipped_periods: int = field(default=0, init=False)
    clipped_max: float = field(default=0.0, init=False)
    #: the last desired normal force (N), for the stall message
    last_desired: float = field(default=float("nan"), init=False)
    _end: tuple[float, ...] = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        if self.initial not in (REACH, EXECUTE):
            raise ValueError("initial subtask must be 'reach' or 'execute'")
        self.subtask = Subtask(self.initial)
        self.end_position = np.asarray(self.end_position, float)
        self._end = tuple(self.end_position.tolist())  # plain floats: the rule runs each period

    @property
    def alpha(self) -> float:
        """α of eq. 13 for the current subtask (the reach value outside execution)."""
        return self.alpha_for(self.subtask)

    def alpha_for(self, subtask: Subtask) -> float:
        """α of eq. 13 in a given subtask."""
        return self.params.execute_alpha if subtask == EXECUTE else self.params.reach_alpha

    def desired_force_for(self, subtask: Subtask, demo_force: float) -> float:
        """Desired normal force (eq. 13, N) in a subtask from the demo force at the pose.

        ``α · F_demo``, raised to ``reach_force_floor`` outside execution so that a
        reach can always end by the contact rule.
        """
        fd = self.alpha_for(subtask) * float(demo_force)
        if subtask != EXECUTE:
            fd = max(fd, self.params.reach_force_floor)
        limit = self.desired_force_limit
        if fd > limit:
            self.clipped_periods += 1
            self.clipped_max = max(self.clipped_max, fd)
            fd = limit
        self.last_desired = fd
        return fd

    @property
    def desired_force_limit(self) -> float:
        """The largest desired force commanded, N (see ``max_desired_force``)."""
        p = self.params
        return (
            p.max_desired_force
            if p.max_desired_force is not None
            else DESIRED_FORCE_SHARE * p.max_contact_force
        )

    @property
    def release_pending(self) -> bool:
        """Whether an interaction's release condition holds but its dwell has not run out."""
        return self.subtask == INTERACT and self._release_t is not None

    @property
    def finished(self) -> bool:
        """Whether a terminal state was reached."""
        return self.subtask in TERMINAL

    def _go(self, t: float, target: Subtask, reason: str) -> None:
        self._release_t = None
        self._off_contact = False
        if self.subtask == INTERACT:
            self._last_release_t = float(t)
        self.events.append(Event.transition(t, self.subtask, target, reason))
        self.subtask = target

    def _where(self, position: np.ndarray, measured: float) -> str:
        """Where a stalled run is: position, distance off the demo path, the forces."""
        pos = np.asarray(position, float)
        text = f"; tool at ({pos[0]:.4f}, {pos[1]:.4f}, {pos[2]:.4f}) m"
        if self.path is not None and len(self.path):
            off = float(np.min(np.linalg.norm(np.asarray(self.path, float) - pos, axis=1)))
            text += f", {off * 1e3:.1f} mm off the demo path"
        return text + (f"; desired force {self.last_desired:.1f} N, measured {measured:.1f} N")

    def abort(self, t: float, reason: str) -> None:
        """End the run with a safety stop (also used for robot errors such as joint limits)."""
        if not self.finished:
            self.abort_reason = reason
            self._go(t, ABORTED, reason)

    def end_distance(
        self,
        position: np.ndarray,
        contact: np.ndarray,
        axis: tuple[float, float, float] | None = None,
    ) -> float:
        """Distance of the tool tip to the end point as the done rule reads it, m.

        Out of contact, or without ``axis``, the full distance. In contact
        (``|contact[2]| ≥ contact_force``) the distance in the plane normal to the tool axis
        ``axis`` (z_E in {B}): pressed on the surface, the tip sits along that axis where the
        force puts it, the tool's compliance (pad and contact) times the desired force below
        the path the demo recorded. That offset is set by the force, the tool and the
        engine's contact model (MuJoCo 4.2.0 sinks the tip deeper than 4.1.0 at the same
        force), not by how far the task has got; counted, it kept a run that had arrived
        from ever being done.
        """
        px, py, pz = np.asarray(position, float).tolist()
        ex, ey, ez = self._end
        dx, dy, dz = px - ex, py - ey, pz - ez
        if axis is not None and abs(float(contact[2])) >= self.params.contact_force:
            ax, ay, az = axis
            along = dx * ax + dy * ay + dz * az
            dx, dy, dz = dx - along * ax, dy - along * ay, dz - along * az
        return (dx * dx + dy * dy + dz * dz) ** 0.5

    def update(
        self,
        t: float,
        position: np.ndarray,
        contact: np.ndarray,
        interaction_force: np.ndarray,
        demo_index: float,
        planner_done: bool,
        tool_axis: tuple[float, float, float] | None = None,
    ) -> Subtask:
        """Apply the rules for one period and return the subtask to run.

        Parameters
        ----------
        t : float
            Time since the start of the run, s.
        position : ndarray, shape (3,)
            Measured tool-tip position in {B}, m.
        contact : ndarray, shape (3,)
            Contact force ``F_e`` in {E} (``contact[2] > 0`` pressing), N.
        interaction_force : ndarray, shape (3,)
            Force the interaction rules read (see the module docstring), N.
        demo_index : float
            Planner progress as a demo sample index.
        planner_done : bool
            Whether the planner reports its goal reached (or its rollout over).
        tool_axis : 3 floats, optional
            The measured tool axis z_E in {B}; in contact the done rule then reads the
            distance in the tangent plane (:meth:`end_distance`).
        """
        if self.finished:
            return self.subtask
        p = self.params
        fc = np.asarray(contact, float)
        fi = np.asarray(interaction_force, float)
        magnitude = norm(fc)
        if magnitude > p.max_contact_force:
            self.abort(
                t,
                f"contact force {magnitude:.1f} N over the sensor range "
                f"({p.max_contact_force:g} N)",
            )
            return self.subtask
        if t > self.max_duration:
            # not a safety stop: the run ran to its time limit without reaching the end
            self._go(
                t, INCOMPLETE, f"time limit: task not completed within {self.max_duration:.1f} s"
            )
            return self.subtask
        if demo_index >= self._best_index + p.stall_progress or self.subtask == INTERACT:
            self._best_index = max(self._best_index, demo_index)
            self._progress_t = t
        elif t - self._progress_t > p.stall_time:
            distance = self.end_distance(position, fc, tool_axis)
            if demo_index >= self.last_index - p.stall_progress:
                self._go(
                    t,
                    INCOMPLETE,
                    f"planner at the end of the demo for {p.stall_time:g} s; "
                    f"tool {1000 * distance:.1f} mm from the end point",
                )
            else:
                self.abort(
                    t,
                    f"no progress along the demo for {p.stall_time:g} s "
                    f"(stuck at sample {demo_index:.0f}"
                    + self._where(position, float(fc[2]))
                    + ")",
                )
            return self.subtask

        fx, fy = abs(float(fi[0])), abs(float(fi[1]))
        if self.subtask in (REACH, EXECUTE):
            if fy > p.enter_force_y or (p.enter_force_x is not None and fx > p.enter_force_x):
                since = (
                    ""
                    if self._last_release_t is None
                    else f" ({t - self._last_release_t:.2f} s after the last release)"
                )
                self._go(t, INTERACT, f"operator force |f_y| {fy:.1f} N, |f_x| {fx:.1f} N{since}")
                return self.subtask
            distance = self.end_distance(position, fc, tool_axis)
            if distance <= p.done_distance:
                self._go(t, DONE, f"end point reached ({1000 * distance:.1f} mm)")
                return self.subtask
            if planner_done:
                if self._planner_done_t is None:
                    self._planner_done_t = t
                elif t - self._planner_done_t > p.settle_time:
                    self._go(
                        t,
                        INCOMPLETE,
                        f"planner finished; tool {1000 * distance:.1f} mm from the end point",
                    )
                    return self.subtask
            if self.subtask == REACH and abs(float(fc[2])) >= p.contact_force:
                self._go(t, EXECUTE, f"contact |f_z| {abs(float(fc[2])):.1f} N")
        elif self.subtask == INTERACT:
            fz = abs(float(fc[2]))
            self._off_contact = self._off_contact or fz < p.contact_force
            if not (fx < p.release_force_x and fy < p.release_force_y):
                self._release_t = None
            else:
                if self._release_t is None:
                    self._release_t = t
                held = t - self._release_t
                if held >= p.release_dwell - 1e-9:
                    self._go(
                        t,
                        REACH,
                        f"released: |f_x| {fx:.1f} N, |f_y| {fy:.1f} N "
                        f"(below the release thresholds for {held:.2f} s)",
                    )
                elif self._off_contact and fz >= p.contact_force:
                    # admittance A does not regulate the contact force: a tool that lands
                    # on the mold (again) while the hand force is low goes to the contact
                    # rules now; still being in contact right after the grab does not count
                    self._go(
                        t,
                        REACH,
                        f"released: |f_x| {fx:.1f} N, |f_y| {fy:.1f} N "
                        f"with contact |f_z| {fz:.1f} N (dwell cut short)",
                    )
        return self.subtask
