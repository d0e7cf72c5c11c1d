"""One reproduction in the MuJoCo cell: build the cell, planner and controllers, run, log.

:func:`simulate` is the unit that ``reproduce`` runs once, or once per repeat in a worker
process; it returns plain data (the run table, the events, the metrics) so that the
caller writes the run directory.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli import planners
from posedyn_cli.config import section
from posedyn_cli.control.episode import EpisodeControllers, EpisodeLog, run_episode
from posedyn_cli.control.motion import (
    ContactMotion,
    InteractionMotion,
    NormalAxis,
    SpeedLimits,
)
from posedyn_cli.control.sensing import contact_wrench
from posedyn_cli.control.supervisor import (
    DESIRED_FORCE_SHARE,
    TERMINAL,
    Supervisor,
    initial_subtask,
)
from posedyn_cli.errors import ConfigError, DataError, SimulationError
from posedyn_cli.geometry.arm import ArmModel
from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul, rotation_matrix
from posedyn_cli.interfaces.events import Event
from posedyn_cli.interfaces.planner import MAX_STEPS, Planner, steps_for
from posedyn_cli.interfaces.robot import RobotState
from posedyn_cli.interfaces.subtask import SUBTASK_NAMES, Subtask
from posedyn_cli.io.run_dir import events_frame
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.learning.models import load_model_file
from posedyn_cli.learning.refixture import MovedMoldPlanner
from posedyn_cli.learning.stroke_ds import StrokeModel
from posedyn_cli.learning.strokes import split_strokes
from posedyn_cli.metrics import DemoPath, MetricSettings, StrokedPath, compute_run_metrics
from posedyn_cli.outcome import decide_outcome
from posedyn_cli.planners import RunOptions
from posedyn_cli.sim.arm_record import ArmRecorder
from posedyn_cli.sim.config import CellConfig, OperatorConfig
from posedyn_cli.sim.setup import cell_for_run, realism_from_pipeline
from posedyn_cli.stages.demo_checks import check_demo_motion
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.refixture import MoldPose, mold_move, mold_pose_facts, moved_demo
from posedyn_cli.stages.reproduce_config import (
    InteractionSpec,
    ReproduceConfig,
    ReproduceSettings,
    ScenarioConfig,
    load_reproduce_settings,
)
from posedyn_cli.stages.reproduce_hand import InteractionScript, make_hand


@dataclass(frozen=True)
class RunRequest:
    """What one reproduction needs (picklable, for worker processes).

    Attributes
    ----------
    pipeline, demo : Path
        The pipeline file and demo 2.
    model : Path or None
        The model file (None for ``offline``).
    planner : str
        ``ds``, ``dmp`` or ``offline``.
    scenario : str
        Name of a ``[scenarios.*]`` table.
    seed : int
        Seed of the sensor noise and (with ``vary``) of the variations.
    vary : bool
        Draw the ``[reproduce.variations]`` from the seed (repeats).
    control_period : float or None
        Overrides ``[reproduce].control_period``.
    mold_pose : ((x, y, z), (rx, ry, rz)) or None
        The mold's pose now (m, rad), when it is not where ``[mold]`` placed it for the
        demonstrations (a re-fixtured mold, :mod:`posedyn_cli.stages.refixture`).
    """

    pipeline: Path
    demo: Path
    model: Path | None
    planner: str
    scenario: str
    seed: int = 0
    vary: bool = False
    control_period: float | None = None
    mold_pose: MoldPose | None = None


@dataclass
class RunOutcome:
    """The result of :func:`simulate`: tables, metrics and how the run ended."""

    run: pd.DataFrame
    events: pd.DataFrame
    metrics: dict[str, Any]
    planner_name: str
    end_state: str
    abort_reason: str | None
    wall_time: float
    arm: ArmModel
    extra: dict[str, Any]


def run_options(cfg: ReproduceConfig) -> RunOptions:
    """The planner options of a run's ``[reproduce]`` table (the speed caps lifted when
    ``planner_speed_caps`` is false)."""
    on = cfg.planner_speed_caps
    return RunOptions(
        max_linear_speed=cfg.planner_max_linear_speed if on else math.inf,
        max_angular_speed=cfg.planner_max_angular_speed if on else math.inf,
        resume_gate=cfg.resume_gate,
        max_rate=cfg.planner_max_rate or None,
        offline_playback=cfg.offline_playback,
        offline_feedback_gain=cfg.offline_feedback_gain,
    )


def load_run_planner(
    request: RunRequest, demo: Trajectory, settings: ReproduceSettings
) -> tuple[Planner, str]:
    """Build the planner of the request through the registry; returns it and its run name.

    Raises
    ------
    ConfigError
        An unknown planner; a planner that runs model files without ``--model``, or with
        a model of another kind.
    DataError
        The model file (or, for the offline playback, the demo) cannot be used.
    """
    method = planners.get(request.planner)
    model = None
    if method.model_kinds:
        if request.model is None:
            raise ConfigError(f"--planner {request.planner} needs --model")
        model_file = load_model_file(request.model)
        if model_file.kind not in method.model_kinds:
            raise ConfigError(
                f"--planner {request.planner} needs a {' or '.join(method.model_kinds)} "
                f"file, --model {request.model} is a {model_file.kind} (fit it with "
                f"--method {request.planner})"
            )
        model = method.load(model_file, request.model)
    try:
        planner = method.planner(model, demo, run_options(settings.reproduce))
    except DataError as exc:
        if exc.path is not None:
            raise
        raise DataError(str(exc), request.model if model is not None else request.demo) from None
    if not planner.has_force:
        raise DataError(
            "the model holds no demonstrated force (eq. 13 needs one): fit it "
            "from demo 2, whose fx..tz are the contact wrench in {E}",
            request.model,
        )
    return planner, method.run_name(model)


#: Longest guarded move of the touch-off, m (backed off half of it from the first pose).
TOUCH_OFF_TRAVEL = 0.02


def _check_planned_steps(
    request: RunRequest,
    settings: ReproduceSettings,
    touch_off_speed: float,
    max_duration: float,
    duration: float,
    period: float,
) -> None:
    """Refuse a run of more than ``MAX_STEPS`` control periods before any is simulated.

    The planned periods are the scenario's settle, the touch-off's guarded move (when the
    run starts in contact with one) and the run's longest duration.

    Raises
    ------
    ConfigError
        Naming the durations, the period and the count.
    """
    settle = settings.scenario.settle_time
    touch = 0.0
    if touch_off_speed > 0 and settings.scenario.in_contact:
        touch = TOUCH_OFF_TRAVEL / touch_off_speed
    total = settle + touch + max_duration
    n_steps = steps_for(total, period)
    if n_steps > MAX_STEPS:
        raise ConfigError(
            f"a run of up to {total:g} s (settle_time {settle:g} s + touch-off {touch:g} s + "
            f"duration_factor x the demo's {duration:g} s + interactions + duration_margin) "
            f"at a control period of {period:g} s is {n_steps:,} periods, above the limit of "
            f"{MAX_STEPS:,}",
            request.pipeline,
        )


def _touch_off(
    cell: Any,
    start_p: np.ndarray,
    start_q: np.ndarray,
    speed: float,
    contact_force: float,
    period: float,
    request: RunRequest,
    max_travel: float = TOUCH_OFF_TRAVEL,
) -> np.ndarray:
    """The operator's guarded move before a run that starts in contact.

    From the demo's first pose, backed off ``max_travel / 2`` along the tool axis, the
    tool is jogged along +z_E at ``speed`` until the contact force read from S_out
    reaches ``contact_force``; returns the commanded position at that moment (the run's
    start). The cell is reset afterwards by the caller.

    Raises
    ------
    DataError
        If no contact is found within ``max_travel``.
    """
    z_axis = rotation_matrix(start_q)[:, 2]
    p = np.asarray(start_p, float) - 0.5 * max_travel * z_axis
    try:
        cell.reset(p, start_q)
        for _ in range(int(math.ceil(max_travel / (speed * period)))):
            state = cell.read()
            if float(contact_wrench(state, cell.tool)[2]) >= contact_force:
                return p
            p = p + speed * period * z_axis
            cell.command(p, start_q)
    except SimulationError as exc:
        raise DataError(
            f"touch-off at the demo's first pose failed ({exc})", request.demo
        ) from None
    raise DataError(
        f"touch-off found no contact within {1000 * max_travel:g} mm of the demo's first pose",
        request.demo,
    )


def start_pose(demo: Trajectory, scenario: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's start pose: the demo's first pose moved back along its tool axis by
    ``start_offset``, shifted by ``start_shift`` and turned by ``start_rotation`` (both in
    the first pose's tool axes)."""
    p0, q0 = demo.positions[0], demo.quaternions[0]
    r = rotation_matrix(q0)
    p = p0 - scenario.start_offset * r[:, 2] + r @ np.asarray(scenario.start_shift, float)
    q = quat_mul(q0, quat_from_rotvec(np.asarray(scenario.start_rotation, float)))
    return p, q / np.linalg.norm(q)


