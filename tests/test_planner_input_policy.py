"""One planner-input policy (``[reproduce] planner_input``): measured, force-compensated or
force-controlled; the older ``normal_axis = "force"`` spells the last, and the two
mechanisms together are refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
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
