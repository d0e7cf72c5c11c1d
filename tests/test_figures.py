"""``posedyn figures``: each file is a real image with the panels its sidecar lists.

The inputs are real: plans of a DS fitted by ``posedyn fit`` (one plain, one with a stop
and a push) and run directories written by the run-directory writers (tests/run_dir_fakes.py),
one of them with an interaction span, so the desired force must be hidden there.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from ds_fixtures import make_demo
from PIL import Image
from run_dir_fakes import make_run_dir, straight_demo

from posedyn_cli.cli import cli
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.trajectory import pose_frame, write_trajectory
from posedyn_cli.viz.figures import commanded_force

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"

RUN_PANELS = [
    "path over the mold",
    "position error",
    "orientation error",
    "normal force",
    "force error",
    "subtask timeline",
]


def run(args: list[object]):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("figures")
    t, p, q, f = make_demo("arc", n=300, seed=4)
    z = np.zeros(len(t))
    demo = write_trajectory(
        d / "demo.parquet",
        pose_frame(t, p, q, fx=z, fy=z, fz=f, tx=z, ty=z, tz=z),
        kind="demo",
        wrench_frame="E",
    )
    model = d / "ds.npz"
    assert run(["fit", demo, "-o", model, "--maps", "30"]).exit_code == 0
    plans = []
    for name, extra in (
        ("plain", []),
        ("pushed", ["--perturb", "stop:1-2", "--perturb", "push:3-4:0.02,0,0"]),
    ):
        plans.append(d / f"{name}.parquet")
        res = run(["plan", model, "-o", plans[-1], *extra])
        assert res.exit_code == 0, res.output
    runs = d / "runs"
    for planner in ("ds", "dmp"):
        for seed in (0, 1):
            make_run_dir(runs / f"{planner}-nominal" / f"rep-0{seed}", planner=planner, seed=seed)
    run_demo = write_trajectory(d / "run-demo.parquet", straight_demo().data, kind="demo")
    return {
        "dir": d,
        "plans": plans,
        "ds": runs / "ds-nominal",
        "dmp": runs / "dmp-nominal",
        "run_demo": run_demo,
    }


def _check_image(png: Path, panels: list[str]) -> None:
    side = json.loads(png.with_suffix(".json").read_text())
    assert side["schema"] == "posedyn.figure/1"
    assert side["panels"] == panels
    with Image.open(png) as im:
        assert im.format == "PNG"
        assert list(im.size) == side["size_px"]
        assert min(im.size) > 300
        assert "; ".join(panels) in im.info["Description"]
        # not a blank canvas: the figure has drawn content in several colours
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 50


def test_figures_of_plans_and_runs(inputs, tmp_path) -> None:
    out = tmp_path / "figs"
    res = run(
        [
            "figures",
            *inputs["plans"],
            inputs["ds"],
            inputs["dmp"],
            "-o",
            out,
            "--demo",
            inputs["run_demo"],
            "--pipeline",
            PIPELINE,
            "--dpi",
            "60",
        ]
    )
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".posedyn-output",  # the ownership marker: a later figures -o may replace it whole
        "3d-dmp-nominal.json",
        "3d-dmp-nominal.png",
        "3d-ds-nominal.json",
        "3d-ds-nominal.png",
        "bands-dmp-nominal.json",
        "bands-dmp-nominal.png",
        "bands-ds-nominal.json",
        "bands-ds-nominal.png",
        "compare.json",
        "compare.png",
        "fig7-rollouts-3d.json",
        "fig7-rollouts-3d.png",
        "fig7-rollouts.json",
        "fig7-rollouts.png",
        "run-dmp-nominal.json",
        "run-dmp-nominal.png",
        "run-ds-nominal.json",
        "run-ds-nominal.png",
    ]
    _check_image(
        out / "fig7-rollouts.png", ["rollouts (top view)", "position error", "orientation error"]
    )
    _check_image(out / "fig7-rollouts-3d.png", ["3-D path with tool frames"])
    _check_image(out / "run-ds-nominal.png", RUN_PANELS)
    _check_image(out / "3d-ds-nominal.png", ["3-D path with tool frames"])
    _check_image(
        out / "bands-ds-nominal.png",
        ["position error", "orientation error", "normal force", "force error", "subtask share"],
    )
    # the bands and the 3-D view are drawn from both repeats
    side = json.loads((out / "bands-ds-nominal.json").read_text())
    assert [Path(s).name for s in side["sources"][:2]] == ["rep-00", "rep-01"]
    _check_image(
        out / "compare.png",
        [
            "position RMSE (mm)",
            "orientation RMSE (deg)",
            "force RMSE (N)",
            "max abs force error after 0.5 s (N)",
            "coverage (%)",
            "resume distance (mm)",
        ],
    )
    side = json.loads((out / "compare.json").read_text())
    assert len(side["sources"]) == 4  # both repeats of both run directories


def test_svg_on_request(inputs, tmp_path) -> None:
    res = run(["figures", inputs["plans"][0], "-o", tmp_path, "--svg", "--dpi", "40"])
    assert res.exit_code == 0, res.output
    svg = (tmp_path / "fig7-rollouts.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    # the demo comes from the model the plan records
    side = json.loads((tmp_path / "fig7-rollouts.json").read_text())
    assert side["sources"][0].endswith("ds.npz")


def test_no_desired_force_while_the_operator_holds_the_arm() -> None:
    sub = np.array([2, 2, 3, 3, 1, 2], dtype=np.int64)
    fd = np.array([5.0, 6.0, 6.0, 6.0, 1.0, 7.0])
    out = commanded_force(fd, sub)
    assert np.isnan(out[sub == int(Subtask.INTERACTION)]).all()
    np.testing.assert_array_equal(out[sub != int(Subtask.INTERACTION)], [5.0, 6.0, 1.0, 7.0])


def test_bad_inputs_are_one_line_errors(inputs, tmp_path) -> None:
    generic = write_trajectory(tmp_path / "generic.parquet", straight_demo().data)
    res = run(["figures", generic, "-o", tmp_path / "g"])
    assert res.exit_code == 1 and "neither a plan file" in res.output
    assert len(res.output.strip().splitlines()) == 1
    res = run(["figures", tmp_path / "missing", "-o", tmp_path])
    assert res.exit_code == 1 and "no such file or directory" in res.output
    # a run that records a demo path that does not exist from here
    res = run(["figures", inputs["ds"], "-o", tmp_path / "o"])
    assert res.exit_code == 1 and ("--demo" in res.output or "--pipeline" in res.output)
