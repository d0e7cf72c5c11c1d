"""Behaviour of the run metrics and the demo path that mutation testing found unchecked.

Every scalar of :func:`compute_run_metrics` on one hand-worked run whose clock does not
start at 0, and the input checks and projections of :class:`DemoPath`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_dir_fakes import run_frame, straight_demo

from posedyn_cli.geometry.quaternion import quat_from_rotvec
from posedyn_cli.io.run_dir import Event, Subtask, events_frame
from posedyn_cli.metrics import DemoPath, MetricSettings, compute_run_metrics, covered_length


def _late_run():
    """40 samples at 20 Hz from t = 5 s: 10 reaching, then 30 executing 1 mm beside the demo.

    In EXECUTE, fn − fd is 0.2 N except 1.2 N at sample 30, and sample 25 is turned by 10°.
    """
    demo = straight_demo()
    n = 40
    t = 5.0 + np.arange(n) * 0.05
    pos = np.stack([np.linspace(0.4, 0.5, n), np.full(n, 0.001), np.full(n, 0.15)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    quat[25] = quat_from_rotvec([0.0, 0.0, math.radians(10.0)])
    sub = np.array([int(Subtask.REACH)] * 10 + [int(Subtask.EXECUTE)] * 30)
    fd = np.full(n, 10.0)
    fn = np.where(sub == int(Subtask.EXECUTE), 10.2, 0.0)
    fn[30] = 11.2
    return run_frame(pos, quat, t, sub, fn=fn, fd=fd), demo


def test_every_scalar_of_a_late_starting_run() -> None:
    df, demo = _late_run()
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["n_samples"] == 40
    assert m["duration_s"] == pytest.approx(39 * 0.05)
    assert m["execute_time_s"] == pytest.approx(30 * 0.05)
    assert m["first_contact_time_s"] == pytest.approx(10 * 0.05)
    assert m["contact_onsets"] == 1
    assert m["orientation_max_rad"] == pytest.approx(math.radians(10.0), abs=1e-9)
    assert m["force_bias_n"] == pytest.approx((29 * 0.2 + 1.2) / 30)
    assert m["max_force_error_n"] == pytest.approx(1.2)
    # the late 11.2 N is outside the first 0.5 s of the contact: not an impact
    assert m["max_impact_force_n"] == pytest.approx(10.2)
    assert m["impact_ratio"] == pytest.approx(1.02)
    assert m["final_distance_m"] == pytest.approx(0.001, abs=1e-12)
    assert m["end_reached"] is True
    assert m["demo_length_m"] == pytest.approx(0.1)
    assert m["n_interactions"] == 0 and math.isnan(m["resume_distance_max_m"])


def test_a_single_sample_run_and_an_empty_one() -> None:
    df, demo = _late_run()
    one = compute_run_metrics(df.iloc[[20]].reset_index(drop=True), events_frame([]), demo)
    assert one["n_samples"] == 1 and one["duration_s"] == 0.0
    assert one["execute_time_s"] == 0.0
    with pytest.raises(ValueError, match="^run_df has no rows$"):
        compute_run_metrics(df.iloc[:0], events_frame([]), demo)


def test_demo_path_checks_its_input() -> None:
    DemoPath([[0.0, 0, 0], [1, 0, 0]])  # two samples are enough
    for bad in ([[0.0, 0, 0]], [[0.0, 0], [1, 0]], [[[0.0, 0, 0]], [[1, 0, 0]]]):
        with pytest.raises(ValueError, match=r"^demo positions must have shape \(N>=2, 3\)"):
            DemoPath(bad)
    with pytest.raises(ValueError, match=r"^demo quaternions must have shape \(2, 4\), got"):
        DemoPath([[0.0, 0, 0], [1, 0, 0]], [[1.0, 0, 0, 0]])
    with pytest.raises(ValueError, match="^this DemoPath has no orientations$"):
        DemoPath([[0.0, 0, 0], [1, 0, 0]]).orientation_at([0], [0.5])


def test_demo_orientations_are_normalised_per_sample() -> None:
    path = DemoPath([[0.0, 0, 0], [1, 0, 0]], [[2.0, 0, 0, 0], [0.0, 0, 0, 3.0]])
    assert np.allclose(path.quaternions, [[1.0, 0, 0, 0], [0, 0, 0, 1.0]])
    mid = path.orientation_at([0], [0.5])
    assert np.allclose(mid, [[np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]])


def test_projection_finds_the_segment_before_a_dense_cluster() -> None:
    # the four samples nearest to the query all lie beyond the long first segment
    p = [[0.0, 0, 0], [1.0, 0, 0], [1.01, 0, 0], [1.02, 0, 0], [1.03, 0, 0], [1.04, 0, 0]]
    proj = DemoPath(p).project([0.9, 0.01, 0.0])  # one point as a flat (3,) array
    assert proj.segment.tolist() == [0] and proj.segment.dtype == np.int64
    assert np.allclose(proj.distance, [0.01]) and np.allclose(proj.point, [[0.9, 0, 0]])
    assert np.allclose(proj.arc, [0.9]) and np.allclose(proj.sample_index, [0.9])


def test_interaction_times_and_impact_of_a_recontact() -> None:
    demo = straight_demo()
    t = np.arange(0, 6.0, 0.01)
    n = len(t)
    x = np.interp(t, [0.0, 1.0, 2.0, 3.0, 6.0], [0.40, 0.43, 0.435, 0.445, 0.50])
    pos = np.stack([x, np.zeros(n), np.full(n, 0.15)], axis=1)
    sub = np.full(n, int(Subtask.EXECUTE))
    sub[(t >= 1.0) & (t < 2.0)] = int(Subtask.INTERACTION)
    sub[(t >= 2.0) & (t < 3.0)] = int(Subtask.REACH)
    ex, inter, reach = int(Subtask.EXECUTE), int(Subtask.INTERACTION), int(Subtask.REACH)
    # the events arrive out of order: they are sorted by time
    events = events_frame(
        [
            Event(3.0, "transition", reach, ex, "|f_z| >= 3 N"),
            Event(1.0, "transition", ex, inter, "|f_y| > 8 N"),
            Event(2.0, "transition", inter, reach, "released"),
        ]
    )
    fn = np.where(sub == ex, 10.0, 0.0)
    fn[(t >= 3.1) & (t < 3.2)] = 25.0  # an impact right after the recontact
    df = run_frame(pos, np.tile([1.0, 0, 0, 0], (n, 1)), t, sub, fn, np.full(n, 10.0))
    m = compute_run_metrics(df, events, demo)
    (i,) = m["interactions"]
    assert i["t_grab_s"] == pytest.approx(1.0) and i["t_release_s"] == pytest.approx(2.0)
    assert i["t_recontact_s"] == pytest.approx(3.0)
    assert m["contact_onsets"] == 2
    assert m["max_impact_force_n"] == pytest.approx(25.0)
    assert m["impact_ratio"] == pytest.approx(2.5)


def _quarter_second_run(
    fn: np.ndarray, fd: np.ndarray, sub: np.ndarray, y_last: float = 0.0
) -> tuple:
    """A run on the straight demo at t = 0, 0.25, 0.5, ... (exact in binary)."""
    demo = straight_demo()
    n = len(sub)
    t = 0.25 * np.arange(n)
    pos = np.stack([np.linspace(0.4, 0.5, n), np.zeros(n), np.full(n, 0.15)], axis=1)
    pos[-1, 1] = y_last
    df = run_frame(pos, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), t, sub, fn=fn, fd=fd)
    return df, demo


EXE, REACH_CODE = int(Subtask.EXECUTE), int(Subtask.REACH)


def test_settle_time_boundary_and_impact_windows() -> None:
    # EXECUTE from t = 0.25; the sample at t = 0.75 is exactly settle_time (0.5 s) after it:
    # settled (in the max force error), no longer in the impact window
    sub = np.array([REACH_CODE] + [EXE] * 6)
    fd = np.full(7, 10.0)
    fn = np.array([0.0, 12.0, 11.0, 14.0, 10.5, 10.5, 10.5])
    df, demo = _quarter_second_run(fn, fd, sub)
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_force_error_n"] == pytest.approx(4.0)
    assert m["max_impact_force_n"] == pytest.approx(12.0)
    assert m["impact_ratio"] == pytest.approx(1.2)


def test_impact_ratio_needs_a_positive_desired_force() -> None:
    sub = np.array([REACH_CODE] + [EXE] * 6)
    fn = np.full(7, 5.0)
    df, demo = _quarter_second_run(fn, np.zeros(7), sub)
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_impact_force_n"] == pytest.approx(5.0) and math.isnan(m["impact_ratio"])
    # a small desired force (below 1 N) still gives a ratio
    df, demo = _quarter_second_run(fn, np.full(7, 0.5), sub)
    assert compute_run_metrics(df, events_frame([]), demo)["impact_ratio"] == pytest.approx(10.0)


def test_contact_force_and_completion_thresholds_are_inclusive() -> None:
    sub = np.array([EXE] * 5)
    # exactly 3 N (the contact force) counts as in contact; the last sample is exactly
    # 3 mm (the completion tolerance) beside the demo's end
    df, demo = _quarter_second_run(np.full(5, 3.0), np.full(5, 3.0), sub, y_last=0.003)
    m = compute_run_metrics(df, events_frame([]), demo, MetricSettings(max_arc_step=0.05))
    assert m["final_distance_m"] == 0.003 and m["end_reached"] is True
    assert m["coverage"] == pytest.approx(1.0)


def test_a_run_without_contact_has_nan_metrics_and_no_warnings() -> None:
    import warnings

    sub = np.array([REACH_CODE] * 5)
    df, demo = _quarter_second_run(np.zeros(5), np.zeros(5), sub)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = compute_run_metrics(df, events_frame([]), demo)
    for key in (
        "position_rmse_m",
        "force_rmse_n",
        "force_bias_n",
        "max_impact_force_n",
        "impact_ratio",
        "orientation_rmse_rad",
    ):
        assert isinstance(m[key], float) and math.isnan(m[key]), key


def test_recontact_is_the_entry_into_execute_after_the_release() -> None:
    demo = straight_demo()
    t = np.arange(0.0, 6.0, 0.01)
    n = len(t)
    x = np.interp(t, [0.0, 6.0], [0.40, 0.50])
    pos = np.stack([x, np.zeros(n), np.full(n, 0.15)], axis=1)
    inter = int(Subtask.INTERACTION)
    sub = np.full(n, EXE)
    sub[t < 0.5] = REACH_CODE
    sub[(t >= 1.0) & (t < 2.0)] = inter
    sub[(t >= 2.0) & (t < 3.0)] = REACH_CODE
    events = events_frame(
        [
            Event(0.5, "transition", REACH_CODE, EXE, "contact"),
            Event(1.0, "transition", EXE, inter, "grab"),
            Event(2.0, "transition", inter, REACH_CODE, "released"),
            Event(3.0, "transition", REACH_CODE, EXE, "contact"),
        ]
    )
    df = run_frame(pos, np.tile([1.0, 0, 0, 0], (n, 1)), t, sub, np.full(n, 10.0), np.full(n, 10.0))
    (i,) = compute_run_metrics(df, events, demo)["interactions"]
    assert i["t_recontact_s"] == pytest.approx(3.0)
    assert i["resume_distance_m"] == pytest.approx(0.1 / 6.0, abs=2e-3)


def test_a_grab_held_to_the_end_has_no_release_arc() -> None:
    df, demo = _late_run()
    inter = int(Subtask.INTERACTION)
    events = events_frame([Event(6.0, "transition", EXE, inter, "grab")])
    (i,) = compute_run_metrics(df, events, demo)["interactions"]
    assert math.isnan(i["t_release_s"]) and math.isnan(i["arc_release_m"])
    assert math.isnan(i["arc_recontact_m"]) and math.isfinite(i["arc_grab_m"])


def test_an_event_at_or_after_the_last_sample_takes_the_last_arc() -> None:
    df, demo = _late_run()
    inter = int(Subtask.INTERACTION)
    t_last = float(df["t"].iloc[-1])
    events = events_frame(
        [
            Event(t_last, "transition", EXE, inter, "grab"),
            Event(t_last + 1.0, "transition", inter, -1, "stopped"),
        ]
    )
    (i,) = compute_run_metrics(df, events, demo)["interactions"]
    assert i["arc_grab_m"] == pytest.approx(0.1, abs=1e-9)  # the run ends at the demo's end
    events = events_frame([Event(t_last + 0.5, "transition", EXE, inter, "grab")])
    (i,) = compute_run_metrics(df, events, demo)["interactions"]
    assert i["arc_grab_m"] == pytest.approx(0.1, abs=1e-9)


def test_covered_length_of_backward_steps_single_pairs_and_the_step_limit() -> None:
    # a step exactly max_step long counts; one pair alone counts
    assert covered_length([0.0, 0.01], [True, True], 0.01) == pytest.approx(0.01)
    assert covered_length([0.0, 0.005], [True, True], 0.01) == pytest.approx(0.005)
    # a jump back, then small steps: only the small steps count
    assert covered_length([0.05, 0.0, 0.001, 0.002], [True] * 4, 0.01) == pytest.approx(0.002)
    assert covered_length([0.0, 0.004, 0.003, 0.006], [True] * 4, 0.01) == pytest.approx(0.006)


def test_the_paper_s_windows_over_all_samples_and_outside_interaction() -> None:
    # 0.25 s samples from t = 3: reach, execute, a hand holding the tool, execute again
    demo = straight_demo()
    n = 12
    t = 3.0 + 0.25 * np.arange(n)
    pos = np.stack([np.linspace(0.4, 0.5, n), np.full(n, 0.002), np.full(n, 0.15)], axis=1)
    pos[6:9, 1] = 0.02  # pulled 2 cm aside while held
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    quat[7] = quat_from_rotvec([0.0, 0.0, math.radians(20.0)])
    inter = int(Subtask.INTERACTION)
    sub = np.array([REACH_CODE] * 2 + [EXE] * 4 + [inter] * 3 + [EXE] * 3)
    fd = np.full(n, 10.0)
    fn = np.full(n, 10.0)
    fn[2] = 13.0  # at t = 3.5 s: exactly settle_time after the start, counted
    fn[1] = 16.0  # reaching, before the settle time: not in the motion-start window
    fn[7] = 40.0  # held: left out of the process window
    df = run_frame(pos, quat, t, sub, fn=fn, fd=fd)
    m = compute_run_metrics(df, events_frame([]), demo)
    err = np.full(n, 0.002)
    err[6:9] = 0.02
    assert m["position_rmse_all_m"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-6)
    assert m["position_max_all_m"] == pytest.approx(0.02, rel=1e-6)
    assert m["position_rmse_outside_m"] == pytest.approx(0.002, rel=1e-6)
    assert m["orientation_max_all_rad"] == pytest.approx(math.radians(20.0), rel=1e-6)
    assert m["orientation_rmse_all_rad"] == pytest.approx(math.radians(20.0) / np.sqrt(n), rel=1e-6)
    assert m["orientation_rmse_outside_rad"] == pytest.approx(0.0, abs=1e-9)
    ferr = np.where(sub != inter, fn - fd, 0.0)
    assert m["force_rmse_process_n"] == pytest.approx(np.sqrt(np.sum(ferr**2) / 9), rel=1e-9)
    assert m["max_force_error_motion_start_n"] == pytest.approx(3.0)
