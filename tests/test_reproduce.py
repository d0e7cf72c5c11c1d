"""``posedyn reproduce`` end to end in the MuJoCo cell, on a short demo recorded there.

The targets are the issue's (DS nominal: position RMSE ≤ 1.5 mm, orientation ≤ 0.5°,
force ≤ 0.5 N, completion; free start without an impact over 2× the desired force; after
an interaction the recontact within 2 cm along the demo of the release point); the demo is
4 s long so the whole file runs in seconds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from reproduce_fixtures import make_demo, make_models, make_pipeline

from posedyn_cli.cli import cli
from posedyn_cli.io.trajectory import read_trajectory, write_trajectory
from posedyn_cli.viz.rerun_log import read_rrd_summary

TEST_PULL = """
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
    out = tmp_path_factory.mktemp("reproduce")
    pipeline = make_pipeline(out / "pipeline.toml", TEST_PULL)
    demo = make_demo(out, pipeline)
    ds, dmp = make_models(demo, out)
    return {"dir": out, "pipeline": pipeline, "demo": demo, "ds": ds, "dmp": dmp}


def _run(
    data: dict[str, Path],
    out: Path,
    planner: str = "ds",
    scenario: str = "nominal",
    *extra: str,
    model: str | None = None,
):
    args = [
        "reproduce",
        "--pipeline",
        str(data["pipeline"]),
        "--demo",
        str(data["demo"]),
        "--planner",
        planner,
        "--scenario",
        scenario,
        "-o",
        str(out),
        "--no-progress",
    ]
    key = model if model is not None else (planner if planner != "offline" else None)
    if key is not None:
        args += ["--model", str(data[key])]
    return CliRunner().invoke(cli, [*args, *extra])


def _metrics(run_dir: Path) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())


def test_ds_nominal_meets_the_targets_and_writes_the_run_dir(data, tmp_path) -> None:
    out = tmp_path / "ds-nominal"
    res = _run(data, out)
    assert res.exit_code == 0, res.output
    for name in ("run.parquet", "events.parquet", "metrics.json", "run.rrd"):
        assert (out / name).is_file()
    m = _metrics(out)
    assert m["planner"] == "ds" and m["scenario"] == "nominal" and not m["aborted"]
    assert m["position_rmse_m"] <= 1.5e-3
    assert math.degrees(m["orientation_rmse_rad"]) <= 0.5
    assert m["force_rmse_n"] <= 0.5
    assert m["completed"] and m["end_state"] == "done"
    # the run names the environment its numbers came from
    env = m["environment"]
    assert env["mujoco"] == mujoco.__version__ and env["numpy"] == np.__version__
    assert {"python", "scipy", "numba", "llvmlite", "pandas", "pyarrow"} <= set(env)
    assert {"movement_primitives", "openblas", "cpu", "numba_cpu"} <= set(env)
    # timing is machine-dependent (benchmarks/ measure it): here only that it is recorded
    assert m["real_time_factor"] == pytest.approx(m["duration_s"] / m["wall_time_s"])
    assert math.isfinite(m["real_time_factor"]) and m["real_time_factor"] > 0.0
    run = pd.read_parquet(out / "run.parquet")
    assert run["step_time"].notna().all() and (run["step_time"] > 0.0).all()
    assert m["step_time_median_s"] == pytest.approx(run["step_time"].median())
    assert {"cx", "cqw", "fd", "fn", "subtask", "alpha", "step_time", "dvz"} <= set(run.columns)
    assert (run["alpha"][run["subtask"] == 2] == 1.0).all()
    events = pd.read_parquet(out / "events.parquet")
    assert events["reason"].str.contains("end point reached").any()
    rrd = read_rrd_summary(out / "run.rrd")
    assert "sim_time" in rrd.timelines and rrd.has_blueprint
    assert {"/world/tool", "/plots/force/measured", "/events"} <= set(rrd.entity_paths)
    assert any("end point reached" in line for line in rrd.event_texts)


