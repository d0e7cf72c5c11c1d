"""The paper's windows (§3.2) on small synthetic runs whose answers are worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_dir_fakes import run_frame, straight_demo

from posedyn_cli.geometry.quaternion import quat_from_rotvec
from posedyn_cli.io.run_dir import Subtask, events_frame
from posedyn_cli.metrics import MetricSettings, compute_run_metrics, hand_windows

EXE = int(Subtask.EXECUTE)
REACH = int(Subtask.REACH)
INTER = int(Subtask.INTERACTION)
NEW_KEYS = {
    "max_force_error_process_n",
    "max_force_error_execute_n",
    "position_max_independent_m",
    "orientation_max_independent_rad",
    "max_force_error_independent_n",
    "max_force_error_independent_at",
    "release_to_recontact_s",
}


def rot_z(deg: float) -> np.ndarray:
    return quat_from_rotvec([0.0, 0.0, math.radians(deg)])


def between(t: np.ndarray, a: float, b: float) -> np.ndarray:
    # the samples are 0.01 s apart: a half-step margin keeps each edge on its sample
    return (t >= a - 0.005) & (t < b - 0.005)


def interaction_run():
    """6 s along the straight demo (0.1 m in x) at constant speed; desired force 10 N.

    The hand grabs at 1.0 s and lets go at 2.0 s; the supervisor is in INTERACTION 1.0-1.6 s,
    toggles back to EXECUTE 1.6-1.8 s while the hand still holds the tool, reaches
    1.8-2.5 s and touches the mold again at 2.5 s (the recontact). Errors planted:
    - while held (1.0-2.5 s): 3 cm off the path, 10° turned, and 40 N in the EXECUTE toggle;
    - the start's impact, 30 N for 0.3 s; the recontact's, 25 N for 0.3 s;
    - 8 mm off the path for 0.1 s right after the recontact; 2° at 3.0-3.1 s;
    - 2 N too much at 4.0-4.1 s and 4 N too much at 5.4-5.5 s (90 % of the path).
    """
    demo = straight_demo()
    t = np.round(np.arange(600) * 0.01, 10)
    n = len(t)
    x = 0.4 + 0.1 * t / 6.0
    y = np.full(n, 0.001)
    y[between(t, 1.0, 2.5)] = 0.03
    y[between(t, 2.5, 2.6)] = 0.008
    pos = np.stack([x, y, np.full(n, 0.15)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    quat[between(t, 1.0, 2.5)] = rot_z(10.0)
    quat[between(t, 3.0, 3.1)] = rot_z(2.0)
    sub = np.full(n, EXE)
    sub[between(t, 1.0, 1.6)] = INTER
    sub[between(t, 1.8, 2.5)] = REACH
    fd = np.full(n, 10.0)
    fn = np.full(n, 10.0)
    fn[between(t, 0.0, 0.3)] = 30.0
    fn[between(t, 1.0, 1.6)] = 0.0
    fd[between(t, 1.0, 1.6)] = 0.0
    fn[between(t, 1.6, 1.8)] = 40.0
    fn[between(t, 1.8, 2.5)] = 0.0
    fd[between(t, 1.8, 2.5)] = 1.8
    fn[between(t, 2.5, 2.8)] = 25.0
    fn[between(t, 4.0, 4.1)] = 12.0
    fn[between(t, 5.4, 5.5)] = 14.0
    return run_frame(pos, quat, t, sub, fn, fd), demo


def test_hand_windows_run_from_the_grab_to_the_recontact() -> None:
    df, _ = interaction_run()
    t = df["t"].to_numpy()
    execute = df["subtask"].to_numpy() == EXE
    held, recontacts = hand_windows(t, execute, [(1.0, 2.0)])
    assert recontacts.tolist() == [250]  # the first EXECUTE sample after the let-go at 2.0 s
    assert np.array_equal(np.flatnonzero(held), np.arange(100, 250))
    # a grab after the run's end is left out; a let-go the run never reached holds to its end
    held2, rec2 = hand_windows(t, execute, [(1.0, 2.0), (10.0, 11.0)])
    assert np.array_equal(held2, held) and rec2.tolist() == [250]
    held3, rec3 = hand_windows(t, execute, [(5.0, 7.0)])
    assert rec3.tolist() == [-1] and np.array_equal(np.flatnonzero(held3), np.arange(500, 600))


def test_executing_independently_leaves_out_the_hand_and_the_contact_onsets() -> None:
    df, demo = interaction_run()
    m = compute_run_metrics(df, events_frame([]), demo, hand=[(1.0, 2.0)])
    # pose: the 3 cm and 10° while held are out; the 8 mm right after the recontact is in
    assert m["position_max_independent_m"] == pytest.approx(0.008, abs=1e-12)
    assert math.degrees(m["orientation_max_independent_rad"]) == pytest.approx(2.0, abs=1e-6)
    # force: the held 40 N, the start's and the recontact's impacts are out: the 4 N at 5.4 s
    assert m["max_force_error_independent_n"] == pytest.approx(4.0, abs=1e-12)
    assert m["max_force_error_independent_at"] == pytest.approx(0.9, abs=1e-9)
    assert m["release_to_recontact_s"] == pytest.approx([0.5])  # let go 2.0 s, back 2.5 s
    late = compute_run_metrics(df, events_frame([]), demo, hand=[(1.0, 2.0), (5.0, 7.0), (9, 9.5)])
    assert late["release_to_recontact_s"][0] == pytest.approx(0.5)
    assert len(late["release_to_recontact_s"]) == 2 and math.isnan(
        late["release_to_recontact_s"][1]
    )
    # the windows beside it: every EXECUTE sample keeps the held toggle's 30 N error, and
    # so does the motion-start window (only the run's first 0.5 s out)
    assert m["max_force_error_execute_n"] == pytest.approx(30.0)
    assert m["max_force_error_motion_start_n"] == pytest.approx(30.0)
    assert m["position_max_m"] == pytest.approx(0.03, abs=1e-12)
    # the whole process (outside INTERACTION) holds it as well
    assert m["max_force_error_process_n"] == pytest.approx(30.0)


def test_without_the_hand_independent_is_execute_after_motion_start() -> None:
    df, demo = interaction_run()
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_force_error_independent_n"] == m["max_force_error_motion_start_n"] == 30.0
    assert m["position_max_independent_m"] == pytest.approx(m["position_max_m"])
    assert m["orientation_max_independent_rad"] == pytest.approx(m["orientation_max_rad"])


def test_a_shorter_settle_time_keeps_the_recontact_impact() -> None:
    df, demo = interaction_run()
    st = MetricSettings(settle_time=0.2)
    m = compute_run_metrics(df, events_frame([]), demo, st, hand=[(1.0, 2.0)])
    # 0.2 s leaves 0.2-0.3 s of the start (20 N) and 2.7-2.8 s of the recontact (15 N)
    assert m["max_force_error_independent_n"] == pytest.approx(20.0)
    assert m["max_force_error_independent_at"] == pytest.approx(0.2 / 6.0, abs=1e-9)


def test_the_hand_changes_no_other_metric() -> None:
    df, demo = interaction_run()
    ev = events_frame([])
    with_hand = compute_run_metrics(df, ev, demo, hand=[(1.0, 2.0)])
    without = compute_run_metrics(df, ev, demo)
    assert set(with_hand) == set(without)
    for k in set(with_hand) - NEW_KEYS:
        assert with_hand[k] == without[k] or (
            isinstance(without[k], float) and math.isnan(without[k]) and math.isnan(with_hand[k])
        ), k


def nominal_run_with_a_lost_contact():
    """4 s in contact from the start, desired force 10 N: the start's impact (30 N for
    0.3 s), the contact lost 2.0-2.5 s (REACH at 0.18 x 10 N), an INTERACTION sample of
    50 N at 3.0-3.05 s, and 3 N too much at 1.0-1.1 s."""
    demo = straight_demo()
    t = np.round(np.arange(400) * 0.01, 10)
    n = len(t)
    pos = np.stack([np.linspace(0.4, 0.5, n), np.zeros(n), np.full(n, 0.15)], axis=1)
    sub = np.full(n, EXE)
    sub[between(t, 2.0, 2.5)] = REACH
    sub[between(t, 3.0, 3.05)] = INTER
    fd = np.full(n, 10.0)
    fn = np.full(n, 10.0)
    fn[between(t, 0.0, 0.3)] = 30.0
    fn[between(t, 1.0, 1.1)] = 13.0
    fn[between(t, 2.0, 2.5)] = 0.0
    fd[between(t, 2.0, 2.5)] = 1.8
    fn[between(t, 3.0, 3.05)] = 50.0
    fd[between(t, 3.0, 3.05)] = 0.0
    return run_frame(pos, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), t, sub, fn, fd), demo


def test_the_whole_process_max_keeps_the_start_and_leaves_out_the_holds() -> None:
    df, demo = nominal_run_with_a_lost_contact()
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_force_error_process_n"] == pytest.approx(20.0)  # the start's impact
    assert m["max_force_error_motion_start_n"] == pytest.approx(3.0)
    assert m["max_force_error_execute_n"] == pytest.approx(20.0)
    # the lost contact's 1.8 N (REACH) counts in the whole process, not in EXECUTE
    df.loc[df["t"] < 0.3, "fn"] = 10.0
    df.loc[df["t"].between(0.995, 1.095), "fn"] = 10.0
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_force_error_process_n"] == pytest.approx(1.8)
    assert m["max_force_error_execute_n"] == pytest.approx(0.0)


def test_a_free_start_counts_the_contact_onset_while_tracking() -> None:
    demo = straight_demo()
    t = np.round(np.arange(300) * 0.01, 10)
    n = len(t)
    pos = np.stack([np.linspace(0.4, 0.5, n), np.zeros(n), np.full(n, 0.15)], axis=1)
    sub = np.where(t < 0.995, REACH, EXE)
    fd = np.where(sub == REACH, 1.8, 10.0)
    fn = np.where(sub == REACH, 0.0, 10.0)
    fn[between(t, 1.0, 1.1)] = 25.0
    df = run_frame(pos, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), t, sub, fn, fd)
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["first_contact_time_s"] == pytest.approx(1.0)
    assert m["max_force_error_execute_n"] == pytest.approx(15.0)  # the onset is tracked
    assert m["max_force_error_n"] == pytest.approx(0.0)  # ours leaves each onset out
