"""One outcome per run (posedyn_cli/outcome.py), on runs like the real recordings of issue 19.

The recordings: a press at one spot (the tool moves a few mm along the surface), an
operator's push in free space (no contact), a 0 s / one-row run, a stroke whose demo
includes its approach and retreat, a stroke done; and the interaction scenario whose run
ended before the scripted grab. The invariants: no run is both aborted and completed, no
run completes in under ``completion_min_duration`` or with coverage under
``completion_coverage``, a missed perturbation is said and left out of ``compare``'s means.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
from posedyn_cli.control.supervisor import SupervisorParams, initial_subtask
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.run_dir import events_frame
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.metrics import MetricSettings, compute_run_metrics
from posedyn_cli.outcome import (
    ABORTED,
    COMPLETED,
    INCOMPLETE,
    OUTCOMES,
    Outcome,
    decide_outcome,
    decide_plan_outcome,
)
from tests.run_dir_fakes import make_run_dir, run_frame

ID = np.array([1.0, 0.0, 0.0, 0.0])
EXECUTE, REACH = int(Subtask.EXECUTE), int(Subtask.REACH)


def _demo(positions: np.ndarray, duration: float) -> Trajectory:
    n = len(positions)
    t = np.linspace(0.0, duration, n)
    return Trajectory(pose_frame(t, positions, np.tile(ID, (n, 1))), kind="demo")


def _run(
    positions: np.ndarray, dt: float, subtask: np.ndarray | int, fn: np.ndarray | float
) -> pd.DataFrame:
    n = len(positions)
    sub = np.broadcast_to(np.asarray(subtask), (n,))
    force = np.broadcast_to(np.asarray(fn, dtype=float), (n,))
    return run_frame(positions, np.tile(ID, (n, 1)), np.arange(n) * dt, sub, force, force)


def _line(a: tuple[float, float, float], b: tuple[float, float, float], n: int) -> np.ndarray:
    return np.linspace(a, b, n)


def _outcome(
    run: pd.DataFrame,
    demo: Trajectory,
    end_state: str = "done",
    reason: str | None = None,
    grabs: tuple[float, ...] = (),
) -> tuple[Outcome, dict]:
    m = compute_run_metrics(run, events_frame([]), demo)
    out = decide_outcome(end_state, reason, m, MetricSettings(), grabs)
    return out, m


# the recordings ---------------------------------------------------------------------------

#: a press at one spot: down onto the table, 12 mm of drift along it while pressing
PRESS_DEMO = _demo(_line((0.4, 0.0, 0.15), (0.412, 0.0, 0.15), 60), 6.0)
#: a stroke along the surface, 10 cm in 5 s
STROKE_DEMO = _demo(_line((0.4, 0.0, 0.15), (0.5, 0.0, 0.15), 101), 5.0)
#: the same stroke with its 5 cm approach and 5 cm retreat recorded
APPROACH_DEMO = _demo(
    np.concatenate(
        [
            _line((0.4, 0.0, 0.2), (0.4, 0.0, 0.15), 50)[:-1],
            _line((0.4, 0.0, 0.15), (0.5, 0.0, 0.15), 101)[:-1],
            _line((0.5, 0.0, 0.15), (0.5, 0.0, 0.2), 50),
        ]
    ),
    10.0,
)
#: an operator's upward push in free space, 30 cm
PUSH_DEMO = _demo(_line((0.4, 0.0, 0.15), (0.4, 0.0, 0.45), 80), 4.0)


def _press_run() -> pd.DataFrame:
    # presses at the demo's end point for 5 s: arrives, traverses nothing
    return _run(np.tile([0.411, 0.0, 0.15], (250, 1)), 0.02, EXECUTE, 12.0)


def _stroke_run() -> pd.DataFrame:
    return _run(_line((0.4, 0.0005, 0.15), (0.5, 0.0005, 0.15), 250), 0.02, EXECUTE, 10.0)


def _push_run() -> pd.DataFrame:
    return _run(_line((0.4, 0.0, 0.15), (0.4, 0.0, 0.45), 200), 0.02, REACH, 0.0)


def _approach_run() -> pd.DataFrame:
    pos = APPROACH_DEMO.positions + [0.0, 0.0005, 0.0]
    on = np.isclose(pos[:, 2], 0.15)
    return _run(pos, 0.05, np.where(on, EXECUTE, REACH), np.where(on, 10.0, 0.0))


def test_a_press_at_one_spot_reaches_the_end_and_is_not_completed() -> None:
    out, m = _outcome(_press_run(), PRESS_DEMO)
    assert m["end_reached"] and m["coverage"] < 0.01
    assert out.kind == INCOMPLETE and not out.completed and not out.aborted
    assert "of the demo path traversed in contact" in out.reason
    assert "completion_coverage 90 %" in out.reason


def test_a_push_in_free_space_is_not_completed() -> None:
    out, m = _outcome(_push_run(), PUSH_DEMO)
    assert m["end_reached"] and m["coverage"] == 0.0
    assert out.kind == INCOMPLETE and "0.0 % of the demo path" in out.reason


def test_a_zero_second_run_is_never_completed_and_is_left_out() -> None:
    one_row = _run(np.array([[0.5, 0.0, 0.15]]), 0.02, EXECUTE, 10.0)
    out, m = _outcome(one_row, STROKE_DEMO)
    assert m["duration_s"] == 0.0 and m["end_reached"]
    assert out.kind == INCOMPLETE
    assert "ended after 0.00 s, under completion_min_duration 1 s" in out.reason
    assert out.unusable_reason is not None and "0.00 s" in out.unusable_reason


def test_a_short_stroke_is_not_completed_however_well_it_follows() -> None:
    fast = _run(_line((0.4, 0.0005, 0.15), (0.5, 0.0005, 0.15), 40), 0.02, EXECUTE, 10.0)
    out, m = _outcome(fast, STROKE_DEMO)
    assert m["coverage"] > 0.95 and m["end_reached"] and m["duration_s"] < 1.0
    assert out.kind == INCOMPLETE and "completion_min_duration" in out.reason


def test_a_stroke_with_its_approach_and_retreat_says_how_much_was_in_contact() -> None:
    out, m = _outcome(_approach_run(), APPROACH_DEMO)
    # the stroke is half the demo path; the approach and retreat are in free space
    assert 0.45 < m["coverage"] < 0.55
    assert out.kind == INCOMPLETE and f"{100 * m['coverage']:.1f} %" in out.reason


def test_a_stroke_pressed_deeper_than_recorded_still_traverses_the_path() -> None:
    # 10 mm along +z_E (into the surface) below the recorded path: the depth is the tool's
    # compliance or the mold's height, not a departure from the path
    deep = _stroke_run()
    deep["z"] += 0.010
    deep["fn"] = 12.0
    m = compute_run_metrics(deep, events_frame([]), STROKE_DEMO)
    full = compute_run_metrics(
        deep, events_frame([]), STROKE_DEMO, MetricSettings(completion_axes="all")
    )
    assert m["coverage"] > 0.95 and full["coverage"] == 0.0
    assert (
        m["position_rmse_m"] == pytest.approx(full["position_rmse_m"])
        and m["position_rmse_m"] > 0.009
    )
    sideways = _stroke_run()
    sideways["y"] += 0.010
    assert compute_run_metrics(sideways, events_frame([]), STROKE_DEMO)["coverage"] == 0.0


def test_a_stroke_done_is_completed() -> None:
    out, m = _outcome(_stroke_run(), STROKE_DEMO)
    assert out.kind == COMPLETED and out.completed and not out.aborted
    assert out.unusable_reason is None and out.perturbation_missed is None
    assert f"{100 * m['coverage']:.1f} %" in out.reason


def test_an_aborted_run_is_never_completed_even_at_the_end() -> None:
    reason = "contact force 52.1 N over the sensor range (50 N)"
    out, m = _outcome(_stroke_run(), STROKE_DEMO, "aborted", reason)
    assert m["end_reached"] and m["coverage"] > 0.9
    assert out.kind == ABORTED and out.aborted and not out.completed
    assert out.reason == f"safety stop: {reason}"
    doc = out.as_metrics()
    assert doc["aborted"] is True and doc["completed"] is False and doc["outcome"] == ABORTED


def test_the_time_limit_is_incomplete_with_its_reason() -> None:
    half = _run(_line((0.4, 0.0, 0.15), (0.45, 0.0, 0.15), 250), 0.02, EXECUTE, 10.0)
    limit = "time limit: task not completed within 25.0 s"
    out, _ = _outcome(half, STROKE_DEMO, "incomplete", limit)
    assert out.kind == INCOMPLETE and limit in out.reason
    assert "end point not reached (50.0 mm from it" in out.reason


def test_a_grab_after_the_run_ended_is_a_missed_perturbation() -> None:
    # the case: the run ended at 2.82 s, the scripted grab was at 2.85 s
    run = _run(_line((0.4, 0.0005, 0.15), (0.5, 0.0005, 0.15), 142), 0.02, EXECUTE, 10.0)
    out, m = _outcome(run, STROKE_DEMO, grabs=(2.85,))
    assert m["duration_s"] == pytest.approx(2.82) and m["n_interactions"] == 0
    assert out.perturbation_missed is True
    assert "perturbation never happened" in out.reason and "2.85 s" in out.reason
    assert out.unusable_reason is not None and "2.82 s" in out.unusable_reason
    happened, _ = _outcome(run, STROKE_DEMO, grabs=(1.0,))
    assert happened.perturbation_missed is False and happened.unusable_reason is None


@pytest.mark.parametrize("end_state", ["done", "incomplete", "aborted"])
def test_no_outcome_breaks_the_invariants(end_state: str) -> None:
    st = MetricSettings()
    grid = itertools.product(
        [0.0, 0.005, 0.5, 0.89, 0.9, 1.0, float("nan")],  # coverage
        [0.0, 0.5, 0.999, 1.0, 30.0, float("nan")],  # duration
        [True, False],  # end reached
    )
    seen = set()
    for coverage, duration, reached in grid:
        m = {
            "coverage": coverage,
            "duration_s": duration,
            "end_reached": reached,
            "final_distance_m": 0.001 if reached else 0.02,
        }
        out = decide_outcome(end_state, "why", m, st)
        doc = out.as_metrics()
        seen.add(out.kind)
        assert out.kind in OUTCOMES and "\n" not in out.reason and out.reason
        assert not (doc["aborted"] and doc["completed"])
        if out.completed:
            assert coverage >= st.completion_coverage
            assert duration >= st.completion_min_duration and reached
        assert out.aborted == (end_state == "aborted")
    assert seen == ({ABORTED} if end_state == "aborted" else {COMPLETED, INCOMPLETE})


def test_the_thresholds_are_pipeline_keys() -> None:
    out, _ = _outcome(_press_run(), PRESS_DEMO)
    m = compute_run_metrics(_press_run(), events_frame([]), PRESS_DEMO)
    lax = decide_outcome("done", None, m, MetricSettings(completion_coverage=1e-9))
    assert out.kind == INCOMPLETE and lax.kind == INCOMPLETE  # coverage 0 is under any
    stroke = compute_run_metrics(_stroke_run(), events_frame([]), STROKE_DEMO)
    strict = decide_outcome("done", None, stroke, MetricSettings(completion_min_duration=60.0))
    assert strict.kind == INCOMPLETE and "completion_min_duration 60 s" in strict.reason
    with pytest.raises(ValueError, match="completion_coverage"):
        MetricSettings(completion_coverage=1.5)


# where a run starts ----------------------------------------------------------------------


def test_a_run_starts_in_reach_off_the_surface_and_in_execute_on_it() -> None:
    p = SupervisorParams()
    assert initial_subtask(0.0, p) == Subtask.REACH  # 24 cm above the table
    assert initial_subtask(p.contact_force - 0.01, p) == Subtask.REACH
    assert initial_subtask(p.contact_force, p) == Subtask.EXECUTE
    assert initial_subtask(12.0, p) == Subtask.EXECUTE


# plan ------------------------------------------------------------------------------------


def test_a_one_step_plan_is_never_completed() -> None:
    one = decide_plan_outcome(True, 1, 0.001)
    assert one.kind == INCOMPLETE and "first step" in one.reason
    assert decide_plan_outcome(True, 300, 0.001).completed
    assert not decide_plan_outcome(False, 300, 0.05).completed


# compare ---------------------------------------------------------------------------------


def _compare(dirs: list[Path], out: Path, *extra: str):
    return CliRunner().invoke(cli, ["compare", *map(str, dirs), "-o", str(out), *extra])


def test_compare_leaves_a_missed_perturbation_and_a_zero_second_run_out(tmp_path: Path) -> None:
    good = [
        make_run_dir(
            tmp_path / f"ds-interaction-{i}",
            "ds",
            "interaction",
            seed=i,
            overrides={"force_rmse_n": 1.0 + 0.2 * i},
        )
        for i in range(2)
    ]
    missed_doc = decide_outcome(
        "done",
        None,
        {"duration_s": 2.82, "coverage": 0.95, "end_reached": True, "final_distance_m": 0.001},
        grab_times=(2.85,),
    ).as_metrics()
    missed = make_run_dir(
        tmp_path / "ds-interaction-9",
        "ds",
        "interaction",
        seed=9,
        overrides={**missed_doc, "force_rmse_n": 50.0, "duration_s": 2.82},
    )
    zero_doc = decide_outcome(
        "done",
        None,
        {"duration_s": 0.0, "coverage": 0.0, "end_reached": True, "final_distance_m": 0.0},
    ).as_metrics()
    zero = make_run_dir(
        tmp_path / "ds-nominal-0",
        "ds",
        "nominal",
        overrides={**zero_doc, "force_rmse_n": 70.0, "duration_s": 0.0},
    )
    out = tmp_path / "comparison.md"
    res = _compare([*good, missed, zero], out, "--csv", str(tmp_path / "c.csv"))
    assert res.exit_code == 0, res.output
    md = out.read_text()
    results = md.split("## Results")[1].split("## ")[0]
    table = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in results.splitlines()
        if line.startswith("| ")
    ]
    cols, rows = table[0], {(r[0], r[1]): r for r in table[1:]}
    inter = rows[("ds", "interaction")]
    assert inter[cols.index("runs")] == "2" and inter[cols.index("left out")] == "1"
    # the mean is over the two usable runs only (1.0 and 1.2 N), not the 50 N of the third
    assert inter[cols.index("force RMSE (N)")] == "1.10 ± 0.14"
    nominal = rows[("ds", "nominal")]
    assert nominal[cols.index("runs")] == "0" and nominal[cols.index("left out")] == "1"
    assert nominal[cols.index("force RMSE (N)")] == "—"
    assert "## Runs left out" in md and "ds-interaction-9" in md
    assert "perturbation never happened" in md and "(first at 2.85 s)" in md
    assert "ended after 0.00 s" in md
    frame = pd.read_csv(tmp_path / "c.csv")
    assert frame.set_index("scenario").loc["interaction", "left_out"] == 1
    # golden metrics are made from usable runs only
    res = _compare([*good, missed], tmp_path / "g.md", "--write-golden", str(tmp_path / "g.toml"))
    assert res.exit_code == 1 and "left out of the means" in res.output
    assert not (tmp_path / "g.toml").exists()


def test_compare_lists_incomplete_runs_with_their_reason(tmp_path: Path) -> None:
    doc = decide_outcome(
        "done",
        None,
        {"duration_s": 5.0, "coverage": 0.03, "end_reached": True, "final_distance_m": 0.001},
    ).as_metrics()
    run = make_run_dir(tmp_path / "ds-nominal-0", "ds", "nominal", overrides=doc)
    done = make_run_dir(tmp_path / "ds-nominal-1", "ds", "nominal", seed=1)
    out = tmp_path / "comparison.md"
    res = _compare([run, done], out)
    assert res.exit_code == 0, res.output
    md = out.read_text()
    assert "| ds | nominal | 2 | 0 |" in md  # incomplete runs are usable: averaged in
    assert "## Incomplete runs" in md and "3.0 % of the demo path" in md
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["outcome"] == INCOMPLETE and metrics["completed"] is False
    assert "ds-nominal-1" not in md.split("## Incomplete runs")[1].split("##")[0]


# through reproduce, in the cell -----------------------------------------------------------


@pytest.mark.slow
def test_a_demo_that_starts_above_the_surface_starts_the_run_in_reach(tmp_path: Path) -> None:
    from posedyn_cli.geometry.quaternion import rotation_matrix
    from posedyn_cli.io.trajectory import read_trajectory, write_trajectory
    from tests.reproduce_fixtures import make_demo, make_pipeline

    pipeline = make_pipeline(tmp_path / "pipeline.toml")
    demo_path = make_demo(tmp_path, pipeline, duration=2.0)
    demo = read_trajectory(demo_path)
    # the recording begins with its approach: 2 cm back along the tool axis, no force
    n_app, dt = 25, float(demo.t[1] - demo.t[0])
    z0 = rotation_matrix(demo.quaternions[0])[:, 2]
    s = np.linspace(1.0, 0.0, n_app, endpoint=False)[:, None]
    approach = demo.positions[0] - 0.02 * s * z0
    wrench = np.zeros((n_app, 6))
    t = np.arange(n_app + len(demo)) * dt
    df = pose_frame(
        t,
        np.vstack([approach, demo.positions]),
        np.vstack([np.tile(demo.quaternions[0], (n_app, 1)), demo.quaternions]),
        **{
            c: np.concatenate([wrench[:, i], demo.wrench[:, i]])
            for i, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))
        },
    )
    above = write_trajectory(tmp_path / "above.parquet", df, kind="demo", wrench_frame="E")
    for name, path, start in (("on", demo_path, "execute"), ("above", above, "reach")):
        out = tmp_path / f"run-{name}"
        res = CliRunner().invoke(
            cli,
            [
                "reproduce",
                "--pipeline",
                str(pipeline),
                "--demo",
                str(path),
                "--planner",
                "offline",
                "--scenario",
                "nominal",
                "-o",
                str(out),
                "--no-progress",
            ],
        )
        assert res.exit_code == 0, res.output
        m = json.loads((out / "metrics.json").read_text())
        assert m["extra"]["initial_subtask"] == start, name
        run = pd.read_parquet(out / "run.parquet")
        first = Subtask.EXECUTE if start == "execute" else Subtask.REACH
        assert int(run["subtask"].iloc[0]) == int(first)
        assert not (m["completed"] and m["aborted"])
        if start == "reach":
            assert m["extra"]["start_contact_force_n"] < 3.0
            ev = pd.read_parquet(out / "events.parquet")
            moves = ev[ev["kind"] == "transition"]
            assert (int(moves["from_subtask"].iloc[0]), int(moves["to_subtask"].iloc[0])) == (
                int(Subtask.REACH),
                int(Subtask.EXECUTE),
            )
        else:
            assert m["extra"]["start_contact_force_n"] >= 3.0
