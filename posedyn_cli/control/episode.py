"""One reproduction: the control loop of paper Fig. 4 over a robot, a planner and a supervisor.

Each control period: read the robot, step the planner from the *measured* pose, let the
supervisor pick the subtask from the sensed forces, run the motion controller of that
subtask (admittance C for reach/execute, admittance A for interaction) and command the
pose. The loop knows the robot only through :class:`~posedyn_cli.interfaces.robot.Robot`; a
caller that needs to act on the world each period (the simulated operator) passes a hook.

Which pose the command is added to
----------------------------------
Eqs. 15 and 18 add ``ξ̇ dt`` to the *measured* pose ``ξ_e`` (``command_base="measured"``).
On a position servo that is not infinitely stiff, an external force (the contact, the
operator) deflects the arm a little; re-basing every command on the deflected pose
accepts that deflection as the new set-point, so the arm ratchets away from any force at
``deflection / period`` — measured in the MuJoCo cell: ~5 mm/s under 10 N at 50 Hz and ten
times that at 500 Hz. ``command_base="commanded"`` (the default) adds ``ξ̇ dt`` to the
previous *commanded* pose instead, re-basing on the measured pose when the two drift more
than ``rebase_distance`` apart and at every subtask switch. On a stiff real arm both are
the same; the planner is stepped from the measured pose in both cases.

Non-finite numbers
------------------
Nothing non-finite is sent to the robot. Each planner output (velocities, next pose,
progress) is checked finite when it is returned, and each command (pose and desired
force) before it is sent; a NaN or inf ends the run at once as a safety stop ("non-finite
command from planner at t=… s (…)" or "… from the motion controller …"), the arm holding
its measured pose for the last row.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from posedyn_cli.control.kernels import warm_up as warm_up_kernels
from posedyn_cli.control.motion import ContactMotion, InteractionMotion
from posedyn_cli.control.sensing import inner_wrench, tip_wrenches
from posedyn_cli.control.supervisor import (
    DONE,
    EXECUTE,
    INTERACT,
    REACH,
    Supervisor,
)
from posedyn_cli.errors import SimulationError
from posedyn_cli.geometry.quaternion import rotation_matrix, tool_axis
from posedyn_cli.geometry.vector import norm
from posedyn_cli.interfaces.events import Event
from posedyn_cli.interfaces.planner import Planner, PlannerStep, ReferencePlanner
from posedyn_cli.interfaces.robot import Robot, RobotState
from posedyn_cli.interfaces.subtask import Subtask

#: Names of the per-period arrays of :class:`EpisodeLog`.
LOG_FIELDS = (
    "t",
    "position",
    "quaternion",
    "command_position",
    "command_quaternion",
    "contact",
    "inner",
    "outer",
    "operator",
    "desired_force",
    "normal_force",
    "subtask",
    "alpha",
    "step_time",
    "demo_index",
    "correction_z",
    "stroke",
)


@dataclass
class EpisodeLog:
    """What happened, one entry per control period (arrays after :meth:`arrays`).

    ``t`` is time since the start of the run (s); poses in {B}; ``contact`` is ``F_e`` in
    {E} (pressing ``> 0`` along z), ``inner``/``outer`` the raw sensor readings, ``operator``
    the operator's wrench in {B} about the tip; ``subtask`` the supervisor's state
    (:class:`~posedyn_cli.interfaces.subtask.Subtask`); ``stroke`` the planner's stroke
    (``PlannerStep.stroke``; -1 for a planner of one stroke).
    """

    rows: dict[str, list] = field(default_factory=lambda: {k: [] for k in LOG_FIELDS})
    events: list[Event] = field(default_factory=list)
    wall_time: float = 0.0
    aborted: bool = False
    abort_reason: str | None = None
    final_subtask: Subtask = REACH

    def append(self, **values: object) -> None:
        """Add one period (every name of :data:`LOG_FIELDS`)."""
        self.append_row(*(values[k] for k in LOG_FIELDS))

    def append_row(self, *values: object) -> None:
        """Add one period, its values in the order of :data:`LOG_FIELDS` (the loop's form:
        no keyword dictionary per period)."""
        if len(values) != len(LOG_FIELDS):
            raise ValueError(f"a log row has {len(LOG_FIELDS)} values, got {len(values)}")
        # one list per field, no container per period: a run's log adds no objects for
        # Python's garbage collector to track (a dict a period made a full collection of
        # the heap, ~70 ms, fall into some runs)
        rows = self.rows
        for name, value in zip(LOG_FIELDS, values, strict=True):
            rows[name].append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as numpy arrays (``subtask`` as int64 :class:`Subtask` codes)."""
        out = {k: np.asarray(v) for k, v in self.rows.items() if k != "subtask"}
        out["subtask"] = np.array([int(s) for s in self.rows["subtask"]], dtype=np.int64)
        return out

    def __len__(self) -> int:
        return len(self.rows["t"])


