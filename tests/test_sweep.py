"""posedyn sweep: the design, the sweep directory, resume, and a 2-worker Dask LocalCluster
with a worker killed mid-sweep (stages/sweep.py, commands/sweep.py, io/toml_write.py)."""

from __future__ import annotations

import json
import os
import signal
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
from posedyn_cli.config import load_pipeline
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.toml_write import dumps
from posedyn_cli.stages.reproduce import reproduce
from posedyn_cli.stages.sweep import (
    GridAxis,
    RandomAxis,
    SweepSpec,
    design_points,
    parse_grid,
    parse_random,
    run_sweep,
    variant_text,
)

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
#: Keys of metrics.json that depend on the machine or on how the run was started.
NOT_RESULTS = {
    "wall_time_s",
    "real_time_factor",
    "step_time_median_s",
    "step_time_max_s",
    "command",
    "extra",
}


def test_toml_writer_round_trips_the_pipeline_and_arrays_of_tables() -> None:
    doc = tomllib.loads(PIPELINE.read_text())
    assert tomllib.loads(dumps(doc)) == doc
    odd = {
        "a": [{"b": {"c": 1}}, {"x": 1.5, "y": {"z": [1, 2]}}],
        "s": 'é"\\',
        "t": True,
        "k": {"r.s": [{"a": 1}, 2], "e": {}},
        "big": 1e300,
        "small": -2.5e-12,
    }
    assert tomllib.loads(dumps(odd)) == odd


def test_grid_and_random_axes_parse_and_bad_ones_are_one_line_errors() -> None:
    assert parse_grid("cell.friction=[0.05, 0.1]") == GridAxis("cell.friction", (0.05, 0.1))
    assert parse_random("cell.friction=0.05:0.2") == RandomAxis("cell.friction", 0.05, 0.2)
    assert parse_random("a.b=log:1e-3:1") == RandomAxis("a.b", 1e-3, 1.0, True)
    for bad in ("cell.friction", "cell.friction=0.1", "cell.friction=[]", "=[1]"):
        with pytest.raises(ConfigError, match="--grid"):
            parse_grid(bad)
    for bad in ("a=1", "a=2:1", "a=log:0:1", "a=nan:1", "a=x:y", "a=1:2:3"):
        with pytest.raises(ConfigError, match="--random"):
            parse_random(bad)


def test_design_is_the_grid_times_a_latin_hypercube() -> None:
    grid = [GridAxis("a", (1, 2, 3)), GridAxis("b", ("x", "y"))]
    rand = [RandomAxis("c", 0.0, 10.0), RandomAxis("d", 1e-3, 1e1, log=True)]
    points = design_points(grid, rand, 8, design_seed=5)
    assert len(points) == 3 * 2 * 8
    assert {(p["a"], p["b"]) for p in points} == {(a, b) for a in (1, 2, 3) for b in "xy"}
    draws = points[:8]
    # one draw in each eighth of every random axis (in log space for the log axis)
    assert sorted(int(p["c"] / 10 * 8) for p in draws) == list(range(8))
    assert sorted(int((np.log10(p["d"]) + 3) / 4 * 8) for p in draws) == list(range(8))
    assert design_points(grid, rand, 8, design_seed=5) == points  # seeded
    assert design_points(grid, rand, 8, design_seed=6) != points
    assert design_points([], [], 4, 0) == [{}]
    with pytest.raises(ConfigError, match="given twice"):
        design_points([GridAxis("a", (1,))], [RandomAxis("a", 0, 1)], 2, 0)


def test_variant_pipeline_sets_keys_and_keeps_paths_usable(tmp_path) -> None:
    base = load_pipeline(PIPELINE)
    text = variant_text(
        base, {"cell.friction": 0.33, "scenarios.interaction.interactions.0.at": 0.25}
    )
    path = tmp_path / "elsewhere" / "p.toml"
    path.parent.mkdir()
    path.write_text(text)
    variant = load_pipeline(path)
    assert variant.data["cell"]["friction"] == 0.33
    assert variant.data["scenarios"]["interaction"]["interactions"][0]["at"] == 0.25
    assert variant.resolve(variant.data["mold"]["stl"]).samefile(REPO / "datasets" / "mold.stl")
    with pytest.raises(ConfigError, match="no table cel"):
        variant_text(base, {"cel.friction": 0.1})