def _variations(
    request: RunRequest, settings: ReproduceSettings, cell_cfg: CellConfig, duration: float
) -> tuple[dict[str, float], list[InteractionSpec]]:
    specs = settings.scenario.interactions_for(duration)
    facts = {
        "noise_force": cell_cfg.noise_force,
        "noise_torque": cell_cfg.noise_torque,
        "friction": cell_cfg.friction,
    }
    if not request.vary:
        return facts, specs
    v = settings.reproduce.variations
    rng = np.random.default_rng([request.seed, 7919])
    k = 1.0 + v.noise_scale * rng.uniform(-1, 1)
    facts["noise_force"] *= k
    facts["noise_torque"] *= k
    facts["friction"] *= 1.0 + v.friction_scale * rng.uniform(-1, 1)
    varied = []
    for spec in specs:
        shift = v.timing_jitter * rng.uniform(-1, 1)
        scale = 1.0 + v.pull_scale * rng.uniform(-1, 1)
        varied.append(dataclasses.replace(spec, pull=tuple(scale * np.asarray(spec.pull))))
        facts_key = f"interaction_{len(varied)}"
        facts[f"{facts_key}_time_shift_s"] = shift
        facts[f"{facts_key}_pull_scale"] = scale
    return facts, varied


def pull_directions(
    specs: list[InteractionSpec], directions_deg: list[float], seed: int, facts: dict[str, Any]
) -> list[InteractionSpec]:
    """Turn each interaction's pull to an azimuth drawn from ``directions_deg`` (a
    ``[realism.operator]`` setting; 0 = ahead along +y of the tool, 180 = back, ±90 =
    sideways): the tangential length and the lift are kept. Empty: unchanged."""
    if not directions_deg:
        return specs
    rng = np.random.default_rng([seed, 7920])
    out = []
    for i, spec in enumerate(specs, start=1):
        az = float(directions_deg[int(rng.integers(len(directions_deg)))])
        x, y, z = spec.pull
        length = math.hypot(x, y)
        a = math.radians(az)
        out.append(dataclasses.replace(spec, pull=(length * math.sin(a), length * math.cos(a), z)))
        facts[f"interaction_{i}_azimuth_deg"] = az
    return out


