"""Metrics of a task of many strokes (``StrokedPath``, ``compute_run_metrics(strokes=…)``).

Two passes of a back-and-forth demo 6 mm apart: a pose on the second pass is measured
against the second pass (the one its planner is on), not the first; the release point of
an interaction is measured on the stroke the grab interrupted.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from posedyn_cli.interfaces.events import Event
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.run_dir import events_frame
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.metrics import DemoPath, StrokedPath, compute_run_metrics

#: 10 cm out along y at x = 0, then back at x = 6 mm (a rounded 6 mm hop at the apex).
N_PASS = 101


def _demo() -> Trajectory:
    y_out = np.linspace(0.0, 0.1, N_PASS)
    out = np.column_stack([np.zeros(N_PASS), y_out, np.zeros(N_PASS)])
    back = np.column_stack([np.full(N_PASS, 0.006), y_out[::-1], np.zeros(N_PASS)])
    back[0] = [0.003, 0.1005, 0.0]  # the apex, shared by both strokes
    pos = np.vstack([out, back])
    t = np.arange(len(pos)) * 0.02
    q = np.tile([0.0, 1.0, 0.0, 0.0], (len(pos), 1))  # tool z down
    df = pose_frame(t, pos, q)
    df["fz"] = 10.0
    return Trajectory(df, "demo", {}, {})


BOUNDS = np.array([0, N_PASS, 2 * N_PASS - 1])


def _run(positions: np.ndarray, demo_index: np.ndarray, fn: float = 10.0) -> pd.DataFrame:
    n = len(positions)
    df = pose_frame(np.arange(n) * 0.02, positions, np.tile([0.0, 1.0, 0.0, 0.0], (n, 1)))
    df["fd"] = 10.0
    df["fn"] = fn
    df["subtask"] = int(Subtask.EXECUTE)
    df["demo_index"] = demo_index
    return df


def test_a_pose_is_measured_on_its_own_stroke():
    demo = _demo()
    stroked = StrokedPath(DemoPath.from_trajectory(demo), BOUNDS)
    assert stroked.n_strokes == 2
    np.testing.assert_array_equal(
        stroked.stroke_of([0.0, 50.5, 101.0, 150.0, 400.0]), [0, 0, 1, 1, 1]
    )
    # 2 mm off the first pass towards the second: nearest to the first (2 mm), but on the
    # second stroke it is 4 mm from its pass and its arc is the second pass's
    p = np.array([[0.002, 0.05, 0.0]])
    whole = DemoPath.from_trajectory(demo).project(p)
    assert whole.distance[0] == pytest.approx(0.002) and whole.arc[0] < 0.1
    on_second = stroked.project(p, [1])
    assert on_second.distance[0] == pytest.approx(0.004)
    assert on_second.arc[0] > 0.1
    assert stroked.project(p, [0]).arc[0] == pytest.approx(whole.arc[0])


@pytest.mark.parametrize("bounds", [[0, 150], [1, 101, 201], [0, 101, 101, 201], [0, 300]])
def test_bounds_that_do_not_tile_the_demo_are_refused(bounds):
    with pytest.raises(ValueError, match="stroke bounds must rise from 0 to 201"):
        StrokedPath(DemoPath.from_trajectory(_demo()), bounds)


def test_metrics_per_stroke_and_the_release_on_the_grabbed_stroke():
    demo = _demo()
    dp = demo.positions
    # the whole task travelled 1 mm off each pass towards the other pass
    pos = dp.copy()
    pos[: N_PASS + 1, 0] += 0.001
    pos[N_PASS + 1 :, 0] -= 0.001
    index = np.arange(len(pos), dtype=float)
    run = _run(pos, index)
    whole = compute_run_metrics(run, events_frame([]), demo)
    per = compute_run_metrics(run, events_frame([]), demo, strokes=BOUNDS)
    assert [s["stroke"] for s in per["strokes"]] == [0, 1]
    for s in per["strokes"]:
        assert s["position_rmse_m"] == pytest.approx(0.001, abs=2e-5)
        assert s["coverage"] == pytest.approx(1.0, abs=0.02)
        assert s["length_m"] == pytest.approx(0.1, abs=0.004)  # + half the 6 mm hop
    assert per["coverage"] == pytest.approx(whole["coverage"], abs=0.02)
    assert "strokes" not in whole
    # one stroke given: the same as none, bit for bit
    assert compute_run_metrics(run, events_frame([]), demo, strokes=[0, len(dp) - 1]) == whole

    # grabbed on the second pass at y = 5 cm, held 4 mm towards the first pass (nearest to
    # it), recontact on the second pass 1 cm further on
    grab, release, recontact = 140, 160, 170
    pos2 = dp.copy()
    pos2[release] = [0.002, dp[release - 20, 1], 0.0]
    pos2[recontact] = dp[recontact - 10]
    index2 = index.copy()
    index2[grab:recontact] = grab
    sub = np.full(len(pos2), int(Subtask.EXECUTE))
    sub[grab:release] = int(Subtask.INTERACTION)
    run2 = _run(pos2, index2)
    run2["subtask"] = sub
    t = run2["t"].to_numpy()
    events = events_frame(
        [
            Event.transition(t[grab], Subtask.EXECUTE, Subtask.INTERACTION, "grab"),
            Event.transition(t[release], Subtask.INTERACTION, Subtask.REACH, "release"),
            Event.transition(t[recontact], Subtask.REACH, Subtask.EXECUTE, "contact"),
        ]
    )
    inter = compute_run_metrics(run2, events, demo, strokes=BOUNDS)["interactions"][0]
    assert inter["stroke_grab"] == 1 and inter["stroke_recontact"] == 1
    # the release point projects on the second pass, at its sample release - 20
    arc_rel = DemoPath.from_trajectory(demo).arc[release - 20]
    assert inter["arc_release_m"] == pytest.approx(arc_rel, abs=1e-9)
    single = compute_run_metrics(run2, events, demo)["interactions"][0]
    assert single["arc_release_m"] < 0.1  # the whole path: on the first pass
