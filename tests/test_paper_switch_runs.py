"""The run-time switches of docs/paper-mode.md reach a run in the cell (issue 20, item 5).

On the short demo of ``reproduce_fixtures``: eq. 13 by the nearest demo position
(``[reproduce] force_lookup = "nearest"``) commands, in every period, α times the demo force
of the sample nearest the tool; the interaction rules on F_in alone (``[supervisor]
interaction_wrench = "inner"``) see the contact force too, and the run differs from one on
the operator's wrench. The fit-time switches are checked without the cell
(``test_paper_switches.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from reproduce_fixtures import make_demo, make_models, make_pipeline

from posedyn_cli.cli import cli
from posedyn_cli.learning.models import load_model
from posedyn_cli.learning.nearest_force import nearest_sample

PULL = """
[scenarios.test-pull]
description = "one pull off the mold mid-task"
start_offset = 0.0

[[scenarios.test-pull.interactions]]
at = 0.3
pull = [0.0, -0.03, -0.05]
pull_time = 0.5
hold_time = 0.8
"""


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("switch-runs")
    pipeline = make_pipeline(out / "pipeline.toml", PULL)
    demo = make_demo(out, pipeline)
    ds, _ = make_models(demo, out)
    return {"dir": out, "pipeline": pipeline, "demo": demo, "ds": ds}


def _with(data: dict[str, Path], name: str, table: str, line: str) -> Path:
    """The test pipeline with ``line`` added at the top of ``[table]``."""
    text = data["pipeline"].read_text()
    head = f"[{table}]\n"
    assert text.count(head) == 1
    path = data["dir"] / name
    path.write_text(text.replace(head, head + line + "\n"))
    return path


def _run(data: dict[str, Path], pipeline: Path, scenario: str, out: Path) -> pd.DataFrame:
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(pipeline),
            "--demo",
            str(data["demo"]),
            "--model",
            str(data["ds"]),
            "--planner",
            "ds",
            "--scenario",
            scenario,
            "-o",
            str(out),
            "--no-progress",
            "--allow-aborted",
        ],
    )
    assert res.exit_code == 0, res.output
    return pd.read_parquet(out / "run.parquet")


def test_eq_13_by_the_nearest_demo_position_reaches_the_run(data, tmp_path) -> None:
    nearest = _with(data, "nearest.toml", "reproduce", 'force_lookup = "nearest"')
    near = _run(data, nearest, "nominal", tmp_path / "near")
    m = json.loads((tmp_path / "near" / "metrics.json").read_text())
    assert m["completed"], m.get("abort_reason")
    force = load_model(data["ds"]).force.values
    demo = pd.read_parquet(data["demo"])[["x", "y", "z"]].to_numpy()
    pos = near[["x", "y", "z"]].to_numpy()
    execute = near["subtask"].to_numpy() == 2  # α = 1, no reach floor
    assert execute.sum() > 100
    expected = np.array([force[nearest_sample(demo, p)] for p in pos])
    # the planner is stepped from the measured pose, the force looked up where it is
    np.testing.assert_allclose(near["fd"].to_numpy()[execute], expected[execute], rtol=1e-12)
    # on the path the nearest sample is the planner's own; pulled off it, they part
    own = _run(data, data["pipeline"], "test-pull", tmp_path / "own-pull")
    near = _run(data, nearest, "test-pull", tmp_path / "near-pull")
    n = min(len(own), len(near))
    assert not np.array_equal(own["fd"].to_numpy()[:n], near["fd"].to_numpy()[:n])


def test_a_model_of_another_form_than_the_fit_table_is_run_with_a_warning(data, tmp_path) -> None:
    printed = data["dir"] / "printed-p.toml"
    printed.write_text(data["pipeline"].read_text() + "\n[fit]\np_ratio = 1.0\nstart_pin = false\n")
    out = tmp_path / "run"
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(printed),
            "--demo",
            str(data["demo"]),
            "--model",
            str(data["ds"]),
            "--planner",
            "ds",
            "--scenario",
            "nominal",
            "-o",
            str(out),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if "warning:" in ln)
    assert "p_ratio: 20.0 in the model, 1.0 in [fit]" in line
    assert "start_pin: True in the model, False in [fit]" in line
    assert "orientation_maps" not in line
    # the same model under the pipeline it was fitted for: no warning
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(data["pipeline"]),
            "--demo",
            str(data["demo"]),
            "--model",
            str(data["ds"]),
            "--planner",
            "ds",
            "--scenario",
            "nominal",
            "-o",
            str(tmp_path / "same"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0 and "warning:" not in res.output, res.output


def test_the_interaction_rules_on_f_in_reach_the_run(data, tmp_path) -> None:
    text = data["pipeline"].read_text()
    assert text.count('interaction_wrench = "operator"') == 1
    inner = data["dir"] / "inner.toml"
    inner.write_text(
        text.replace('interaction_wrench = "operator"', 'interaction_wrench = "inner"')
    )
    op = _run(data, data["pipeline"], "test-pull", tmp_path / "op")
    f_in = _run(data, inner, "test-pull", tmp_path / "in")
    n = min(len(op), len(f_in))
    assert len(op) != len(f_in) or not np.array_equal(
        op["subtask"].to_numpy()[:n], f_in["subtask"].to_numpy()[:n]
    )
