"""The task's objects from a pipeline file: its settings and the simulated cell it runs in.

::

    from posedyn_cli.task import load_task_settings, plan_task, run_task, simulated_cell
    settings = load_task_settings("pipelines/layup.toml", "interaction")
    cell = simulated_cell("pipelines/layup.toml", settings, seed=3)
    plan = plan_task(settings, demo, seed=3)
    result = run_task(cell, planner, demo, settings, plan, seed=3)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from posedyn_cli.config import PipelineFile, load_pipeline, section
from posedyn_cli.errors import ConfigError
from posedyn_cli.metrics import MetricSettings
from posedyn_cli.sim.config import CellConfig, OperatorConfig
from posedyn_cli.sim.setup import cell_for_run, realism_from_pipeline
from posedyn_cli.task.config import ReproduceConfig, load_reproduce_settings
from posedyn_cli.task.contact_task import TaskSettings

__all__ = ["cell_config", "load_task_settings", "run_period", "simulated_cell", "task_settings_of"]


def cell_config(pipeline: Any, period: float, source: str | Path | None = None) -> CellConfig:
    """``[cell]`` with the run's control period (ConfigError if the period does not fit
    the physics step)."""
    base = section(pipeline, "cell", CellConfig)
    try:
        return dataclasses.replace(base, control_period=float(period))
    except ValueError as exc:
        raise ConfigError(
            f"control period {period} s does not fit [cell].timestep {base.timestep} s ({exc})",
            source,
        ) from None


def run_period(
    reproduce: ReproduceConfig,
    cell: CellConfig,
    override: float | None = None,
    source: str | Path | None = None,
) -> float:
    """The run's control period, s: ``override`` (``--control-period``) if given, else
    ``[cell].control_period``, the pipeline's one period (the demos are recorded and the
    runs are controlled at it).

    Raises
    ------
    ConfigError
        ``[reproduce] control_period`` (the older place of the key) given and not the same
        as ``[cell]``'s: the two would contradict each other.
    """
    if override:
        return float(override)
    older = reproduce.control_period
    if older is not None and older != cell.control_period:
        raise ConfigError(
            f"[reproduce] control_period = {older:g} s and [cell] control_period = "
            f"{cell.control_period:g} s: a pipeline has one control period, [cell] "
            "control_period (the demos are recorded and the runs are controlled at it); "
            "remove [reproduce] control_period, or run at another period with "
            "--control-period",
            source,
        )
    return float(cell.control_period)


def load_task_settings(
    pipeline_path: str | Path, scenario: str, control_period: float | None = None
) -> TaskSettings:
    """The :class:`TaskSettings` of a pipeline file's scenario.

    Parameters
    ----------
    pipeline_path : path-like
        A pipeline TOML.
    scenario : str
        A ``[scenarios.NAME]`` table.
    control_period : float, optional
        Overrides ``[cell].control_period``, s.

    Raises
    ------
    ConfigError
        A bad table, key or scenario name.
    """
    return task_settings_of(load_pipeline(pipeline_path), scenario, control_period)


def task_settings_of(
    pipeline: PipelineFile, scenario: str, control_period: float | None = None
) -> TaskSettings:
    """The :class:`TaskSettings` of a loaded pipeline's scenario (see
    :func:`load_task_settings`)."""
    settings = load_reproduce_settings(pipeline, scenario)
    base = section(pipeline, "cell", CellConfig)
    period = run_period(settings.reproduce, base, control_period, pipeline.path)
    cell = cell_config(pipeline, period, pipeline.path)
    realism = realism_from_pipeline(pipeline)
    op = realism.operator if realism is not None else None
    return TaskSettings(
        reproduce=settings,
        operator=section(pipeline, "operator", OperatorConfig),
        period=period,
        metrics=section(pipeline, "metrics", MetricSettings, required=False),
        reaction_time=op.reaction_time if op is not None else 0.0,
        touch_off_speed=op.touch_off_speed if op is not None else 0.0,
        pull_azimuths_deg=tuple(op.directions_deg) if op is not None else (),
        scenario_name=scenario,
        pipeline=pipeline.path,
        noise=(cell.noise_force, cell.noise_torque),
        friction=cell.friction,
    )


def simulated_cell(
    pipeline: str | Path | PipelineFile,
    settings: TaskSettings,
    seed: int = 0,
    mold_pose: Any = None,
) -> tuple[Any, dict[str, float]]:
    """The MuJoCo cell of a pipeline at the settings' control period (the realistic cell
    with a ``[realism]`` table) and the facts of its calibration draw.

    Raises
    ------
    ConfigError, DataError
        A bad ``[cell]``/``[mold]`` table or an unusable mold STL.
    """
    if not isinstance(pipeline, PipelineFile):
        pipeline = load_pipeline(pipeline)
    cfg = cell_config(pipeline, settings.period, pipeline.path)
    return cell_for_run(pipeline, cfg, seed=seed, mold_pose=mold_pose)