@dataclass
class EpisodeControllers:
    """The controllers of one episode (fresh state per run)."""

    contact: ContactMotion
    interaction: InteractionMotion
    supervisor: Supervisor


def run_episode(
    robot: Robot,
    planner: Planner,
    controllers: EpisodeControllers,
    hook: Callable[[float, RobotState], None] | None = None,
    progress: Callable[[float], None] | None = None,
    command_base: str = "commanded",
    rebase_distance: float = 0.005,
    planner_input: str = "measured",
) -> EpisodeLog:
    """Run the contact task until the supervisor ends it.

    Parameters
    ----------
    robot : Robot
        The arm (simulated or real); its ``control_period`` is the loop period.
    planner : Planner
        DS, DMP or offline playback; reset at the first measured pose. A
        :class:`~posedyn_cli.interfaces.planner.ReferencePlanner` whose
        ``commands_reference`` is true is the reference of a classic admittance loop: the
        command starts at its reference and is never re-based (``command_base`` unused).
    controllers : EpisodeControllers
        Motion controllers and the supervisor (its ``initial`` subtask is where the run
        starts).
    hook : callable, optional
        Called as ``hook(t, state)`` each period before the command (e.g. the operator).
    progress : callable, optional
        Called with the run time (s) each period.
    command_base : {"commanded", "measured"}
        Pose the commanded increment is added to (see the module docstring).
    rebase_distance : float
        With ``"commanded"``: re-base on the measured pose when the last command is farther
        than this from it, m.
    planner_input : {"measured", "force-compensated"}
        The pose the planner is stepped from: the measured pose, or (in contact) the
        measured pose less admittance C's own correction along the tool axis (see
        :func:`planner_pose`).

    Returns
    -------
    EpisodeLog
        Every period and every event. A safety stop or a robot error (joint or speed
        limit) ends the loop with ``aborted`` set; it is not raised.
    """
    if command_base not in ("commanded", "measured"):
        raise ValueError("command_base must be 'commanded' or 'measured'")
    if planner_input not in PLANNER_INPUTS:
        raise ValueError(f"planner_input must be one of {', '.join(PLANNER_INPUTS)}")
    sup = controllers.supervisor
    contact, interaction = controllers.contact, controllers.interaction
    tool = robot.tool
    dt = float(robot.control_period)
    params = sup.params
    log = EpisodeLog()
    state = robot.read()
    t0 = state.t
    planner.reset(state.position, state.quaternion)
    contact.reset()
    interaction.reset()
    base_p, base_q = np.array(state.position, float), np.array(state.quaternion, float)
    # a reference-trajectory planner (the paper's offline experiment): the command starts at
    # the reference and the step's velocity is added to the previous command, never re-based
    commands_reference = isinstance(planner, ReferencePlanner) and planner.commands_reference
    if commands_reference:
        assert isinstance(planner, ReferencePlanner)
        base_p, base_q = planner.reference_start()
    # the previous command (position, linear velocity), for eq. 17 as printed
    last_cmd_p, last_cmd_v = base_p.copy(), np.zeros(3)
    last_index = 0.0
    last_stroke: int | None = None
    warm_up_kernels()
    wall0 = time.perf_counter()
    while True:
        t = state.t - t0
        fe, op_b, op_e = tip_wrenches(state, tool)
        if params.interaction_wrench == "operator":
            fi = op_b if params.interaction_frame == "B" else op_e
        else:
            fi = inner_wrench(state, tool, params.interaction_frame)
        before = sup.subtask
        # the measured position, or a virtual one along z_E (ContactMotion.normal_axis)
        p_plan = contact.planner_position(
            state.position, state.quaternion, executing=before == EXECUTE
        )
        tic = time.perf_counter()
        p_in = (
            planner_pose(state.position, state.quaternion, contact.admittance.error)
            if planner_input == "force-compensated" and before == EXECUTE
            else p_plan
        )
        step = planner.step(p_in, state.quaternion, dt)
        step_time = time.perf_counter() - tic
        bad = _non_finite_step(step)
        if bad:
            sup.abort(t, f"non-finite command from planner at t={t:.3f} s ({bad})")
            step = _hold_step(state, last_index, last_stroke)
        last_index = float(step.demo_index)
        last_stroke = step.stroke
        sub = sup.update(
            t, p_plan, fe[:3], fi[:3], step.demo_index, step.done, tool_axis(state.quaternion)
        )
        if sub != before:
            if sub == INTERACT:
                interaction.reset()
            elif sub == REACH:
                contact.reset()
            elif sub == EXECUTE:
                contact.reset(contact.admittance.rate)
        finished = sup.finished
        # the last row (a terminal state) keeps the α and subtask it was reached in
        row_subtask = sub if not finished else (DONE if sub == DONE else before)
        active = before if finished else sub
        alpha = sup.alpha_for(active)
        fd = sup.desired_force_for(active, planner.desired_force(step.demo_index))
        if not commands_reference and (
            command_base == "measured"
            or sub != before
            or norm(base_p - state.position) > rebase_distance
        ):
            base_p, base_q = np.array(state.position, float), np.array(state.quaternion, float)
        contact.observe(state.position, state.quaternion, last_cmd_p, last_cmd_v, dt)
        if finished:
            cmd_p, cmd_q, dvz = state.position, state.quaternion, 0.0
        elif sub == INTERACT:
            if sup.release_pending:
                # the hand force is below the release thresholds: admittance A does not
                # coast on the hand's last velocity (M/B = 2 s) while the dwell confirms
                # the release; the arm moves with the planner alone (eq. 18, ξ̇_ch = 0)
                interaction.reset()
            cmd = interaction.command(base_p, base_q, step, op_b, dt)
            cmd_p, cmd_q, dvz = cmd.position, cmd.quaternion, 0.0
        else:
            cmd = contact.command(base_p, base_q, step, fd, fe[2], dt, executing=sub == EXECUTE)
            cmd_p, cmd_q, dvz = cmd.position, cmd.quaternion, contact.admittance.rate
        if not finished:
            bad = _non_finite_command(cmd_p, cmd_q, fd, dvz)
            if bad:
                inputs = _non_finite(
                    measured_pose=np.concatenate([state.position, state.quaternion]),
                    contact_wrench=fe,
                    operator_wrench=op_b,
                )
                sup.abort(
                    t,
                    f"non-finite command from the motion controller at t={t:.3f} s "
                    f"({bad}" + (f"; non-finite input: {inputs}" if inputs else "") + ")",
                )
                row_subtask = sub
                cmd_p, cmd_q, dvz = state.position, state.quaternion, 0.0
        if not math.isfinite(fd):
            fd = 0.0  # only on a stopped run's last row (logged, never commanded)
        log.append_row(  # the order of LOG_FIELDS
            t,
            np.array(state.position, float),
            np.array(state.quaternion, float),
            np.array(cmd_p, float),
            np.array(cmd_q, float),
            fe,
            np.array(state.wrench_inner, float),
            np.array(state.wrench_outer, float),
            op_b,
            fd,
            float(fe[2]),
            row_subtask,
            alpha,
            step_time,
            float(step.demo_index),
            dvz,
            -1 if step.stroke is None else int(step.stroke),
        )
        if progress is not None:
            progress(t)
        if sup.finished:
            break
        if hook is not None:
            hook(t, state)
        base_p, base_q = np.array(cmd_p, float), np.array(cmd_q, float)
        last_cmd_p = base_p
        last_cmd_v = cmd.linear_velocity if not finished else np.zeros(3)
        try:
            robot.command(cmd_p, cmd_q)
            state = robot.read()
        except SimulationError as exc:
            sup.abort(t + dt, str(exc))
            break
    log.wall_time = time.perf_counter() - wall0
    log.events = list(sup.events)
    log.final_subtask = sup.subtask
    log.aborted = sup.abort_reason is not None
    log.abort_reason = sup.abort_reason
    return log