def simulate(request: RunRequest, progress: Callable[[float], None] | None = None) -> RunOutcome:
    """Run one reproduction and compute its metrics (nothing is written).

    Raises
    ------
    ConfigError, DataError
        Bad pipeline, options or input files. A safety stop or a simulation error during
        the run does not raise: it ends the run, which is returned with ``end_state``
        ``"aborted"`` and the reason.
    """
    pipeline = load_checked_pipeline(request.pipeline)
    settings = load_reproduce_settings(pipeline, request.scenario)
    demo = read_trajectory(request.demo, kinds=("demo", "trajectory"), min_rows=3)
    check_demo_motion(demo, request.demo)
    planner, planner_name = load_run_planner(request, demo, settings)
    move = mold_move(pipeline, request.mold_pose)
    if move is not None:  # the taught task moves with the mold (T_new ∘ T_demo⁻¹)
        demo = moved_demo(demo, move)
        planner = MovedMoldPlanner(planner, move)
    period = request.control_period or settings.reproduce.control_period
    base_cfg = section(pipeline, "cell", CellConfig)
    try:
        cell_cfg = dataclasses.replace(base_cfg, control_period=float(period))
    except ValueError as exc:
        raise ConfigError(
            f"control period {period} s does not fit [cell].timestep {base_cfg.timestep} s ({exc})",
            request.pipeline,
        ) from None
    operator_cfg = section(pipeline, "operator", OperatorConfig)
    metric_settings = section(pipeline, "metrics", MetricSettings, required=False)
    bounds = task_strokes(planner, demo, metric_settings, request.demo)
    duration = float(demo.t[-1] - demo.t[0])
    varied, specs = _variations(request, settings, cell_cfg, duration)
    facts: dict[str, Any] = dict(varied)
    realism = realism_from_pipeline(pipeline)
    reaction = 0.0
    if realism is not None:
        specs = pull_directions(specs, realism.operator.directions_deg, request.seed, facts)
        reaction = realism.operator.reaction_time
    max_duration = (
        settings.reproduce.duration_factor * duration
        + sum(s.duration for s in specs)
        + settings.reproduce.duration_margin
    )
    touch_off = realism.operator.touch_off_speed if realism is not None else 0.0
    _check_planned_steps(request, settings, touch_off, max_duration, duration, float(period))
    cell, cell_facts = cell_for_run(
        pipeline, cell_cfg, seed=request.seed, mold_pose=request.mold_pose
    )
    facts.update(cell_facts)
    cell.set_noise(varied["noise_force"], varied["noise_torque"], seed=request.seed)
    cell.set_friction(varied["friction"])

    grab_times = [
        spec.at * duration + facts.get(f"interaction_{i + 1}_time_shift_s", 0.0)
        for i, spec in enumerate(specs)
    ]
    hand, script = make_hand(specs, grab_times, operator_cfg, reaction)
    cell.set_hand(hand if specs else None)
    start_p, start_q = start_pose(demo, settings.scenario)
    n_settle = int(round(settings.scenario.settle_time / float(period)))
    if (
        realism is not None
        and realism.operator.touch_off_speed > 0
        and settings.scenario.in_contact
    ):
        start_p = _touch_off(
            cell,
            start_p,
            start_q,
            realism.operator.touch_off_speed,
            settings.supervisor.contact_force,
            float(period),
            request,
        )
        facts["touch_off_mm"] = float(
            1000 * (start_p - demo.positions[0]) @ rotation_matrix(start_q)[:, 2]
        )
    try:
        # the settle ends at simulation time 0, where the run (and the hand's clock) starts
        cell.reset(start_p, start_q, time=-n_settle * float(period))
        for _ in range(n_settle):
            cell.command(start_p, start_q)
    except SimulationError as exc:
        sc = settings.scenario
        if sc.in_contact:  # the demo's own first pose
            raise DataError(
                f"the run starts at the demo's first pose, which the arm cannot take ({exc})",
                request.demo,
            ) from None
        # the same refusal as the first pose's (bad data, exit 1): the scenario's start is
        # relative to this demo's first pose, so another demo may start there
        raise DataError(
            f"the run starts start_offset {sc.start_offset} m back, start_shift "
            f"{list(sc.start_shift)} m and start_rotation {list(sc.start_rotation)} rad "
            f"from the demo's first pose ([scenarios.{request.scenario}] of "
            f"{request.pipeline}), which the arm cannot take ({exc})",
            request.demo,
        ) from None

    sp = settings.supervisor
    # the run starts in execute only where the tool presses on the surface: a demo whose
    # first pose is its approach above the surface starts in reach
    start_force = float(contact_wrench(cell.read(), cell.tool)[2])
    start_subtask = initial_subtask(start_force, sp)
    facts.update(start_contact_force_n=start_force, initial_subtask=start_subtask.label)
    limits = SpeedLimits(
        settings.reproduce.max_linear_speed,
        settings.reproduce.max_angular_speed,
        enabled=settings.reproduce.controller_speed_caps,
    )
    supervisor = Supervisor(
        sp,
        demo.positions[-1],
        max_duration,
        float(len(demo) - 1),
        start_subtask,
        path=demo.positions,
    )
    normal = NormalAxis(settings.reproduce.normal_axis, settings.reproduce.planner_approach_speed)
    controllers = EpisodeControllers(
        ContactMotion.from_params(settings.admittance_c, limits, normal_axis=normal),
        InteractionMotion.from_params(
            settings.interaction.admittance_for(
                planners.get(request.planner).own_interaction_gains
            ),
            limits,
            normal_axis=normal,
            deadband=(settings.interaction.deadband_force, settings.interaction.deadband_torque),
        ),
        supervisor,
    )
    recorder = ArmRecorder(cell.model, hand if specs else None)
    hand_wrench: list[np.ndarray] = []

    def hook(t: float, state: RobotState) -> None:
        recorder.record(cell.data)
        hand_wrench.append(cell.hand_wrench)

    # one throw-away step compiles a JIT planner outside the timed loop (reset restarts it)
    planner.reset(start_p, start_q)
    planner.step(start_p, start_q, float(period))
    log = run_episode(
        cell,
        planner,
        controllers,
        hook=hook,
        progress=progress,
        command_base=settings.reproduce.command_base,
        rebase_distance=settings.reproduce.rebase_distance,
        planner_input=settings.reproduce.planner_input,
    )
    # the last row has no command after it: repeat the last arm pose and hand wrench
    while len(recorder) < len(log):
        recorder.record(cell.data)
        hand_wrench.append(cell.hand_wrench)
    run_df = run_table(log, np.asarray(hand_wrench))
    for name, values in recorder.columns().items():
        run_df[name] = values
    events = run_events(log, script.events(until=float(run_df["t"].iloc[-1])))
    metrics = compute_run_metrics(run_df, events, demo, metric_settings, bounds)
    metrics.update(operator_metrics(run_df, script, demo, bounds))
    if bounds is not None:
        facts["stroke_bounds"] = [int(b) for b in bounds]
    end_reason = log.events[-1].reason if log.events and log.final_subtask in TERMINAL else None
    outcome = decide_outcome(
        log.final_subtask.label,
        end_reason,
        metrics,
        metric_settings,
        [g.t_grab for g in script.grabs],
    )
    metrics.update(outcome.as_metrics())
    metrics.update(
        end_state=log.final_subtask.label,
        subtask_transitions=len(log.events),
        control_period_s=float(period),
        step_time_median_s=float(np.median(run_df["step_time"])),
        step_time_max_s=float(np.max(run_df["step_time"])),
    )
    facts.update(
        grab_times_s=grab_times,
        start_offset_m=settings.scenario.start_offset,
        hold_times_s=[sp.hold_time for sp in specs],
        pull_times_s=[sp.pull_time for sp in specs],
    )
    if move is not None and request.mold_pose is not None:
        facts["mold_pose"] = mold_pose_facts(pipeline, request.mold_pose, move)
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
    return RunOutcome(
        run_df,
        events,
        metrics,
        planner_name,
        log.final_subtask.label,
        log.abort_reason,
        log.wall_time,
        recorder.model,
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