def test_ds_free_start_reaches_contact_without_impact(data, tmp_path) -> None:
    out = tmp_path / "ds-free"
    res = _run(data, out, "ds", "free-start")
    assert res.exit_code == 0, res.output
    m = _metrics(out)
    assert m["impact_ratio"] <= 2.0
    assert m["completed"]
    ev = pd.read_parquet(out / "events.parquet")
    first = ev[ev["kind"] == "transition"].iloc[0]
    assert (first["from_subtask"], first["to_subtask"]) == (1, 2)
    run = pd.read_parquet(out / "run.parquet")
    assert (run["alpha"][run["subtask"] == 1] == 0.18).all()


def test_interaction_ds_resumes_near_the_release_dmp_runs_as_it_is(data, tmp_path) -> None:
    out = tmp_path / "ds-pull"
    res = _run(data, out, "ds", "test-pull")
    assert res.exit_code == 0, res.output
    m = _metrics(out)
    assert m["completed"] and m["coverage"] >= 0.95
    (inter,) = m["operator_interactions"]
    assert abs(inter["resume_distance_m"]) <= 0.02
    run = pd.read_parquet(out / "run.parquet")
    pulled = run[run["subtask"] == 3]
    assert len(pulled) > 0 and pulled["hand_fz"].abs().max() > 5.0
    out_dmp = tmp_path / "dmp-pull"
    res = _run(data, out_dmp, "dmp", "test-pull")
    assert res.exit_code == 0, res.output
    m = _metrics(out_dmp)
    assert m["planner"] == "dmp" and not m["aborted"] and m["abort_reason"] is None
    # it ends at the end point, but it skipped part of the path: not the task done
    assert m["end_state"] == "done" and m["end_reached"]
    assert m["outcome"] == "incomplete" and not m["completed"]
    assert "under completion_coverage 90 %" in m["outcome_reason"]
    ev = pd.read_parquet(out_dmp / "events.parquet")
    moves = ev[ev["kind"] == "transition"]
    assert list(zip(moves["from_subtask"], moves["to_subtask"], strict=True)) == [
        (2, 3),
        (3, 1),
        (1, 2),
        (2, 4),
    ]  # execute→interact→reach→execute→done
    assert m["subtask_transitions"] == 4
    # the DMP runs on its own clock through the interaction: it recontacts well past the
    # release point and leaves part of the path out (the DS: within 2 cm, >= 95 % covered)
    (inter,) = m["operator_interactions"]
    assert inter["resume_distance_m"] > 0.03
    assert m["coverage"] < 0.9


def test_offline_at_the_ur_command_rate(data, tmp_path) -> None:
    out = tmp_path / "offline-500hz"
    res = _run(data, out, "offline", "nominal", "--control-period", "0.002")
    assert res.exit_code == 0, res.output
    m = _metrics(out)
    assert m["control_period"] == pytest.approx(0.002) and m["completed"]
    assert m["force_rmse_n"] <= 1.0