#: What the planner may be stepped from (see :func:`run_episode`).
PLANNER_INPUTS = ("measured", "force-compensated")


def planner_pose(position: np.ndarray, quaternion: np.ndarray, correction: float) -> np.ndarray:
    """The measured tip position less admittance C's accumulated correction along z_E.

    In contact the force controller drives the tool along its axis, away from the planner's
    path, by ``correction`` (m, + into the surface): into a compliant tool, or into the
    surface when the demonstrated path was recorded with a rigid tool that did not sink in.
    Stepped from the measured pose, a DS sees that depth as a deviation from its path: it
    pulls back against the force controller, its resume gate (or the speed cap, shared with
    the contraction) stops the progress, the demo index and with it the desired force
    oscillate, and the run stalls. Removing the controller's own displacement leaves the
    planner the deviation that is not the force controller's doing.
    """
    z_axis = rotation_matrix(quaternion)[:, 2]
    return np.asarray(position, float) - float(correction) * z_axis


def _non_finite(**values: object) -> str:
    """Names of the values holding a NaN or inf, joined by ", " (empty when all finite)."""
    # fast path, run every period: a sum of finite floats is finite unless it overflows, and
    # a NaN or inf in any value makes it non-finite; only then is each value checked
    total = 0.0
    try:
        for v in values.values():
            if isinstance(v, np.ndarray):
                total += sum(v.tolist())
            else:
                total += float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        total = math.nan
    if math.isfinite(total):
        return ""
    bad = []
    for name, v in values.items():
        try:
            ok = bool(np.all(np.isfinite(np.asarray(v, dtype=np.float64))))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            bad.append(name)
    return ", ".join(bad)


