"""The contact task as a library call (dm_control's Task beside its Physics).

:func:`plan_task` draws a run's scenario from a seed; :func:`run_task` runs it on a robot
with a planner and measures it against the demo. The settings are the pipeline's tables
(:mod:`posedyn_cli.task.config`), the scenario's set-up is :mod:`posedyn_cli.task.scenario`
and the simulated operator's hand :mod:`posedyn_cli.task.hand`. The stages (``posedyn
reproduce``) read files, call these and write the run directory.
"""

from __future__ import annotations

from posedyn_cli.task.contact_task import (
    SimulatedRobot,
    TaskPlan,
    TaskResult,
    TaskSettings,
    plan_task,
    run_task,
)
from posedyn_cli.task.setup import load_task_settings, simulated_cell

__all__ = [
    "SimulatedRobot",
    "TaskPlan",
    "TaskResult",
    "TaskSettings",
    "load_task_settings",
    "plan_task",
    "run_task",
    "simulated_cell",
]
