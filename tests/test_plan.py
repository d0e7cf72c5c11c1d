"""``posedyn plan``: rollouts of DS and DMP models, perturbations and bad inputs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from ds_fixtures import make_demo, path_errors

from posedyn_cli.cli import cli
from posedyn_cli.io.model_file import load_model, save_model
from posedyn_cli.io.trajectory import pose_frame, read_trajectory, write_trajectory
from posedyn_cli.learning.models import load_model_meta, load_planner
from posedyn_cli.learning.pose_ds import PoseDSPlanner
from posedyn_cli.stages.plan import parse_perturbation


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("plan")
    t, p, q, f = make_demo("arc", n=700, seed=9)  # peak 0.08 m/s, under the cap
    z = np.zeros(len(t))
    demo = write_trajectory(
        d / "demo.parquet",
        pose_frame(t, p, q, fx=z, fy=z, fz=f, tx=z, ty=z, tz=z),
        kind="demo",
        wrench_frame="E",
    )
    runner = CliRunner()
    out = {"demo": demo, "dir": d}
    for name, extra in (("ds", []), ("dmp", ["--method", "dmp"])):
        out[name] = d / f"{name}.npz"
        res = runner.invoke(cli, ["fit", str(demo), "-o", str(out[name]), *extra])
        assert res.exit_code == 0, res.output
    return out


def run(args: list[str]):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_plan_ds_from_the_demo_start(files, tmp_path) -> None:
    out = tmp_path / "plan.parquet"
    res = run(["plan", files["ds"], "-o", out])
    assert res.exit_code == 0, res.output
    assert "reached the end" in res.output
    plan = read_trajectory(out, kinds=["plan"])
    cols = set(plan.data.columns)
    assert {"step_time", "demo_index", "vx", "wz", "perturbation", "latent_x", "latent_qw"} <= cols
    assert plan.meta["planner"] == "ds" and plan.meta["done"]
    demo = read_trajectory(files["demo"])
    d, a = path_errors(demo.positions, demo.quaternions, plan.positions, plan.quaternions)
    assert np.sqrt(np.mean(d**2)) < 0.5e-3
    assert np.degrees(np.sqrt(np.mean(a**2))) < 0.2
    assert np.linalg.norm(plan.positions[-1] - demo.positions[-1]) < 3e-3
    # every row records its planning time (its size is for benchmarks/, not for a test)
    step_time = plan.data["step_time"].to_numpy()
    assert len(step_time) == len(plan) and np.all(np.isfinite(step_time)) and np.all(step_time > 0)


def test_plan_with_start_dt_and_perturbations(files, tmp_path) -> None:
    out = tmp_path / "plan.parquet"
    meta = load_model_meta(files["ds"])
    s = meta["start_position"] + np.array([0.03, -0.02, 0.01])
    start = ",".join(f"{v:.9f}" for v in (*s, *meta["start_quaternion"]))
    res = run(
        [
            "plan",
            files["ds"],
            "-o",
            out,
            "--start",
            start,
            "--dt",
            "0.01",
            "--perturb",
            "stop:1-2",
            "--perturb",
            "push:3-4:0.02,0,0.01,0.1,0,0",
        ]
    )
    assert res.exit_code == 0, res.output
    plan = read_trajectory(out, kinds=["plan"])
    np.testing.assert_allclose(plan.positions[0], s, atol=1e-9)
    np.testing.assert_allclose(np.diff(plan.t), 0.01, atol=1e-9)
    pert = plan.data["perturbation"].to_numpy()
    assert set(np.unique(pert)) == {0, 1, 2}
    held = plan.positions[pert == 1]
    assert np.ptp(held, axis=0).max() == 0.0
    assert plan.meta["done"]


def test_plan_dmp_model(files, tmp_path) -> None:
    out = tmp_path / "plan.parquet"
    res = run(["plan", files["dmp"], "-o", out, "--perturb", "stop:1-2"])
    assert res.exit_code == 0, res.output
    plan = read_trajectory(out, kinds=["plan"])
    assert plan.meta["planner"].startswith("dmp")
    assert len(plan) > 10


def test_speed_caps_apply_to_a_dmp_model_too(files, tmp_path) -> None:
    # the DMP baseline takes the same planner speed caps as the DS
    out = tmp_path / "plan.parquet"
    free = tmp_path / "free.parquet"
    assert run(["plan", files["dmp"], "-o", free]).exit_code == 0
    res = run(["plan", files["dmp"], "-o", out, "--max-linear-speed", "0.05"])
    assert res.exit_code == 0, res.output
    capped, uncapped = pd.read_parquet(out), pd.read_parquet(free)
    speed = np.linalg.norm(capped[["vx", "vy", "vz"]].to_numpy(), axis=1)
    assert speed.max() <= 0.05 + 1e-9
    assert np.linalg.norm(uncapped[["vx", "vy", "vz"]].to_numpy(), axis=1).max() > 0.05


def test_load_planner_dispatches_on_kind(files) -> None:
    assert isinstance(load_planner(files["ds"], max_linear_speed=0.05), PoseDSPlanner)
    dmp = load_planner(files["dmp"])
    assert dmp.name.startswith("dmp")
    assert load_model_meta(files["dmp"])["method"] == "dmp"
    assert load_model_meta(files["ds"])["n_samples"] == 700


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--start", "0.5,0,0.1,1,0,0,0.2"], 2, r"norm 1.0198.*expected a unit quaternion"),
        (["--start", "0.5,0,0.1"], 2, r"--start.*expected 7 finite numbers"),
        (["--perturb", "hold:1-2"], 2, r"--perturb.*expected stop:T0-T1"),
        (["--perturb", "push:1-2:0.1"], 2, r"offset needs 3 or 6"),
        (["--perturb", "stop:3-2"], 2, r"need 0 <= T0 < T1"),
        (
            ["--dt", "0"],
            2,
            r"'--dt': '0' is out of range; expected a finite number in \[1e-05, 1\] s",
        ),
        (["--max-linear-speed", "-1"], 2, r"'--max-linear-speed': '-1' is out of range"),
        (
            ["--resume-gate", "-0.001"],
            2,
            r"'--resume-gate': '-0.001' is out of range; "
            r"expected a finite number in \[0, 1\] m",
        ),
    ],
)
def test_bad_options(files, tmp_path, args, code, message) -> None:
    out = tmp_path / "plan.parquet"
    res = run(["plan", files["ds"], "-o", out, *args])
    assert res.exit_code == code, res.output
    assert re.search(message, res.output), res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_models_of_another_kind_or_version(files, tmp_path) -> None:
    ds = load_model(files["ds"], {"model-ds": 1})
    cases = {
        "kind.npz": ("model-gmm", 1, r"model kind is 'model-gmm', expected 'model-ds' or"),
        "version.npz": ("model-ds", 2, r"'model-ds' has schema version 2.*refit the model"),
    }
    for name, (kind, version, message) in cases.items():
        path = save_model(tmp_path / name, kind, version, ds.arrays, ds.meta)
        out = tmp_path / f"{name}.parquet"
        res = run(["plan", path, "-o", out])
        assert res.exit_code == 1, res.output
        assert re.search(message, res.output), res.output
        assert not out.exists()
    broken = dict(ds.arrays)
    del broken["g1_coef"]
    path = save_model(tmp_path / "broken.npz", "model-ds", 1, broken, ds.meta)
    res = run(["plan", path, "-o", tmp_path / "b.parquet"])
    assert res.exit_code == 1 and "lacks array(s) g1_coef" in res.output
    res = run(["plan", files["demo"], "-o", tmp_path / "c.parquet"])
    assert res.exit_code == 1 and "not a posedyn model file" in res.output
    res = run(["plan", tmp_path / "nope.npz", "-o", tmp_path / "d.parquet"])
    assert res.exit_code == 1 and "no such file" in res.output


def test_parse_perturbation_values() -> None:
    p = parse_perturbation("push:25-30:0.05,-0.03,0.02,0.1,0,0.2")
    assert (p.kind, p.t0, p.t1) == ("push", 25.0, 30.0)
    np.testing.assert_array_equal(p.offset, [0.05, -0.03, 0.02, 0.1, 0.0, 0.2])
    s = parse_perturbation("stop:10-15")
    assert s.kind == "stop" and not s.offset.any()


def test_resume_gate_from_fit_and_overridden_by_plan(files, tmp_path) -> None:
    model = tmp_path / "g.npz"
    res = run(["fit", files["demo"], "-o", model, "--resume-gate", "0.003"])
    assert res.exit_code == 0, res.output
    assert load_model(model, {"model-ds": 1}).meta["settings"]["resume_gate"] == 0.003
    assert load_planner(model).resume_gate == 0.003
    meta = load_model_meta(model)
    i = meta["n_samples"] // 2
    demo = read_trajectory(files["demo"])
    s = demo.positions[i] + np.array([0.0, 0.0, 0.05])
    start = ",".join(f"{v:.9f}" for v in (*s, *demo.quaternions[i]))
    progress = {}
    for gate in ("0.003", "0"):
        out = tmp_path / f"plan{gate}.parquet"
        res = run(["plan", model, "-o", out, "--start", start, "--resume-gate", gate])
        assert res.exit_code == 0, res.output
        plan = read_trajectory(out, kinds=["plan"])
        d, _ = path_errors(demo.positions, demo.quaternions, plan.positions, plan.quaternions)
        k = int(np.argmax(d < 2e-3))
        progress[gate] = plan.data["demo_index"].to_numpy()[k] - i
    assert progress["0.003"] < 0.5 * progress["0"]
    bad = tmp_path / "bad.npz"
    res = run(["fit", files["demo"], "-o", bad, "--resume-gate", "-1"])
    assert res.exit_code == 2 and "'--resume-gate': '-1' is out of range" in res.output
    assert not bad.exists()
    res = run(["plan", files["dmp"], "-o", tmp_path / "d.parquet", "--resume-gate", "0.004"])
    assert res.exit_code == 2 and "only a model-ds has a resume gate" in res.output