def _non_finite_command(
    position: np.ndarray, quaternion: np.ndarray, desired_force: float, correction: float
) -> str:
    """Names of the non-finite parts of a command (empty when it is finite)."""
    # the fast path of _non_finite, without building its keyword arguments each period
    try:
        total = sum(position.tolist()) + sum(quaternion.tolist()) + desired_force + correction
    except (AttributeError, TypeError, ValueError):
        total = math.nan
    if math.isfinite(total):
        return ""
    return _non_finite(
        position=position, quaternion=quaternion, desired_force=desired_force, correction=correction
    )


def _non_finite_step(step: PlannerStep) -> str:
    """Names of the non-finite parts of a planner output (empty when it is finite)."""
    # the fast path of _non_finite, without building its keyword arguments each period
    try:
        total = (
            sum(step.linear_velocity.tolist())
            + sum(step.angular_velocity.tolist())
            + sum(step.position.tolist())
            + sum(step.quaternion.tolist())
            + float(step.demo_index)
        )
    except (AttributeError, TypeError, ValueError):
        total = math.nan
    if math.isfinite(total):
        return ""
    return _non_finite(
        linear_velocity=step.linear_velocity,
        angular_velocity=step.angular_velocity,
        position=step.position,
        quaternion=step.quaternion,
        demo_index=step.demo_index,
    )


def _hold_step(state: RobotState, demo_index: float, stroke: int | None = None) -> PlannerStep:
    """A planner output that holds the measured pose (replaces a non-finite one)."""
    return PlannerStep(
        np.zeros(3),
        np.zeros(3),
        np.array(state.position, float),
        np.array(state.quaternion, float),
        demo_index,
        False,
        stroke,
    )
