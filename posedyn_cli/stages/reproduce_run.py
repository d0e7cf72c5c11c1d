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

import pandas as pd

from posedyn_cli import planners
from posedyn_cli.config import PipelineFile, section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.arm import ArmModel
from posedyn_cli.interfaces.planner import MAX_STEPS, Planner, steps_for
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.learning.models import load_model_file
from posedyn_cli.learning.refixture import MovedMoldPlanner
from posedyn_cli.learning.settings import DSFitTable, PoseDSSettings
from posedyn_cli.planners import RunOptions
from posedyn_cli.sim.arm_record import ArmRecorder
from posedyn_cli.stages.demo_checks import check_demo_motion
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.refixture import MoldPose, mold_move, mold_pose_facts, moved_demo
from posedyn_cli.task.config import (
    ReproduceConfig,
    ReproduceSettings,
)
from posedyn_cli.task.contact_task import plan_task, run_task, task_strokes
from posedyn_cli.task.scenario import TOUCH_OFF_TRAVEL
from posedyn_cli.task.setup import simulated_cell, task_settings_of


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
        Overrides ``[cell].control_period``.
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
        force_lookup=cfg.force_lookup,
    )


def fit_form_warning(pipeline: PipelineFile, planner: Planner) -> str | None:
    """One line when the DS model was fitted in another form than the pipeline's ``[fit]``
    table names (its defaults when the file has none), else None.

    A model of ``fit`` without ``--pipeline`` run under ``pipelines/paper.toml`` would
    otherwise measure the project's DS under the paper's name; the run goes on, warned.
    """
    node: Any = planner
    while getattr(node, "model", None) is None and getattr(node, "inner", None) is not None:
        node = node.inner
    settings = getattr(getattr(node, "model", None), "settings", None)
    if not isinstance(settings, PoseDSSettings):
        return None
    diff = section(pipeline, "fit", DSFitTable, required=False).differences(settings)
    if not diff:
        return None
    return (
        "the DS model's form differs from the pipeline's [fit] table ("
        + "; ".join(diff)
        + "): refit it with posedyn fit --pipeline"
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


def simulate(request: RunRequest, progress: Callable[[float], None] | None = None) -> RunOutcome:
    """Run one reproduction in the MuJoCo cell and compute its metrics (nothing is written).

    Reads the request's files, builds the planner (:mod:`posedyn_cli.planners`) and the
    cell, and runs the contact task (:func:`posedyn_cli.task.run_task`).

    Raises
    ------
    ConfigError, DataError
        Bad pipeline, options or input files. A safety stop or a simulation error during
        the run does not raise: it ends the run, which is returned with ``end_state``
        ``"aborted"`` and the reason.
    """
    pipeline = load_checked_pipeline(request.pipeline)
    task = task_settings_of(pipeline, request.scenario, request.control_period)
    settings = task.reproduce
    demo = read_trajectory(request.demo, kinds=("demo", "trajectory"), min_rows=3)
    check_demo_motion(demo, request.demo)
    planner, planner_name = load_run_planner(request, demo, settings)
    move = mold_move(pipeline, request.mold_pose)
    if move is not None:  # the taught task moves with the mold (T_new ∘ T_demo⁻¹)
        demo = moved_demo(demo, move)
        planner = MovedMoldPlanner(planner, move)
    task = dataclasses.replace(
        task, strokes=task_strokes(planner, demo, task.metrics, request.demo)
    )
    plan = plan_task(task, demo, request.seed, request.vary)
    duration = float(demo.t[-1] - demo.t[0])
    _check_planned_steps(
        request, settings, task.touch_off_speed, plan.max_duration, duration, task.period
    )
    cell, cell_facts = simulated_cell(pipeline, task, request.seed, request.mold_pose)
    recorder = ArmRecorder(cell.model, plan.hand if plan.specs else None)
    result = run_task(
        cell,
        planner,
        demo,
        task,
        plan,
        seed=request.seed,
        own_interaction_gains=planners.get(request.planner).own_interaction_gains,
        facts=cell_facts,
        hook=lambda t, state: recorder.record(cell.data),
        progress=progress,
        source=request.demo,
    )
    # the last row has no command after it: repeat the last arm pose
    while len(recorder) < len(result.run):
        recorder.record(cell.data)
    run_df = result.run
    for name, values in recorder.columns().items():
        run_df[name] = values
    facts = result.facts
    form = fit_form_warning(pipeline, planner)
    if form is not None:
        facts["warnings"] = [*facts.get("warnings", []), form]
    if move is not None and request.mold_pose is not None:
        facts["mold_pose"] = mold_pose_facts(pipeline, request.mold_pose, move)
    return RunOutcome(
        run_df,
        result.events,
        result.metrics,
        planner_name,
        result.end_state,
        result.abort_reason,
        result.wall_time,
        recorder.model,
        facts,
    )
