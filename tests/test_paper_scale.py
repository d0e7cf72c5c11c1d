"""The paper-scale scenarios: pipelines/paper-scale.toml and layup-paper-scale.toml in step
with paper.toml and layup.toml, the operator's grabs and let-gos at the paper's times
(§3.2, Figs. 14-17), grab times in seconds, and (slow) a demo of the paper's duration and
force range."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from run_dir_fakes import straight_demo

from posedyn_cli.config import load_pipeline
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.stages.demo_record import record_demo1, record_demo2
from posedyn_cli.stages.normals import run_normals
from posedyn_cli.task.config import InteractionSpec, ScenarioConfig
from posedyn_cli.task.contact_task import plan_task
from posedyn_cli.task.setup import task_settings_of

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
import paper_scale  # noqa: E402

PAPER = REPO / "pipelines" / "paper.toml"
PAPER_SCALE = REPO / "pipelines" / "paper-scale.toml"

#: The task's duration without interaction, s (§3.2, the DMP run).
PAPER_DURATION = 53.51
#: The paper-scale demo's pressing-force profile, N (pipelines/paper-scale.toml [demo2]).
FORCE_LOW, FORCE_HIGH = 20.0, 33.0


def _data(path: Path) -> dict:
    return tomllib.loads(path.read_text())


# ---------------------------------------------------------------- the file
def test_the_file_is_in_step_with_paper_toml() -> None:
    res = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "paper_scale.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr


def test_a_change_of_paper_toml_reaches_the_file_and_the_scale_tables_stay() -> None:
    paper, scale = PAPER.read_text(), PAPER_SCALE.read_text()
    moved = paper.replace("pad_damping = 10.0", "pad_damping = 0.0")
    assert moved != paper
    out = paper_scale.synced(moved, scale)
    assert out != scale and "pad_damping = 0.0" in out
    assert tomllib.loads(out)["stroke"] == _data(PAPER_SCALE)["stroke"]
    assert paper_scale.synced(paper, out) == scale
    with pytest.raises(ValueError, match="demo2"):
        paper_scale.synced(paper, scale.replace("[demo2]", "[demo3]"))


@pytest.mark.parametrize(
    ("scaled", "base"), [("paper-scale", "paper"), ("layup-paper-scale", "layup")]
)
def test_it_differs_from_the_pipeline_it_scales_only_in_the_scale_keys(scaled, base) -> None:
    paper = _data(REPO / "pipelines" / f"{base}.toml")
    scale = _data(REPO / "pipelines" / f"{scaled}.toml")
    for name in set(paper) | set(scale):
        if name not in paper_scale.SCALE_TABLES:
            assert scale.get(name) == paper.get(name), name
    own = {"normals": {"smoothing"}, "stroke": {"speed"}, "demo2": {"force_knots"}}
    for table, keys in own.items():
        assert set(scale[table]) == set(paper[table]), table
        for key in paper[table]:
            if key not in keys:
                assert scale[table][key] == paper[table][key], f"{table}.{key}"
    assert set(scale["scenarios"]) == {*paper["scenarios"], "interaction-ds"}
    assert scale["scenarios"]["nominal"] == paper["scenarios"]["nominal"]
    for table in paper_scale.SCALE_TABLES:  # one source of the scale tables
        assert scale[table] == _data(PAPER_SCALE)[table], table


def test_the_demo_keys_follow_from_the_papers_figures() -> None:
    scale = _data(PAPER_SCALE)
    knots = np.asarray(scale["demo2"]["force_knots"])
    # every reach ends by the contact rule under 0.18 F_demo (§3.2): 0.18 F >= 3 N
    assert 0.18 * knots[:, 1].min() >= 3.0
    assert (knots[:, 1].min(), knots[:, 1].max()) == (FORCE_LOW, FORCE_HIGH)
    # the free start: eq. 16 with the printed gains from rest under 0.18 x the first force
    # covers start_offset in the paper's 7 s (Fig. 13), to the millimetre
    m, b, k = 1.0, 80.0, 10.0
    df = 0.18 * knots[0, 1]
    e = v = 0.0
    for _ in range(int(round(7.0 / 1e-4))):
        v += 1e-4 * (df - b * v - k * e) / m
        e += 1e-4 * v
    assert scale["scenarios"]["free-start"]["start_offset"] == pytest.approx(e, abs=1e-3)


# ---------------------------------------------------------------- the operator's times
@pytest.mark.parametrize(
    ("scenario", "grabs", "releases"),
    [
        ("interaction", [20.53, 38.79], [24.85, 52.65]),  # Figs. 16-17: t1', t4'; t2', t5'
        ("interaction-ds", [17.1, 46.7], [22.1, 49.7]),  # Figs. 14-15: t1, t4; t2, t5
    ],
)
def test_the_holds_land_at_the_papers_times(scenario, grabs, releases) -> None:
    for name in ("paper-scale", "layup-paper-scale"):
        settings = task_settings_of(load_pipeline(REPO / "pipelines" / f"{name}.toml"), scenario)
        # any demo duration: the times are seconds from the run's start
        for duration in (53.44, 40.0):
            plan = plan_task(settings, straight_demo(duration=duration), seed=3, vary=False)
            np.testing.assert_allclose(plan.grab_times, grabs, atol=1e-9)
            got = [(g.t_grab, g.t_release) for g in plan.script.grabs]
            np.testing.assert_allclose(got, np.column_stack([grabs, releases]), atol=1e-9)
    if scenario == "interaction-ds":  # the pose error grows to 18.5 s (Fig. 14c)
        assert plan.script.grabs[0].t_hold == pytest.approx(18.5)


def test_grab_times_in_seconds_and_the_default_fractions() -> None:
    spec = InteractionSpec(12.0, (0.0, 0.0, -0.05), 1.0, 0.5)
    (s,) = ScenarioConfig(interactions=[spec], grab_times="s").interactions_for(48.0)
    assert s.at == pytest.approx(0.25) and s.hold_time == 0.5 and s.pull_time == 1.0
    (s,) = ScenarioConfig(interactions=[spec], grab_times="s", hold_times="demo").interactions_for(
        48.0
    )
    assert s.at == pytest.approx(0.25) and s.hold_time == pytest.approx(24.0)
    frac = InteractionSpec(0.25, (0.0, 0.0, -0.05), 1.0, 0.5)
    assert ScenarioConfig(interactions=[frac]).interactions_for(48.0) == [frac]
    assert ScenarioConfig().grab_times == "demo"
    with pytest.raises(ValueError, match="grab_times"):
        ScenarioConfig(grab_times="min")


def test_the_short_scenarios_stay_the_default() -> None:
    for name in ("layup", "paper"):
        data = _data(REPO / "pipelines" / f"{name}.toml")
        assert data["stroke"]["speed"] == 0.04
        for sc in data["scenarios"].values():
            assert "grab_times" not in sc


# ---------------------------------------------------------------- the demo (slow)
@pytest.mark.slow
def test_the_paper_scale_demo_has_the_papers_duration_and_force_range(tmp_path) -> None:
    text = PAPER_SCALE.read_text().replace(
        '"../datasets/mold.stl"', f'"{(REPO / "datasets" / "mold.stl").as_posix()}"'
    )
    pl = tmp_path / "paper-scale.toml"
    pl.write_text(text)
    r1 = record_demo1(pl, tmp_path / "demo1.parquet", seed=1, progress=False)
    run_normals(tmp_path / "demo1.parquet", tmp_path / "reference.parquet", pipeline_path=pl)
    r2 = record_demo2(
        pl, tmp_path / "reference.parquet", tmp_path / "demo2.parquet", seed=1, progress=False
    )
    for r in (r1, r2):
        assert r.duration == pytest.approx(PAPER_DURATION, abs=0.5)  # 1 %
    d2 = read_trajectory(tmp_path / "demo2.parquet", kinds=("demo",))
    # the push over 1 s windows spans the profile's range (the 0.6 N jitter averaged out)
    fz = pd.Series(d2.data["fz"]).rolling(50, center=True, min_periods=25).mean()
    assert fz.min() == pytest.approx(FORCE_LOW, abs=1.5)
    assert fz.max() == pytest.approx(FORCE_HIGH, abs=1.5)
    # 0.18 F_demo clears the 3 N contact rule along the whole path
    assert (0.18 * fz >= 3.0).all()
