"""posedyn: learn a pose dynamical system for contact tasks from a human demonstration.

The library's public names, importable from the package itself; each is loaded on first
use, so ``import posedyn_cli`` stays cheap (numpy, numba and the learners load when a name
is touched)::

    import posedyn_cli as posedyn
    demo = posedyn.read_trajectory("datasets/demos/layup-demo2.parquet")
    model = posedyn.fit_pose_ds(demo.t, demo.positions, demo.quaternions)
    ro = posedyn.rollout(model.planner(), demo.positions[0], demo.quaternions[0], dt=0.02)
    print(ro.done, ro.positions[-1] - model.x_end)

Read/write trajectories (:func:`read_trajectory`, :func:`write_trajectory`,
:class:`Trajectory`), fit a pose DS (:func:`fit_pose_ds`, :class:`PoseDSSettings`) or the DMP
baseline (:func:`fit_dmp`), load a model file (:func:`load_model`, :func:`load_planner`), step
a planner (``planner.step(position, quaternion, dt)`` → :class:`PlannerStep`) and roll it out
(:func:`rollout`, :class:`Perturbation`). A demo of many strokes (back and forth, a loop):
:func:`assess_demo` says why one DS cannot follow it, :func:`split_strokes` cuts it,
:func:`fit_strokes` fits one DS per stroke (:class:`StrokeModel`, whose ``.planner()`` is a
:class:`StrokePlanner` on the same step interface). Every planner is reached through one
registry (:mod:`posedyn_cli.planners`: ``planners.get("ds").fit(demo)``). The contact task
runs as a library call (:func:`load_task_settings`, :func:`simulated_cell`,
:func:`plan_task`, :func:`run_task` → :class:`TaskResult`: the run's table, events and
metrics). The command line (``posedyn``) is built on the same functions.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

#: Public name → the module that defines it.
_EXPORTS = {
    "Trajectory": "posedyn_cli.io.trajectory",
    "read_trajectory": "posedyn_cli.io.trajectory",
    "write_trajectory": "posedyn_cli.io.trajectory",
    "pose_frame": "posedyn_cli.io.trajectory",
    "FitSettings": "posedyn_cli.learning.settings",
    "PoseDSSettings": "posedyn_cli.learning.settings",
    "DmpSettings": "posedyn_cli.learning.settings",
    "PoseDSModel": "posedyn_cli.learning.pose_ds",
    "fit_pose_ds": "posedyn_cli.learning.pose_ds",
    "fit_dmp": "posedyn_cli.learning.dmp_fit",
    "load_model": "posedyn_cli.learning.models",
    "load_planner": "posedyn_cli.learning.models",
    "Planner": "posedyn_cli.interfaces.planner",
    "PlannerStep": "posedyn_cli.interfaces.planner",
    "Perturbation": "posedyn_cli.learning.rollout",
    "Rollout": "posedyn_cli.learning.rollout",
    "rollout": "posedyn_cli.learning.rollout",
    "split_strokes": "posedyn_cli.learning.strokes",
    "assess_demo": "posedyn_cli.learning.strokes",
    "StrokeModel": "posedyn_cli.learning.stroke_ds",
    "StrokePlanner": "posedyn_cli.learning.stroke_ds",
    "fit_strokes": "posedyn_cli.learning.stroke_ds",
    "TaskSettings": "posedyn_cli.task",
    "TaskPlan": "posedyn_cli.task",
    "TaskResult": "posedyn_cli.task",
    "load_task_settings": "posedyn_cli.task",
    "simulated_cell": "posedyn_cli.task",
    "plan_task": "posedyn_cli.task",
    "run_task": "posedyn_cli.task",
    "planners": "posedyn_cli.planners",
}

#: Public names that are subpackages themselves.
_SUBMODULES = frozenset({"planners"})

__all__ = [
    "DmpSettings",
    "FitSettings",
    "Perturbation",
    "Planner",
    "PlannerStep",
    "PoseDSModel",
    "PoseDSSettings",
    "Rollout",
    "StrokeModel",
    "StrokePlanner",
    "TaskPlan",
    "TaskResult",
    "TaskSettings",
    "Trajectory",
    "__version__",
    "assess_demo",
    "fit_dmp",
    "fit_pose_ds",
    "fit_strokes",
    "load_model",
    "load_planner",
    "load_task_settings",
    "plan_task",
    "planners",
    "pose_frame",
    "read_trajectory",
    "rollout",
    "run_task",
    "simulated_cell",
    "split_strokes",
    "write_trajectory",
]

if TYPE_CHECKING:
    from posedyn_cli import planners
    from posedyn_cli.interfaces.planner import Planner, PlannerStep
    from posedyn_cli.io.trajectory import Trajectory, pose_frame, read_trajectory, write_trajectory
    from posedyn_cli.learning.dmp_fit import fit_dmp
    from posedyn_cli.learning.models import load_model, load_planner
    from posedyn_cli.learning.pose_ds import PoseDSModel, fit_pose_ds
    from posedyn_cli.learning.rollout import Perturbation, Rollout, rollout
    from posedyn_cli.learning.settings import DmpSettings, FitSettings, PoseDSSettings
    from posedyn_cli.learning.stroke_ds import StrokeModel, StrokePlanner, fit_strokes
    from posedyn_cli.learning.strokes import assess_demo, split_strokes
    from posedyn_cli.task import (
        TaskPlan,
        TaskResult,
        TaskSettings,
        load_task_settings,
        plan_task,
        run_task,
        simulated_cell,
    )


def __getattr__(name: str) -> Any:
    value: Any
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("posedyn")
        except PackageNotFoundError:  # running from a source tree without installation
            value = "0.0.0+unknown"
    elif name in _EXPORTS:
        module = import_module(_EXPORTS[name])
        value = module if name in _SUBMODULES else getattr(module, name)
    else:
        raise AttributeError(f"module 'posedyn_cli' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