@pytest.mark.parametrize(
    ("args", "model", "code", "message"),
    [
        (("--planner", "ds"), "dmp", 2, "needs a model-ds or model-strokes file"),
        (("--planner", "dmp"), "ds", 2, "needs a model-dmp file"),
        (("--planner", "dmp"), "", 2, "--planner dmp needs --model"),
        (("--scenario", "nope"), "ds", 2, "no scenario [scenarios.nope]"),
        (("--control-period", "0.003"), "ds", 2, "control period 0.003 s"),
    ],
)
def test_bad_options_exit_with_a_message_and_no_output(
    data, tmp_path, args, model, code, message
) -> None:
    out = tmp_path / "bad"
    base = {"--planner": "ds", "--scenario": "nominal"}
    base.update(dict(zip(args[::2], args[1::2], strict=True)))
    cmd = [
        "reproduce",
        "--pipeline",
        str(data["pipeline"]),
        "--demo",
        str(data["demo"]),
        "-o",
        str(out),
        "--no-progress",
    ]
    for k, v in base.items():
        cmd += [k, v]
    if model:
        cmd += ["--model", str(data[model])]
    res = CliRunner().invoke(cli, cmd)
    assert res.exit_code == code, res.output
    assert message in res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_missing_demo_and_bad_scenario_key(data, tmp_path) -> None:
    out = tmp_path / "bad"
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(data["pipeline"]),
            "--demo",
            str(tmp_path / "none.parquet"),
            "--planner",
            "offline",
            "--scenario",
            "nominal",
            "-o",
            str(out),
        ],
    )
    assert res.exit_code == 1 and "no such file" in res.output and not out.exists()
    bad = make_pipeline(tmp_path / "bad.toml", "[scenarios.typo]\nstart_ofset = 0.01\n")
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(bad),
            "--demo",
            str(data["demo"]),
            "--planner",
            "offline",
            "--scenario",
            "typo",
            "-o",
            str(out),
        ],
    )
    assert res.exit_code == 2 and "scenarios.typo.start_ofset" in res.output
    assert not out.exists()


def test_safety_stop_saves_the_run_marked_aborted(data, tmp_path) -> None:
    text = (
        data["pipeline"].read_text().replace("max_contact_force = 50.0", "max_contact_force = 5.0")
    )
    strict = tmp_path / "strict.toml"
    strict.write_text(text)
    out = tmp_path / "aborted"
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(strict),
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
        ],
    )
    assert res.exit_code == 1
    assert "aborted" in res.output and "over the sensor range" in res.output
    m = _metrics(out)
    assert m["aborted"] and "sensor range" in m["abort_reason"]
    ev = pd.read_parquet(out / "events.parquet")
    assert (ev["kind"] == "abort").sum() == 1


def test_repeats_run_seeded_variations_in_parallel(data, tmp_path) -> None:
    out = tmp_path / "reps"
    res = _run(data, out, "ds", "test-pull", "--repeats", "2", "--jobs", "2", "--seed", "5")
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "repeats.json").read_text())
    assert summary["repeats"] == 2 and summary["runs"] == ["rep-00", "rep-01"]
    a, b = _metrics(out / "rep-00"), _metrics(out / "rep-01")
    assert (a["seed"], b["seed"]) == (5, 6)
    assert a["extra"]["friction"] != b["extra"]["friction"]
    assert summary["force_rmse_n"]["n"] == 2


def test_repeats_with_a_wrong_model_leave_no_directory(data, tmp_path) -> None:
    out = tmp_path / "reps-bad"
    res = _run(data, out, "ds", "nominal", "--repeats", "2", model="dmp")
    assert res.exit_code == 2 and "needs a model-ds or model-strokes file" in res.output
    assert not out.exists()


def test_a_model_without_force_is_refused(data, tmp_path) -> None:
    demo = read_trajectory(data["demo"])
    bare = tmp_path / "bare.parquet"
    write_trajectory(bare, demo.data[["t", "x", "y", "z", "qw", "qx", "qy", "qz"]], kind="demo")
    model = tmp_path / "bare.npz"
    # fit refuses it for the contact task; --no-force fits the motion alone
    res = CliRunner().invoke(cli, ["fit", str(bare), "-o", str(model)])
    assert res.exit_code == 1 and "no wrench columns" in res.output and not model.exists()
    res = CliRunner().invoke(cli, ["fit", str(bare), "-o", str(model), "--no-force"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "run"
    res = CliRunner().invoke(
        cli,
        [
            "reproduce",
            "--pipeline",
            str(data["pipeline"]),
            "--demo",
            str(data["demo"]),
            "--model",
            str(model),
            "--planner",
            "ds",
            "--scenario",
            "nominal",
            "-o",
            str(out),
        ],
    )
    assert res.exit_code == 1 and "holds no demonstrated force" in res.output
    assert str(model) in res.output and not out.exists()
