"""The contact task as a library call (:mod:`posedyn_cli.task`): objects in, the run out.

The same run built from objects (a planner from the registry, the cell, the settings) and
by the ``reproduce`` stage from files gives the same table, events and metrics, bit for bit.
A robot that is not simulated runs the nominal task; a simulated operator is refused for it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import posedyn_cli as posedyn
from posedyn_cli.errors import ConfigError
from posedyn_cli.stages.reproduce_run import RunRequest, simulate

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"
PIPELINE = REPO / "pipelines" / "layup.toml"


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    demo = posedyn.read_trajectory(DEMO)
    ds = posedyn.planners.get("ds")
    return ds.fit(demo, ds.fit_settings()).save(tmp_path_factory.mktemp("m") / "ds.npz")


def _by_objects(scenario: str, seed: int, vary: bool, model_file: Path) -> posedyn.TaskResult:
    demo = posedyn.read_trajectory(DEMO)
    method = posedyn.planners.get("ds")
    from posedyn_cli.learning.models import load_model_file
    from posedyn_cli.stages.reproduce_run import run_options

    settings = posedyn.load_task_settings(PIPELINE, scenario)
    model = method.load(load_model_file(model_file), model_file)
    planner = method.planner(model, demo, run_options(settings.reproduce.reproduce))
    cell, facts = posedyn.simulated_cell(PIPELINE, settings, seed=seed)
    plan = posedyn.plan_task(settings, demo, seed=seed, vary=vary)
    return posedyn.run_task(cell, planner, demo, settings, plan, seed=seed, facts=facts)


@pytest.mark.parametrize(("scenario", "vary"), [("nominal", False), ("interaction", True)])
def test_the_library_call_is_the_stage_bit_for_bit(model_file, scenario, vary):
    seed = 4
    mine = _by_objects(scenario, seed, vary, model_file)
    stage = simulate(RunRequest(PIPELINE, DEMO, model_file, "ds", scenario, seed, vary))
    columns = [c for c in mine.run.columns if c != "step_time"]
    pd.testing.assert_frame_equal(mine.run[columns], stage.run[columns], check_exact=True)
    pd.testing.assert_frame_equal(mine.events, stage.events, check_exact=True)
    keys = set(mine.metrics) - {"step_time_median_s", "step_time_max_s"}
    assert {k: mine.metrics[k] for k in keys} == {k: stage.metrics[k] for k in keys}
    assert mine.end_state == stage.end_state == "done"
    assert mine.metrics["outcome"] == "completed"


class _StiffArm:
    """A robot that is not simulated: it goes exactly where it is told, and reads a
    constant 10 N press on the tool (no hand, no noise, no friction to set)."""

    def __init__(self, cell) -> None:
        self.tool = cell.tool
        self.control_period = cell.control_period
        self._cell = cell

    def read(self):
        return self._cell.read()

    def command(self, position, quaternion):
        self._cell.command(position, quaternion)


def test_a_robot_that_is_not_simulated(model_file):
    demo = posedyn.read_trajectory(DEMO)
    settings = posedyn.load_task_settings(PIPELINE, "interaction")
    cell, _ = posedyn.simulated_cell(PIPELINE, settings)
    arm = _StiffArm(cell)
    assert not isinstance(arm, posedyn.task.SimulatedRobot)
    assert isinstance(cell, posedyn.task.SimulatedRobot)
    planner = posedyn.load_planner(model_file)
    plan = posedyn.plan_task(settings, demo)
    with pytest.raises(ConfigError, match="simulated operator's interactions"):
        posedyn.run_task(arm, planner, demo, settings, plan)
    # nominal: the arm was put at the start by its owner (here: the cell's reset)
    settings = posedyn.load_task_settings(PIPELINE, "nominal")
    plan = posedyn.plan_task(settings, demo)
    cell.reset(demo.positions[0], demo.quaternions[0])
    for _ in range(int(round(settings.reproduce.scenario.settle_time / settings.period))):
        cell.command(demo.positions[0], demo.quaternions[0])
    result = posedyn.run_task(arm, planner, demo, settings, plan)
    assert result.end_state == "done" and result.metrics["coverage"] > 0.9
    assert np.all(result.run["hand_fx"] == 0.0)
