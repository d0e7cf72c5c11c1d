"""The contact task as a library call: a robot, a planner, the demo and the settings in;
the run's table, events and metrics out.

:func:`plan_task` draws a run's scenario from the seed (the variations, the operator's
interactions and the simulated hand that performs them, the longest duration);
:func:`run_task` sets the robot up (sensor noise and friction of a simulated cell, the
hand, the touch-off, the settle at the start pose), assembles the supervisor and the
motion controllers, runs the control loop of paper Fig. 4
(:func:`posedyn_cli.control.episode.run_episode`) and measures the run
(:mod:`posedyn_cli.metrics`, :mod:`posedyn_cli.outcome`). Nothing is read from or written
to files here: ``posedyn reproduce`` (:mod:`posedyn_cli.stages.reproduce_run`) parses the
files and options, calls these and writes the run directory.

The robot is anything with the :class:`~posedyn_cli.interfaces.robot.Robot` surface; a
scenario with a simulated operator, or the cell's noise and friction, needs a
:class:`~posedyn_cli.interfaces.robot.SimulatedRobot` (the MuJoCo cell,
:class:`posedyn_cli.sim.cell.Cell`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli.control.episode import EpisodeControllers, EpisodeLog, run_episode
from posedyn_cli.control.motion import ContactMotion, InteractionMotion, NormalAxis, SpeedLimits
from posedyn_cli.control.sensing import contact_wrench
from posedyn_cli.control.supervisor import (
    DESIRED_FORCE_SHARE,
    TERMINAL,
    Supervisor,
    initial_subtask,
)
from posedyn_cli.errors import ConfigError, DataError, SimulationError
from posedyn_cli.geometry.quaternion import rotation_matrix
from posedyn_cli.interfaces.events import Event
from posedyn_cli.interfaces.planner import Planner
from posedyn_cli.interfaces.robot import Robot, RobotState, SimulatedRobot
from posedyn_cli.interfaces.subtask import SUBTASK_NAMES, Subtask
from posedyn_cli.io.run_dir import events_frame
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.stroke_ds import StrokeModel
from posedyn_cli.learning.strokes import split_strokes
from posedyn_cli.metrics import DemoPath, MetricSettings, StrokedPath, compute_run_metrics
from posedyn_cli.outcome import decide_outcome
from posedyn_cli.sim.config import OperatorConfig
from posedyn_cli.sim.operator import Grip
from posedyn_cli.task.config import InteractionSpec, ReproduceSettings
from posedyn_cli.task.hand import InteractionScript, make_hand
from posedyn_cli.task.scenario import draw_variations, pull_directions, start_pose, touch_off

__all__ = [
    "SimulatedRobot",
    "TaskPlan",
    "TaskResult",
    "TaskSettings",
    "operator_metrics",
    "plan_task",
    "run_events",
    "run_table",
    "run_task",
    "stroke_events",
    "task_strokes",
]


@dataclass(frozen=True)
class TaskSettings:
    """What a run of the contact task reads, resolved from a pipeline's tables.

    Attributes
    ----------
    reproduce : ReproduceSettings
        ``[reproduce]``, the scenario, the supervisor and the controllers.
    operator : OperatorConfig
        ``[operator]``: the simulated hand's spring and limits.
    period : float
        The control period, s.
    metrics : MetricSettings or None
        ``[metrics]`` (None: the defaults).
    strokes : ndarray of int or None
        The demo's stroke boundaries the run is measured by (:func:`task_strokes`).
    reaction_time : float
        ``[realism.operator]``: the hand's reaction before it lets go, s (0: none).
    touch_off_speed : float
        ``[realism.operator]``: speed of the guarded move onto the mold before a run that
        starts in contact, m/s (0: none, the run starts at the demo's first pose).
    pull_azimuths_deg : sequence of float
        ``[realism.operator]``: the azimuths the pulls are drawn from (empty: as scripted).
    scenario_name : str
        The ``[scenarios.NAME]`` table, named in errors.
    pipeline : path or None
        The pipeline file, named in errors.
    noise : (float, float)
        The cell's sensor noise, N and N·m RMS (``[cell] noise_force``, ``noise_torque``),
        which the variations scale.
    friction : float
        The cell's tip/mold friction (``[cell] friction``), which the variations scale.
    """

    reproduce: ReproduceSettings
    operator: OperatorConfig
    period: float
    metrics: MetricSettings | None = None
    strokes: np.ndarray | None = None
    reaction_time: float = 0.0
    touch_off_speed: float = 0.0
    pull_azimuths_deg: Sequence[float] = ()
    scenario_name: str = ""
    pipeline: str | Path | None = None
    noise: tuple[float, float] = (0.0, 0.0)
    friction: float = 0.0


@dataclass
class TaskPlan:
    """A run's scenario as the seed draws it (:func:`plan_task`).

    Attributes
    ----------
    facts : dict
        The drawn values (noise, friction, each interaction's time shift and pull scale,
        azimuths), for the run's metadata.
    specs : list of InteractionSpec
        The operator's interactions.
    grab_times : list of float
        When each grabs, s from the run's start.
    hand : Grip
        The simulated hand that performs them.
    script : InteractionScript
        Its script (the grabs and releases, for the metrics).
    max_duration : float
        The supervisor's time limit, s.
    """

    facts: dict[str, Any]
    specs: list[InteractionSpec]
    grab_times: list[float]
    hand: Grip
    script: InteractionScript
    max_duration: float


def plan_task(
    settings: TaskSettings, demo: Trajectory, seed: int = 0, vary: bool = False
) -> TaskPlan:
    """Draw a run's scenario.

    Parameters
    ----------
    settings : TaskSettings
    demo : Trajectory
        The demo the run reproduces (its duration scales the interactions' times).
    seed : int
        The repeat's seed.
    vary : bool
        Draw the ``[reproduce.variations]`` (repeats): the cell's noise and friction and
        each interaction's timing and pull, from the seed.
    """
    rs = settings.reproduce
    duration = float(demo.t[-1] - demo.t[0])
    noise, friction = settings.noise, settings.friction
    facts, specs = draw_variations(rs, noise[0], noise[1], friction, duration, seed, vary)
    specs = pull_directions(specs, list(settings.pull_azimuths_deg), seed, facts)
    max_duration = (
        rs.reproduce.duration_factor * duration
        + sum(s.duration for s in specs)
        + rs.reproduce.duration_margin
    )
    grab_times = [
        spec.at * duration + facts.get(f"interaction_{i + 1}_time_shift_s", 0.0)
        for i, spec in enumerate(specs)
    ]
    hand, script = make_hand(specs, grab_times, settings.operator, settings.reaction_time)
    return TaskPlan(facts, specs, grab_times, hand, script, max_duration)


@dataclass
class TaskResult:
    """One run of the contact task: its table, events and metrics, and how it ended.

    Attributes
    ----------
    run : pandas.DataFrame
        The ``run.parquet`` columns (:func:`run_table`).
    events : pandas.DataFrame
        The ``events.parquet`` rows (:func:`run_events`).
    metrics : dict
        The task metrics, the outcome and the loop's timings.
    end_state : str
        The supervisor's last state (``done``, ``aborted``, ``incomplete``).
    abort_reason : str or None
        Why a safety stop ended it.
    wall_time : float
        Wall time of the control loop, s.
    facts : dict
        The drawn scenario and what the set-up measured (touch-off, start force, …).
    """

    run: pd.DataFrame
    events: pd.DataFrame
    metrics: dict[str, Any]
    end_state: str
    abort_reason: str | None
    wall_time: float
    facts: dict[str, Any] = field(default_factory=dict)


def run_task(
    robot: Robot,
    planner: Planner,
    demo: Trajectory,
    settings: TaskSettings,
    plan: TaskPlan,
    seed: int = 0,
    own_interaction_gains: bool = False,
    facts: dict[str, Any] | None = None,
    hook: Callable[[float, RobotState], None] | None = None,
    progress: Callable[[float], None] | None = None,
    source: str | Path | None = None,
) -> TaskResult:
    """Run the contact task once and measure it.

    Parameters
    ----------
    robot : Robot
        The arm; a :class:`SimulatedRobot` gets the plan's noise, friction and hand and is
        put at the start pose. Another robot must already be at the start pose, and a
        plan with interactions (a simulated operator) is refused for it.
    planner : Planner
        Any planner of the common step interface (:mod:`posedyn_cli.planners`).
    demo : Trajectory
        The demonstration (demo 2) the run reproduces and is measured against.
    settings : TaskSettings
    plan : TaskPlan
        The scenario (:func:`plan_task`).
    seed : int
        The sensor noise's seed.
    own_interaction_gains : bool
        Take ``[control.interaction]``'s DMP gains for admittance A (the planner method's
        ``own_interaction_gains``).
    facts : dict, optional
        Facts gathered before (the cell's calibration draw); the result's ``facts`` are
        the plan's, these, and the run's.
    hook : callable, optional
        Called after each control period with the time and the state (a recorder).
    progress : callable, optional
        Called with the run's time each period.
    source : path-like, optional
        The demo's file, named in errors of the set-up.

    Raises
    ------
    DataError
        The arm cannot take the start pose, or the touch-off finds no contact.
    ConfigError
        A simulated operator or set-up asked of a robot that is not simulated.
    """
    rs = settings.reproduce
    period = float(settings.period)
    facts = {**plan.facts, **(facts or {})}
    cell = robot if isinstance(robot, SimulatedRobot) else None
    if cell is not None:
        cell.set_noise(facts["noise_force"], facts["noise_torque"], seed=seed)
        cell.set_friction(facts["friction"])
        cell.set_hand(plan.hand if plan.specs else None)
    elif plan.specs:
        raise ConfigError(
            f"[scenarios.{settings.scenario_name}] has a simulated operator's interactions: "
            "a robot that is not simulated runs it with a real hand, so give a scenario "
            "without [[scenarios.NAME.interactions]]"
        )
    start_p, start_q = start_pose(demo, rs.scenario)
    n_settle = int(round(rs.scenario.settle_time / period))
    if cell is not None and settings.touch_off_speed > 0 and rs.scenario.in_contact:
        start_p = touch_off(
            cell,
            start_p,
            start_q,
            settings.touch_off_speed,
            rs.supervisor.contact_force,
            period,
            source,
        )
        facts["touch_off_mm"] = float(
            1000 * (start_p - demo.positions[0]) @ rotation_matrix(start_q)[:, 2]
        )
    if cell is not None:
        _settle(cell, start_p, start_q, n_settle, period, settings, source)

    sp = rs.supervisor
    # the run starts in execute only where the tool presses on the surface: a demo whose
    # first pose is its approach above the surface starts in reach
    start_force = float(contact_wrench(robot.read(), robot.tool)[2])
    start_subtask = initial_subtask(start_force, sp)
    facts.update(start_contact_force_n=start_force, initial_subtask=start_subtask.label)
    limits = SpeedLimits(
        rs.reproduce.max_linear_speed,
        rs.reproduce.max_angular_speed,
        enabled=rs.reproduce.controller_speed_caps,
    )
    supervisor = Supervisor(
        sp,
        demo.positions[-1],
        plan.max_duration,
        float(len(demo) - 1),
        start_subtask,
        path=demo.positions,
    )
    normal = NormalAxis(rs.reproduce.normal_axis, rs.reproduce.planner_approach_speed)
    controllers = EpisodeControllers(
        ContactMotion.from_params(rs.admittance_c, limits, normal_axis=normal),
        InteractionMotion.from_params(
            rs.interaction.admittance_for(own_interaction_gains),
            limits,
            normal_axis=normal,
            deadband=(rs.interaction.deadband_force, rs.interaction.deadband_torque),
        ),
        supervisor,
    )
    hand_wrench: list[np.ndarray] = []

    def each_period(t: float, state: RobotState) -> None:
        if hook is not None:
            hook(t, state)
        hand_wrench.append(cell.hand_wrench if cell is not None else np.zeros(6))

    # one throw-away step compiles a JIT planner outside the timed loop (reset restarts it)
    planner.reset(start_p, start_q)
    planner.step(start_p, start_q, period)
    log = run_episode(
        robot,
        planner,
        controllers,
        hook=each_period,
        progress=progress,
        command_base=rs.reproduce.command_base,
        rebase_distance=rs.reproduce.rebase_distance,
        planner_input=rs.reproduce.episode_input,
    )
    # the last row has no command after it: repeat the last hand wrench
    while len(hand_wrench) < len(log):
        hand_wrench.append(cell.hand_wrench if cell is not None else np.zeros(6))
    run_df = run_table(log, np.asarray(hand_wrench))
    return _measured(run_df, log, demo, settings, plan, supervisor, facts)


def _settle(
    robot: SimulatedRobot,
    start_p: np.ndarray,
    start_q: np.ndarray,
    n_settle: int,
    period: float,
    settings: TaskSettings,
    source: str | Path | None,
) -> None:
    """Put a simulated arm at the start pose and hold it there ``n_settle`` periods; the
    settle ends at time 0, where the run (and the hand's clock) starts."""
    try:
        robot.reset(start_p, start_q, time=-n_settle * period)
        for _ in range(n_settle):
            robot.command(start_p, start_q)
    except SimulationError as exc:
        sc = settings.reproduce.scenario
        if sc.in_contact:  # the demo's own first pose
            raise DataError(
                f"the run starts at the demo's first pose, which the arm cannot take ({exc})",
                source,
            ) from None
        # the same refusal as the first pose's (bad data, exit 1): the scenario's start is
        # relative to this demo's first pose, so another demo may start there
        raise DataError(
            f"the run starts start_offset {sc.start_offset} m back, start_shift "
            f"{list(sc.start_shift)} m and start_rotation {list(sc.start_rotation)} rad "
            f"from the demo's first pose ([scenarios.{settings.scenario_name}] of "
            f"{settings.pipeline}), which the arm cannot take ({exc})",
            source,
        ) from None


def _measured(
    run_df: pd.DataFrame,
    log: EpisodeLog,
    demo: Trajectory,
    settings: TaskSettings,
    plan: TaskPlan,
    supervisor: Supervisor,
    facts: dict[str, Any],
) -> TaskResult:
    """The run's events, metrics, outcome and facts."""
    bounds = settings.strokes
    events = run_events(log, plan.script.events(until=float(run_df["t"].iloc[-1])))
    hand = [(g.t_grab, g.t_release) for g in plan.script.grabs]
    metrics = compute_run_metrics(run_df, events, demo, settings.metrics, bounds, hand)
    metrics.update(operator_metrics(run_df, plan.script, demo, bounds))
    if bounds is not None:
        facts["stroke_bounds"] = [int(b) for b in bounds]
    end_reason = log.events[-1].reason if log.events and log.final_subtask in TERMINAL else None
    outcome = decide_outcome(
        log.final_subtask.label,
        end_reason,
        metrics,
        settings.metrics,
        [g.t_grab for g in plan.script.grabs],
    )
    metrics.update(outcome.as_metrics())
    metrics.update(
        end_state=log.final_subtask.label,
        subtask_transitions=len(log.events),
        control_period_s=float(settings.period),
        step_time_median_s=float(np.median(run_df["step_time"])),
        step_time_max_s=float(np.max(run_df["step_time"])),
    )
    facts.update(
        grab_times_s=plan.grab_times,
        start_offset_m=settings.reproduce.scenario.start_offset,
        hold_times_s=[sp.hold_time for sp in plan.specs],
        pull_times_s=[sp.pull_time for sp in plan.specs],
    )
    if supervisor.clipped_periods:
        limit = supervisor.desired_force_limit
        facts["warnings"] = [
            f"desired force clipped to {limit:g} N (the demo asked for up to "
            f"{supervisor.clipped_max:.1f} N) in {supervisor.clipped_periods} of {len(log)} "
            f"periods: [supervisor] max_desired_force, else "
            f"{DESIRED_FORCE_SHARE:g} x max_contact_force"
        ]
        facts["desired_force_clipped"] = {
            "limit_n": limit,
            "max_requested_n": supervisor.clipped_max,
            "periods": supervisor.clipped_periods,
        }
    return TaskResult(
        run_df,
        events,
        metrics,
        log.final_subtask.label,
        log.abort_reason,
        log.wall_time,
        facts,
    )


def task_strokes(
    planner: Planner,
    demo: Trajectory,
    settings: MetricSettings | None,
    source: str | Path,
) -> np.ndarray | None:
    """The demo's stroke boundaries the run is measured by (None: one stroke).

    A model of many strokes gives its own; otherwise ``[metrics] strokes = "auto"`` splits
    the demo (:func:`~posedyn_cli.learning.strokes.split_strokes`, as ``fit --strokes auto``
    does), so the DMP and the offline playback, which take the demo whole, are measured
    by the same strokes as the DS.
    """
    inner = getattr(planner, "inner", planner)  # a MovedMoldPlanner's own planner
    model = getattr(inner, "model", None)
    if isinstance(model, StrokeModel):
        return np.asarray(model.bounds, dtype=np.int64)
    if settings is None or settings.strokes != "auto":
        return None
    try:
        bounds = split_strokes(demo.t, demo.positions, demo.quaternions)
    except ValueError as exc:
        raise DataError(f'[metrics] strokes = "auto": {exc}', source) from None
    return bounds if len(bounds) > 2 else None


def operator_metrics(
    run_df: pd.DataFrame,
    script: InteractionScript,
    demo: Trajectory,
    strokes: np.ndarray | None = None,
) -> dict[str, Any]:
    """Resume distances per *operator* interaction (the hand's grab and release).

    The supervisor's grab/release events (``interactions`` of
    :func:`~posedyn_cli.metrics.compute_run_metrics`) can toggle several times while the
    hand holds the tool: with admittance A's light damping a still hand needs almost no
    force, so the release rule fires, and the next pull-back re-enters the interaction.
    Here each scripted interaction counts once: the release point is the tool tip when
    the hand opens, the recontact point the tip at the first entry into ``execute`` after
    that (the same sample if the tool is already back in contact); both projected on the
    demo path. ``resume_distance_m`` = arc at recontact − arc
    at release (positive forward along the demo; NaN if the run ended first).

    With ``strokes`` (the demo's stroke boundaries, :class:`~posedyn_cli.metrics.StrokedPath`)
    each point is projected on the stroke its planner is on, the release point on the
    stroke the grab interrupted, and each interaction gives ``stroke_grab`` and
    ``stroke_recontact``.
    """
    t = run_df["t"].to_numpy(float)
    sub = run_df["subtask"].to_numpy(np.int64)
    pos = run_df[["x", "y", "z"]].to_numpy(float)
    path = DemoPath.from_trajectory(demo)
    stroked = stroke = None
    if strokes is not None and len(strokes) > 2:
        stroked = StrokedPath(path, strokes)
        stroke = stroked.stroke_of(run_df["demo_index"].to_numpy(float))
        arc = stroked.project(pos, stroke).arc
    else:
        arc = path.project(pos).arc
    execute = sub == int(Subtask.EXECUTE)
    in_contact = np.flatnonzero(execute)
    out = []
    for g in script.grabs:
        if g.t_grab > t[-1]:
            break
        i_rel = min(int(np.searchsorted(t, g.t_release)), len(t) - 1)
        later = in_contact[in_contact >= i_rel] if g.t_release <= t[-1] else in_contact[:0]
        i_rec = int(later[0]) if later.size else -1
        arc_release = float(arc[i_rel])
        if stroked is not None and stroke is not None:
            i_grab = min(int(np.searchsorted(t, g.t_grab)), len(t) - 1)
            arc_release = float(stroked.project(pos[i_rel : i_rel + 1], stroke[[i_grab]]).arc[0])
        row: dict[str, Any] = {
            "t_grab_s": g.t_grab,
            "t_release_s": g.t_release,
            "t_recontact_s": float(t[i_rec]) if i_rec >= 0 else math.nan,
            "arc_release_m": arc_release if g.t_release <= t[-1] else math.nan,
            "arc_recontact_m": float(arc[i_rec]) if i_rec >= 0 else math.nan,
        }
        if stroke is not None:
            row["stroke_grab"] = int(stroke[i_grab])
            row["stroke_recontact"] = int(stroke[i_rec]) if i_rec >= 0 else -1
        out.append(row)
        out[-1]["resume_distance_m"] = out[-1]["arc_recontact_m"] - out[-1]["arc_release_m"]
    finite = [abs(o["resume_distance_m"]) for o in out if math.isfinite(o["resume_distance_m"])]
    return {
        "operator_interactions": out,
        "operator_resume_distances_m": [o["resume_distance_m"] for o in out],
        "operator_resume_distance_max_m": max(finite) if finite else math.nan,
        "operator_resumed": len(finite) == len(out),
    }


def run_table(log: EpisodeLog, hand_wrench: np.ndarray) -> pd.DataFrame:
    """The ``run.parquet`` columns (:mod:`posedyn_cli.io.run_dir`) from an episode log.

    Extra columns: ``op_fx … op_tz`` (operator wrench S_in − S_out, {B}, about the tip),
    ``hand_fx … hand_tz`` (the wrench the simulated hand applied, {B}, at the handle),
    ``dvz`` (admittance-C correction speed along z_E, m/s), ``subtask_name``, and for a
    planner of many strokes ``stroke`` (the stroke being run, 0 … S − 1).
    """
    a = log.arrays()
    cols: dict[str, np.ndarray] = {"t": a["t"].astype(float)}
    for i, c in enumerate("xyz"):
        cols[c] = a["position"][:, i]
    for i, c in enumerate(("qw", "qx", "qy", "qz")):
        cols[c] = a["quaternion"][:, i]
    for i, c in enumerate(("cx", "cy", "cz")):
        cols[c] = a["command_position"][:, i]
    for i, c in enumerate(("cqw", "cqx", "cqy", "cqz")):
        cols[c] = a["command_quaternion"][:, i]
    names = ("x", "y", "z")
    for i, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
        cols[c] = a["contact"][:, i]
    for i, n in enumerate(names):
        cols[f"fin_{n}"] = a["inner"][:, i]
        cols[f"tin_{n}"] = a["inner"][:, 3 + i]
        cols[f"fout_{n}"] = a["outer"][:, i]
        cols[f"tout_{n}"] = a["outer"][:, 3 + i]
    cols["fd"] = a["desired_force"].astype(float)
    cols["fn"] = a["normal_force"].astype(float)
    codes = a["subtask"]
    cols["subtask"] = np.where(np.isin(codes, list(SUBTASK_NAMES)), codes, -1).astype(np.int64)
    cols["alpha"] = a["alpha"].astype(float)
    cols["step_time"] = a["step_time"].astype(float)
    cols["demo_index"] = a["demo_index"].astype(float)
    for i, c in enumerate(("op_fx", "op_fy", "op_fz", "op_tx", "op_ty", "op_tz")):
        cols[c] = a["operator"][:, i]
    hw = hand_wrench.reshape(len(log), 6) if len(hand_wrench) else np.zeros((len(log), 6))
    for i, c in enumerate(("hand_fx", "hand_fy", "hand_fz", "hand_tx", "hand_ty", "hand_tz")):
        cols[c] = hw[:, i]
    cols["dvz"] = a["correction_z"].astype(float)
    cols["subtask_name"] = np.array([Subtask(int(c)).label for c in codes], dtype=str)
    stroke = np.asarray(a["stroke"], dtype=np.int64)
    if stroke.size and stroke.max() >= 0:  # a planner of many strokes
        cols["stroke"] = stroke
    return pd.DataFrame(cols)


def stroke_events(log: EpisodeLog) -> list[Event]:
    """A ``stroke`` event where the planner moved to another stroke (none for one stroke)."""
    stroke = log.rows["stroke"]
    t = log.rows["t"]
    return [
        Event(float(t[i]), "stroke", reason=f"stroke {stroke[i - 1]} -> {stroke[i]}")
        for i in range(1, len(stroke))
        if stroke[i] != stroke[i - 1] and stroke[i - 1] >= 0
    ]


def run_events(log: EpisodeLog, operator_events: list[Event]) -> pd.DataFrame:
    """The ``events.parquet`` rows: subtask transitions, the end, the operator's actions,
    the planner's moves from one stroke to the next."""
    rows = [*log.events, *operator_events, *stroke_events(log)]
    rows.sort(key=lambda r: r.t)
    return events_frame(rows)
