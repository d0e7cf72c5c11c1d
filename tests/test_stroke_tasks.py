"""A task of many strokes in the cell, end to end: the zig-zag layup of pipelines/zigzag.toml.

Four 18 cm passes, each 6 mm over from the last (the tool's footprint is 10 mm), demonstrated
in the cell; ``fit --strokes auto`` splits demo 2 at the three reversals. What it must show
(docs/strokes.md): the single DS fit warns; the stroke model's plan follows the demo path
within 2 mm RMS over at least 95 % of its length; in the cell, under the operator's two
interactions, the DS completes with coverage of at least 95 %, recontacts on the stroke the
hand interrupted, near the release, nearer than the DMP; ``run.parquet``, the events and
the Rerun file carry the stroke index.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.learning.models import load_model
from posedyn_cli.metrics import DemoPath, StrokedPath
from posedyn_cli.viz.rerun_log import read_rrd_summary

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "zigzag.toml"

pytestmark = pytest.mark.slow


def _ok(args: list[str]) -> str:
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    return res.output + (res.stderr or "")


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("zigzag")
    f = {n: d / n for n in ("demo1.parquet", "reference.parquet", "demo2.parquet")}
    _ok(
        [
            "demo-record",
            "--pipeline",
            str(PIPELINE),
            "--stage",
            "1",
            "--seed",
            "1",
            "-o",
            str(f["demo1.parquet"]),
        ]
    )
    _ok(
        [
            "normals",
            str(f["demo1.parquet"]),
            "--pipeline",
            str(PIPELINE),
            "-o",
            str(f["reference.parquet"]),
        ]
    )
    _ok(
        [
            "demo-record", "--pipeline", str(PIPELINE), "--stage", "2", "--seed", "1",
            "--reference", str(f["reference.parquet"]), "-o", str(f["demo2.parquet"]),
        ]
    )  # fmt: skip
    f["strokes"] = d / "model-strokes.npz"
    f["single"] = d / "model-single.npz"
    f["dmp"] = d / "model-dmp.npz"
    f["fit_strokes"] = d / "fit-strokes.txt"
    f["fit_single"] = d / "fit-single.txt"
    demo2 = str(f["demo2.parquet"])
    f["fit_strokes"].write_text(_ok(["fit", demo2, "--strokes", "auto", "-o", str(f["strokes"])]))
    f["fit_single"].write_text(_ok(["fit", demo2, "-o", str(f["single"])]))
    _ok(["fit", demo2, "--method", "dmp", "-o", str(f["dmp"])])
    f["dir"] = d
    return f


def test_the_single_ds_warns_and_the_split_finds_the_passes(chain):
    assert "reverses 3 times along the surface" in chain["fit_single"].read_text()
    assert "use --strokes auto" in chain["fit_single"].read_text()
    assert "strokes: 4" in chain["fit_strokes"].read_text()


def test_the_stroke_models_plan_follows_the_demo(chain):
    out = chain["dir"] / "plan.parquet"
    _ok(["plan", str(chain["strokes"]), "-o", str(out)])
    plan = pd.read_parquet(out)
    demo = read_trajectory(chain["demo2.parquet"])
    path = DemoPath.from_trajectory(demo)
    p = plan[["x", "y", "z"]].to_numpy()
    # measured on the stroke the planner is on (the passes are 6 mm apart)
    stroked = StrokedPath(path, load_model(chain["strokes"]).bounds)
    dist = stroked.project(p, plan["stroke"].to_numpy(np.int64)).distance
    rms = float(np.sqrt(np.mean(dist**2)))
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) / path.length
    print(f"zig-zag plan: {1e3 * rms:.3f} mm RMS, {100 * length:.1f} % of the demo's length")
    assert rms <= 2e-3 and length >= 0.95
    assert sorted(set(plan["stroke"])) == [0, 1, 2, 3]


@pytest.fixture(scope="module")
def interaction_runs(chain):
    runs = {}
    for planner, model in (("ds", chain["strokes"]), ("dmp", chain["dmp"])):
        out = chain["dir"] / f"{planner}-interaction"
        args = ["reproduce", "--pipeline", str(PIPELINE), "--demo", str(chain["demo2.parquet"])]
        args += ["--model", str(model), "--planner", planner, "--scenario", "interaction"]
        _ok([*args, "--seed", "3", "--no-progress", "-o", str(out)])
        runs[planner] = out
    return runs


def test_under_interaction_the_ds_resumes_the_interrupted_stroke(interaction_runs):
    ds = json.loads((interaction_runs["ds"] / "metrics.json").read_text())
    dmp = json.loads((interaction_runs["dmp"] / "metrics.json").read_text())
    assert ds["outcome"] == "completed", ds["outcome_reason"]
    assert ds["coverage"] >= 0.95
    assert len(ds["strokes"]) == 4 and min(s["coverage"] for s in ds["strokes"]) >= 0.9
    ops = ds["operator_interactions"]
    assert len(ops) == 2
    for o in ops:
        assert o["stroke_recontact"] == o["stroke_grab"]
        assert abs(o["resume_distance_m"]) < 0.02
    largest_dmp = max(abs(o["resume_distance_m"]) for o in dmp["operator_interactions"])
    assert max(abs(o["resume_distance_m"]) for o in ops) < largest_dmp
    assert ds["extra"]["stroke_bounds"] == dmp["extra"]["stroke_bounds"]


def test_the_run_files_carry_the_stroke(interaction_runs):
    d = interaction_runs["ds"]
    run = pd.read_parquet(d / "run.parquet")
    assert run["stroke"].dtype == np.int64
    assert list(np.unique(run["stroke"])) == [0, 1, 2, 3]
    assert np.all(np.diff(run["stroke"]) >= 0)
    events = pd.read_parquet(d / "events.parquet")
    moves = events[events["kind"] == "stroke"]
    assert list(moves["reason"]) == ["stroke 0 -> 1", "stroke 1 -> 2", "stroke 2 -> 3"]
    summary = read_rrd_summary(d / "run.rrd")
    assert "/plots/subtask/stroke" in summary.entity_paths
    assert summary.rows["/plots/subtask/stroke"] == len(run)
    assert any("stroke 1 -> 2" in line for line in summary.event_texts)
    # a planner of one stroke writes no stroke column
    assert "stroke" not in pd.read_parquet(interaction_runs["dmp"] / "run.parquet")
