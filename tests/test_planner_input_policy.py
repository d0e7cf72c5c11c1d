"""One planner-input policy (``[reproduce] planner_input``): measured, force-compensated or
force-controlled; the older ``normal_axis = "force"`` spells the last, and the two
mechanisms together are refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
from posedyn_cli.errors import ConfigError
from posedyn_cli.task.config import PLANNER_INPUTS, ReproduceConfig

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"


def test_the_policies():
    assert PLANNER_INPUTS == ("measured", "force-compensated", "force-controlled")
    assert ReproduceConfig().planner_input == "measured"
    assert ReproduceConfig().normal_axis == "shared"
    fc = ReproduceConfig(planner_input="force-controlled")
    assert fc.normal_axis == "force" and fc.episode_input == "measured"
    old = ReproduceConfig(normal_axis="force")
    assert old.planner_input == "force-controlled" and old == fc
    comp = ReproduceConfig(planner_input="force-compensated")
    assert comp.normal_axis == "shared" and comp.episode_input == "force-compensated"
    with pytest.raises(ValueError, match="planner_input must be one of"):
        ReproduceConfig(planner_input="virtual")


def test_both_mechanisms_at_once_are_refused_by_name(tmp_path):
    text = (REPO / "pipelines" / "realistic.toml").read_text()
    assert 'planner_input = "force-controlled"' in text
    bad = text.replace(
        'planner_input = "force-controlled"',
        'planner_input = "force-compensated"\nnormal_axis = "force"',
    )
    (tmp_path / "p.toml").write_text(bad.replace('"../datasets/', f'"{REPO}/datasets/'))
    args = ["reproduce", "--pipeline", str(tmp_path / "p.toml"), "--demo", str(DEMO)]
    args += ["--planner", "offline", "--scenario", "nominal", "-o", str(tmp_path / "run")]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2, res.output
    line = res.output.strip().splitlines()[-1]
    assert "[reproduce]" in line
    assert "planner_input = 'force-compensated' and normal_axis = 'force'" in line
    assert not (tmp_path / "run").exists()


def test_one_control_period(tmp_path):
    """[cell] control_period is the pipeline's one period; the older [reproduce] key is
    accepted when it agrees and refused by name when it does not."""
    from posedyn_cli.task import load_task_settings

    text = (REPO / "pipelines" / "layup.toml").read_text()
    assert "control_period = 0.02" in text
    assert load_task_settings(REPO / "pipelines" / "layup.toml", "nominal").period == 0.02
    assert load_task_settings(REPO / "pipelines" / "layup.toml", "nominal", 0.002).period == 0.002
    text = text.replace('"../datasets/', f'"{REPO}/datasets/')
    same = tmp_path / "same.toml"
    same.write_text(text.replace("[reproduce]\n", "[reproduce]\ncontrol_period = 0.02\n", 1))
    assert load_task_settings(same, "nominal").period == 0.02
    other = tmp_path / "other.toml"
    other.write_text(text.replace("[reproduce]\n", "[reproduce]\ncontrol_period = 0.004\n", 1))
    with pytest.raises(ConfigError, match="a pipeline has one control period"):
        load_task_settings(other, "nominal")
    args = ["reproduce", "--pipeline", str(other), "--demo", str(DEMO), "--planner", "offline"]
    res = CliRunner().invoke(cli, [*args, "--scenario", "nominal", "-o", str(tmp_path / "r")])
    assert res.exit_code == 2 and "[reproduce] control_period = 0.004 s" in res.output