@pytest.fixture(scope="module")
def short_demo(tmp_path_factory) -> Path:
    """The first 2 s of demo 2: runs of a second or two."""
    path = tmp_path_factory.mktemp("demo") / "short.parquet"
    pq.write_table(pq.read_table(DEMO2).slice(0, 100), path)
    return path


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            worker_dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


def _spec(demo: Path, frictions: list[float], repeats: int = 2) -> SweepSpec:
    return SweepSpec(
        PIPELINE,
        demo,
        None,
        "offline",
        "nominal",
        design_points([GridAxis("cell.friction", tuple(frictions))], [], 1, 0),
        seed=3,
        repeats=repeats,
    )


def _results(path: Path) -> dict:
    doc = json.loads((path / "metrics.json").read_text())
    return {k: v for k, v in doc.items() if k not in NOT_RESULTS and k != "pipeline"}


def test_sweep_on_two_workers_survives_a_killed_worker_and_resumes(
    tmp_path, short_demo, client
) -> None:
    out = tmp_path / "sweep"
    killed: list[int] = []

    def kill_one(done: int, total: int) -> None:
        if done == 1:  # both workers are busy with the next runs: kill one of them
            pid = sorted(client.run(os.getpid).values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    result = run_sweep(_spec(short_demo, [0.05, 0.2]), out, client=client, on_result=kill_one)
    assert killed and result.lost == [] and result.ran == 4 and result.skipped == 0
    for p in ("p-000", "p-001"):
        doc = json.loads((out / p / "repeats.json").read_text())
        assert doc["runs"] == ["rep-00", "rep-01"] and doc["repeats"] == 2
    summary = (out / "summary.md").read_text()
    assert "p-000: cell.friction=0.05" in summary and "p-001: cell.friction=0.2" in summary
    design = json.loads((out / "sweep.json").read_text())
    assert [p["params"] for p in design["points"]] == [
        {"cell.friction": 0.05},
        {"cell.friction": 0.2},
    ]
    # the same runs as reproduce --repeats with the point's pipeline, locally
    local = tmp_path / "local"
    reproduce(
        out / "pipelines" / "p-001.toml",
        short_demo,
        None,
        "offline",
        "nominal",
        local,
        seed=3,
        repeats=2,
        jobs=1,
    )
    for k in ("rep-00", "rep-01"):
        assert _results(out / "p-001" / k) == _results(local / k)
    # a rerun resumes: nothing left to run; a lost run (here: deleted) is made again
    assert run_sweep(_spec(short_demo, [0.05, 0.2]), out, client=client).skipped == 4
    before = _results(out / "p-000" / "rep-01")
    import shutil

    shutil.rmtree(out / "p-000" / "rep-01")
    again = run_sweep(_spec(short_demo, [0.05, 0.2]), out, client=client)
    assert (again.ran, again.skipped) == (1, 3) and _results(out / "p-000" / "rep-01") == before


def test_sweep_refuses_other_directories_and_other_designs(tmp_path, short_demo, client) -> None:
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(DataError, match="not a posedyn sweep directory"):
        run_sweep(_spec(short_demo, [0.1], repeats=1), foreign, client=client)
    assert (foreign / "notes.txt").read_text() == "mine"
    out = tmp_path / "sweep"
    run_sweep(_spec(short_demo, [0.1], repeats=1), out, client=client)
    with pytest.raises(DataError, match="another design"):
        run_sweep(_spec(short_demo, [0.1, 0.2], repeats=1), out, client=client)
    with pytest.raises(ConfigError, match="p-000.*unknown key cell.frictio"):
        run_sweep(
            SweepSpec(PIPELINE, short_demo, None, "offline", "nominal", [{"cell.frictio": 0.1}]),
            tmp_path / "other",
            client=client,
        )
    assert not (tmp_path / "other").exists()


def test_sweep_command_bad_options_are_one_line_usage_errors(tmp_path, short_demo) -> None:
    base = [
        "sweep",
        "--pipeline",
        str(PIPELINE),
        "--demo",
        str(short_demo),
        "--planner",
        "offline",
        "--scenario",
        "nominal",
        "-o",
        str(tmp_path / "s"),
        "--no-progress",
    ]
    for extra, needle in (
        (["--grid", "cell.friction=0.1"], "--grid"),
        (["--random", "cell.friction=1:0"], "--random"),
        (["--planner", "ds"], "--model"),
        (["--scenario", "nope"], "no scenario"),
    ):
        res = CliRunner().invoke(cli, [*base, *extra])
        assert res.exit_code == 2, res.output
        assert needle in res.output and len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()
