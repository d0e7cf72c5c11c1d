"""The messages of issue 19, item 6: the still-tail advice after --contact-only, the force
warning and the summary on the same quantity, the shortest demo, the free-start refusal's
exit code."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner, Result
from ur_recordings import (
    recording_from_path,
    table_recording,
    table_stroke,
    tool_down_quats,
    write_ur_rtde,
)

from posedyn_cli.cli import cli
from posedyn_cli.learning.settings import MIN_DEMO_DURATION, MIN_DEMO_SAMPLES

REPO = Path(__file__).resolve().parents[1]


def _run(*args: object) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def _held_stroke() -> object:
    """A table stroke whose last 2.5 s the tool holds still, pressing."""
    p_m, _ = table_stroke()
    p = p_m + np.array([0.5, 0.0, 0.1])
    n_hold = 100
    p = np.vstack([p, np.repeat(p[-1:], n_hold, axis=0)])
    t = np.concatenate([np.linspace(0.0, 6.0, len(p_m)), 6.0 + 0.025 * np.arange(1, n_hold + 1)])
    q = tool_down_quats(np.tile([0.0, 1.0, 0.0], (len(p), 1)))
    return recording_from_path(t, p, q, np.tile([0.0, 0.0, 1.0], (len(p), 1)), seed=5)


def test_the_still_tail_advice_after_contact_only_names_only_t_end(tmp_path) -> None:
    src = write_ur_rtde(tmp_path / "rec.csv", _held_stroke())
    res = _run("import-rtde", src, "-o", tmp_path / "d.parquet", "--contact-only")
    assert res.exit_code == 0, res.output
    (line,) = [ln for ln in res.stderr.splitlines() if "is still for the last" in ln]
    assert line.endswith("(crop it with --t-end)")
    # without --contact-only both crops still help
    res = _run("import-rtde", src, "-o", tmp_path / "e.parquet")
    (line,) = [ln for ln in res.stderr.splitlines() if "is still for the last" in ln]
    assert line.endswith("(crop it with --t-end or --contact-only)")


def test_the_force_warning_and_the_summary_report_the_same_fz(tmp_path) -> None:
    src = write_ur_rtde(tmp_path / "rec.csv", table_recording(seed=1))
    res = _run("import-rtde", src, "-o", tmp_path / "d.parquet")
    assert res.exit_code == 0, res.output
    summary = re.search(r"normal force fz (-?[\d.]+) to (-?[\d.]+) N", res.stdout)
    warning = re.search(r"warning: normal force fz up to (-?[\d.]+) N", res.stderr)
    assert summary is not None and warning is not None, res.output
    assert warning.group(1) == summary.group(2)
    assert float(warning.group(1)) > 50.0


@pytest.mark.parametrize(
    ("rows", "period"),
    [(2, 0.01), (MIN_DEMO_SAMPLES - 1, 0.002), (MIN_DEMO_SAMPLES, MIN_DEMO_DURATION / 20)],
    ids=["2 rows over 0.01 s", "9 rows", "10 rows over 0.025 s"],
)
def test_a_recording_shorter_than_a_demo_is_refused(tmp_path, rows, period) -> None:
    t = 1700000000.0 + period * np.arange(rows)
    cols = {"timestamp": t}
    s = np.linspace(0.0, 1.0, rows)
    pose = [0.4 + 0.1 * s, 0.1 * s, np.full(rows, 0.2), np.full(rows, np.pi), 0 * s, 0 * s]
    cols |= {f"actual_TCP_pose_{i}": v for i, v in enumerate(pose)}
    cols |= {f"actual_TCP_force_{i}": np.full(rows, -10.0 if i == 2 else 0.0) for i in range(6)}
    src = tmp_path / "short.csv"
    pd.DataFrame(cols).to_csv(src, index=False)
    out = tmp_path / "d.parquet"
    res = _run("import-rtde", src, "-o", out)
    assert res.exit_code == 1, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {src}: {rows} samples over")
    assert (
        f"too short for a demo: expected at least {MIN_DEMO_SAMPLES} samples over "
        f"{MIN_DEMO_DURATION:g} s"
    ) in err[0]
    assert not out.exists()


def test_a_start_the_arm_cannot_take_is_bad_data_for_free_start_too(tmp_path) -> None:
    text = (REPO / "pipelines" / "layup.toml").read_text()
    text = text.replace("start_offset = 0.04", "start_offset = 0.5")
    text = text.replace("start_shift = [0.03, 0.0, 0.0]", "start_shift = [0.5, 0.5, 0.0]")
    text = text.replace('"../datasets/mold.stl"', f'"{REPO / "datasets" / "mold.stl"}"')
    pipe = tmp_path / "far.toml"
    pipe.write_text(text)
    demo = REPO / "datasets" / "demos" / "layup-demo2.parquet"
    out = tmp_path / "run"
    res = _run(
        "reproduce", "--pipeline", pipe, "--demo", demo, "--planner", "offline",
        "--scenario", "free-start", "-o", out,
    )  # fmt: skip
    assert res.exit_code == 1, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {demo}: the run starts")
    assert "[scenarios.free-start]" in err[0] and "which the arm cannot take" in err[0]
    assert not out.exists()
