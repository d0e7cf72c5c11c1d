"""A stroke model (``fit --strokes``) runs in the cell through ``reproduce --planner ds``.

The shipped demo 2 split by hand into three strokes: the sequence of pose DSs, each
converging to the next stroke's start, reproduces the task as the single DS does, nominal
and under the operator's interaction (resuming the stroke it was on).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"
PIPELINE = REPO / "pipelines" / "layup.toml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stroke_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("strokes") / "strokes.npz"
    res = CliRunner().invoke(cli, ["fit", str(DEMO), "--strokes", "3,6", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "strokes: 3" in res.output
    return out


@pytest.mark.parametrize("scenario", ["nominal", "interaction"])
def test_a_stroke_model_completes_the_task_in_the_cell(stroke_model, tmp_path, scenario) -> None:
    out = tmp_path / "run"
    args = ["reproduce", "--pipeline", str(PIPELINE), "--demo", str(DEMO), "--model"]
    args += [str(stroke_model), "--planner", "ds", "--scenario", scenario, "--no-progress"]
    res = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["outcome"] == "completed", m["outcome_reason"]
    assert m["coverage"] >= 0.9 and m["position_rmse_m"] < 2e-3
    if scenario == "interaction":
        assert m["n_interactions"] == 2 and m["resume_distance_max_m"] < 5e-3


def test_the_dmp_planner_refuses_a_stroke_model(stroke_model, tmp_path) -> None:
    args = ["reproduce", "--pipeline", str(PIPELINE), "--demo", str(DEMO), "--model"]
    args += [str(stroke_model), "--planner", "dmp", "--scenario", "nominal", "--no-progress"]
    res = CliRunner().invoke(cli, [*args, "-o", str(tmp_path / "run")])
    assert res.exit_code == 2 and "model-strokes" in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "run").exists()
