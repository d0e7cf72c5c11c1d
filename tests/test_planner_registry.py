"""The planner registry (:mod:`posedyn_cli.planners`): one surface for every planner.

A toy planner added through the registry alone (no other module changed) is a
``--planner`` choice, and ``reproduce`` runs the contact task with it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from posedyn_cli import planners
from posedyn_cli.cli import cli
from posedyn_cli.errors import ConfigError
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.planners import RunOptions

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"
PIPELINE = REPO / "pipelines" / "layup.toml"


def test_the_built_in_methods():
    assert planners.names()[:3] == ("ds", "dmp", "offline")
    assert planners.fitting_names() == ("ds", "dmp")
    assert planners.for_model_kind("model-strokes").name == "ds"
    assert planners.for_model_kind("model-dmp").name == "dmp"
    with pytest.raises(ConfigError, match="--planner must be one of ds, dmp, offline"):
        planners.get("nope")
    with pytest.raises(ConfigError, match="no planner runs a model-x model file"):
        planners.for_model_kind("model-x")
    with pytest.raises(ValueError, match="registered already"):
        planners.register(planners.get("ds"))
    with pytest.raises(ValueError, match="built in"):
        planners.unregister("dmp")


def test_every_built_in_method_fits_and_steps_through_the_same_surface():
    demo = read_trajectory(DEMO)
    options = RunOptions(max_linear_speed=0.1, max_angular_speed=0.5)
    for name in planners.names():
        method = planners.get(name)
        model = method.fit(demo, method.fit_settings())
        planner = method.planner(model, demo, options)
        p, q = demo.positions[0], demo.quaternions[0]
        planner.reset(p, q)
        step = planner.step(p, q, 0.02)
        assert isinstance(step, PlannerStep) and np.all(np.isfinite(step.position))
        assert planner.has_force and planner.desired_force(0.0) > 0
        assert method.run_name(model).startswith(name)


class _Playback:
    """The toy: the demo's next sample each period, reached by a proportional step."""

    name = "toy"

    def __init__(self, demo: Trajectory, options: RunOptions) -> None:
        self.p = demo.positions
        self.q = demo.quaternions
        self.fz = demo.data["fz"].to_numpy()
        self.cap = options.max_linear_speed
        self.k = 0

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        self.k = 0

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        self.k = min(self.k + 1, len(self.p) - 1)
        v = (self.p[self.k] - np.asarray(position)) / dt
        speed = float(np.linalg.norm(v))
        if speed > self.cap:
            v *= self.cap / speed
        done = self.k == len(self.p) - 1 and float(np.linalg.norm(self.p[-1] - position)) < 3e-3
        return PlannerStep(v, np.zeros(3), position + v * dt, self.q[self.k], float(self.k), done)

    @property
    def has_force(self) -> bool:
        return True

    def desired_force(self, demo_index: float) -> float:
        return float(self.fz[min(int(round(demo_index)), len(self.fz) - 1)])


class _ToyMethod(planners.NothingToPrepare):
    name = "toy"
    model_kinds: tuple[str, ...] = ()
    own_interaction_gains = False
    fit_options: tuple[str, ...] = ()
    error_kind = "reproduction"
    distinct_end = False

    def fit(self, demo: Trajectory, settings: Any = None, path: Any = None) -> Trajectory:
        return demo

    def load(self, model_file: Any, path: Any = None) -> Any:
        raise ConfigError("the toy has no model file")

    def planner(self, model: Any, demo: Trajectory, options: RunOptions) -> _Playback:
        return _Playback(demo, options)

    def run_name(self, model: Any) -> str:
        return self.name


@pytest.fixture
def toy():
    method = planners.register(_ToyMethod())
    try:
        yield method
    finally:
        planners.unregister("toy")


def test_a_toy_planner_added_through_the_registry_reproduces(toy, tmp_path):
    out = tmp_path / "run"
    args = ["reproduce", "--pipeline", str(PIPELINE), "--demo", str(DEMO), "--planner", "toy"]
    res = CliRunner().invoke(cli, [*args, "--scenario", "nominal", "--no-progress", "-o", str(out)])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["planner"] == "toy"
    assert m["outcome"] == "completed", m["outcome_reason"]
    assert m["coverage"] >= 0.9 and m["position_rmse_m"] < 2e-3
    assert math.isfinite(m["force_rmse_n"])
    assert {p.name for p in out.iterdir()} >= {"run.parquet", "events.parquet", "run.rrd"}


def test_an_unregistered_planner_is_a_usage_error(tmp_path):
    args = ["reproduce", "--pipeline", str(PIPELINE), "--demo", str(DEMO), "--planner", "toy"]
    res = CliRunner().invoke(cli, [*args, "--scenario", "nominal", "-o", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "'toy' is not one of 'ds', 'dmp', 'offline'" in res.output
