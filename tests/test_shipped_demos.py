"""The demos the project ships (datasets/demos, recorded in the cell with seed 1).

They are the chain's own outputs (``make demo`` rebuilds them in build/): demo 1, the
reference that ``normals`` builds from it, and demo 2 recorded along that reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from click.testing import CliRunner
from ds_fixtures import path_errors

from posedyn_cli.cli import cli
from posedyn_cli.io.trajectory import read_trajectory

REPO = Path(__file__).resolve().parents[1]
DEMOS = REPO / "datasets" / "demos"
PIPELINE = REPO / "pipelines" / "layup.toml"


def _invoke(*args: object) -> str:
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.output


def test_the_shipped_files_are_valid_trajectories() -> None:
    demo1 = read_trajectory(DEMOS / "layup-demo1.parquet", kinds=["demo"])
    ref = read_trajectory(DEMOS / "layup-reference.parquet", kinds=["reference"])
    demo2 = read_trajectory(DEMOS / "layup-demo2.parquet", kinds=["demo"], min_rows=100)
    assert demo1.meta["source"] == "sim" and demo2.meta["source"] == "sim"
    assert demo2.has_wrench and demo2.wrench_frame == "E"
    assert len(ref) == len(demo1)
    # the contact force of demo 2 is a press (positive along the tool axis), 5-20 N
    fz = demo2.wrench[:, 2]
    assert 3.0 < np.median(fz) < 20.0


def test_normals_rebuilds_the_shipped_reference(tmp_path: Path) -> None:
    out = tmp_path / "reference.parquet"
    _invoke("normals", DEMOS / "layup-demo1.parquet", "--pipeline", PIPELINE, "-o", out)
    new = read_trajectory(out)
    old = read_trajectory(DEMOS / "layup-reference.parquet")
    assert np.allclose(new.quaternions, old.quaternions, atol=1e-9)
    assert np.allclose(new.data["nz"], old.data["nz"], atol=1e-9)


def test_ds_plan_reproduces_the_shipped_demo(tmp_path: Path) -> None:
    model = tmp_path / "ds.npz"
    plan = tmp_path / "plan.parquet"
    _invoke("fit", DEMOS / "layup-demo2.parquet", "-o", model)
    out = _invoke("plan", model, "-o", plan)
    assert "reached the end" in out
    demo = read_trajectory(DEMOS / "layup-demo2.parquet")
    p = read_trajectory(plan, kinds=["plan"])
    d, a = path_errors(demo.positions, demo.quaternions, p.positions, p.quaternions)
    assert np.sqrt(np.mean(d**2)) < 0.5e-3  # issue 3: 0.5 mm (the paper: 3 mm)
    assert np.degrees(np.sqrt(np.mean(a**2))) < 0.2  # issue 3: 0.2 deg (the paper: 3 deg)
    assert np.linalg.norm(p.positions[-1] - demo.positions[-1]) < 3e-3
