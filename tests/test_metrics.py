"""Path errors and run metrics on hand-worked cases (posedyn_cli.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from run_dir_fakes import run_frame, simple_run, straight_demo

from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul
from posedyn_cli.io.run_dir import Event, Subtask, events_frame
from posedyn_cli.metrics import (
    DemoPath,
    MetricSettings,
    compute_run_metrics,
    covered_length,
    path_errors,
)

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
EXE = int(Subtask.EXECUTE)
REACH = int(Subtask.REACH)
INTER = int(Subtask.INTERACTION)


def rot_z(deg: float) -> np.ndarray:
    return quat_from_rotvec([0.0, 0.0, math.radians(deg)])


def l_path() -> tuple[np.ndarray, np.ndarray]:
    """(0,0,0) -> (1,0,0) -> (1,1,0), three samples only; orientation 0°, 90°, 90° about z."""
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])
    q = np.stack([rot_z(0), rot_z(90), rot_z(90)])
    return p, q


def test_polyline_distance_and_arc_hand_worked() -> None:
    p, q = l_path()
    pts = np.array(
        [
            [0.5, 0.2, 0.0],  # beside segment 0: 0.2 m off, arc 0.5
            [1.3, 0.5, 0.0],  # beside segment 1: 0.3 m off, arc 1.5
            [-0.1, 0.1, 0.0],  # before the start: to the first sample
            [1.0, 1.4, 0.3],
        ]
    )  # past the end: to the last sample
    pos_err, _, arc = path_errors(pts, np.tile(IDENTITY, (4, 1)), p, q)
    np.testing.assert_allclose(pos_err, [0.2, 0.3, math.sqrt(0.02), 0.5], atol=1e-12)
    np.testing.assert_allclose(arc, [0.5, 1.5, 0.0, 2.0], atol=1e-12)


def test_no_sample_spacing_floor() -> None:
    # Samples 10 cm apart; points halfway between samples on the path have zero error.
    s = np.linspace(0.0, 1.0, 11)
    demo = np.stack([s, np.zeros(11), np.zeros(11)], axis=1)
    pts = np.stack([s[:-1] + 0.05, np.zeros(10), np.zeros(10)], axis=1)
    q = np.tile(IDENTITY, (11, 1))
    pos_err, ori_err, arc = path_errors(pts, q[:10], demo, q)
    assert np.max(pos_err) < 1e-12
    assert np.max(ori_err) < 1e-7
    np.testing.assert_allclose(arc, pts[:, 0], atol=1e-12)


def test_orientation_is_slerped_at_the_nearest_point() -> None:
    p, q = l_path()
    # Halfway along segment 0 the demo orientation is 45° about z.
    pts = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.25, 0.0, 0.0]])
    meas = np.stack([IDENTITY, rot_z(45), -rot_z(10)])  # the sign of q must not matter
    _, ori_err, _ = path_errors(pts, meas, p, q)
    np.testing.assert_allclose(np.degrees(ori_err), [45.0, 0.0, 12.5], atol=1e-9)


def test_projection_matches_brute_force_on_a_curve() -> None:
    rng = np.random.default_rng(3)
    u = np.linspace(0.0, 1.0, 120)
    demo = np.stack([0.3 * u, 0.05 * np.sin(6 * u), 0.02 * np.cos(4 * u)], axis=1)
    pts = demo[rng.integers(0, 120, 300)] + rng.normal(scale=0.004, size=(300, 3))
    proj = DemoPath(demo).project(pts)
    a, d = demo[:-1], np.diff(demo, axis=0)
    uu = np.clip(np.einsum("mkj,kj->mk", pts[:, None, :] - a, d) / np.sum(d * d, axis=1), 0, 1)
    brute = np.linalg.norm(pts[:, None, :] - (a + uu[..., None] * d), axis=2).min(axis=1)
    np.testing.assert_allclose(proj.distance, brute, atol=1e-12)


def test_repeated_demo_samples_give_finite_errors() -> None:
    demo = np.array([[0.0, 0, 0], [0.0, 0, 0], [0.1, 0, 0], [0.1, 0, 0]])
    q = np.tile(IDENTITY, (4, 1))
    pos_err, ori_err, arc = path_errors([[0.05, 0.01, 0.0], [0.0, 0.0, 0.01]], q[:2], demo, q)
    assert np.all(np.isfinite(pos_err)) and np.all(np.isfinite(ori_err))
    np.testing.assert_allclose(pos_err, [0.01, 0.01], atol=1e-12)
    np.testing.assert_allclose(arc, [0.05, 0.0], atol=1e-12)


def test_rmse_and_completion_of_a_simple_run() -> None:
    df, demo = simple_run(offset=0.001)
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["position_rmse_m"] == pytest.approx(0.001, abs=1e-12)
    assert m["orientation_rmse_rad"] == pytest.approx(0.0, abs=1e-7)
    assert m["force_rmse_n"] == pytest.approx(0.2, abs=1e-9)
    assert m["end_reached"] is True
    assert m["coverage"] == pytest.approx(1.0, abs=1e-9)
    df2, _ = simple_run(offset=0.004)  # ends 4 mm from the end point
    assert compute_run_metrics(df2, events_frame([]), demo)["end_reached"] is False


def test_max_force_error_leaves_out_first_half_second_of_each_contact() -> None:
    demo = straight_demo()
    t = np.arange(0, 4.0, 0.01)
    n = len(t)
    pos = np.stack([np.linspace(0.4, 0.5, n), np.zeros(n), np.full(n, 0.15)], axis=1)
    sub = np.full(n, EXE)
    sub[(t >= 2.0) & (t < 2.5)] = REACH  # lost contact, then a second onset at 2.5 s
    fn = np.full(n, 10.0)
    fn[t < 0.3] = 30.0  # impact at the first onset: excluded
    fn[(t >= 2.5) & (t < 2.8)] = 25.0  # impact at the recontact: excluded
    fn[(t >= 1.0) & (t < 1.1)] = 12.0  # the real error: 2 N
    df = run_frame(pos, np.tile(IDENTITY, (n, 1)), t, sub, fn, np.full(n, 10.0))
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["max_force_error_n"] == pytest.approx(2.0, abs=1e-9)
    assert m["contact_onsets"] == 2
    assert m["max_impact_force_n"] == pytest.approx(30.0)
    assert m["impact_ratio"] == pytest.approx(3.0)
    # The RMSE takes every execute sample, the impacts included.
    exe = sub == EXE
    assert m["force_rmse_n"] == pytest.approx(np.sqrt(np.mean((fn[exe] - 10.0) ** 2)))
    st = MetricSettings(settle_time=0.0)
    assert compute_run_metrics(df, events_frame([]), demo, st)["max_force_error_n"] == 20.0


def test_coverage_counts_the_path_once_and_only_in_contact() -> None:
    demo = straight_demo()  # 0.1 m along x from x = 0.4
    # Forward over the first 60 %, back to 20 %, forward again to 60 %: covers 60 %.
    x = np.concatenate(
        [
            np.linspace(0.40, 0.46, 61),
            np.linspace(0.46, 0.42, 41)[1:],
            np.linspace(0.42, 0.46, 41)[1:],
        ]
    )
    # then lifted off the mold (fn = 0) over the remaining 40 %
    x = np.concatenate([x, np.linspace(0.46, 0.50, 41)[1:]])
    n = len(x)
    pos = np.stack([x, np.zeros(n), np.full(n, 0.15)], axis=1)
    fn = np.where(np.arange(n) < 141, 10.0, 0.0)
    df = run_frame(
        pos, np.tile(IDENTITY, (n, 1)), np.arange(n) * 0.02, np.full(n, EXE), fn, np.full(n, 10.0)
    )
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["coverage"] == pytest.approx(0.6, abs=1e-9)
    assert m["end_reached"] is True


def test_covered_length_skips_jumps_and_invalid_pairs() -> None:
    arc = np.array([0.0, 0.01, 0.02, 0.5, 0.51, 0.52, 0.53])
    valid = np.array([True, True, True, True, True, False, True])
    # 0-0.02 counted, the 0.48 m jump is not, 0.5-0.51 counted, pairs touching the gap not.
    assert covered_length(arc, valid, max_step=0.05) == pytest.approx(0.03)


def test_resume_distance_along_the_demo() -> None:
    demo = straight_demo()
    t = np.arange(0, 6.0, 0.01)
    n = len(t)
    x = np.interp(t, [0.0, 1.0, 2.0, 3.0, 6.0], [0.40, 0.43, 0.435, 0.445, 0.50])
    z = np.where((t >= 1.0) & (t < 3.0), 0.2, 0.15)  # pulled 5 cm off the mold meanwhile
    pos = np.stack([x, np.zeros(n), z], axis=1)
    sub = np.full(n, EXE)
    sub[(t >= 1.0) & (t < 2.0)] = INTER
    sub[(t >= 2.0) & (t < 3.0)] = REACH
    events = events_frame(
        [
            Event(1.0, "transition", EXE, INTER, "|f_y| > 8 N"),
            Event(2.0, "transition", INTER, REACH, "released"),
            Event(3.0, "transition", REACH, EXE, "|f_z| >= 3 N"),
        ]
    )
    fn = np.where(sub == EXE, 10.0, 0.0)
    df = run_frame(pos, np.tile(IDENTITY, (n, 1)), t, sub, fn, np.full(n, 10.0))
    m = compute_run_metrics(df, events, demo)
    assert m["n_interactions"] == 1
    (i,) = m["interactions"]
    assert i["arc_grab_m"] == pytest.approx(0.03, abs=1e-9)
    assert i["arc_release_m"] == pytest.approx(0.035, abs=1e-9)
    assert i["arc_recontact_m"] == pytest.approx(0.045, abs=1e-9)
    assert m["resume_distances_m"] == pytest.approx([0.01], abs=1e-9)
    assert m["resume_distance_max_m"] == pytest.approx(0.01, abs=1e-9)
    # Off the mold samples are in REACH/INTERACTION: the errors cover EXECUTE only.
    assert m["position_max_m"] == pytest.approx(0.0, abs=1e-9)


def test_interaction_without_recontact_has_undefined_resume_distance() -> None:
    df, demo = simple_run()
    events = events_frame(
        [
            Event(1.0, "transition", EXE, INTER, "grab"),
            Event(1.5, "transition", INTER, REACH, "released"),
        ]
    )
    m = compute_run_metrics(df, events, demo)
    assert math.isnan(m["resume_distances_m"][0])
    assert math.isnan(m["resume_distance_max_m"])


def test_run_without_contact_has_undefined_rmse() -> None:
    df, demo = simple_run()
    df["subtask"] = REACH
    m = compute_run_metrics(
        df,
        pd.DataFrame(columns=["t", "kind", "from_subtask", "to_subtask", "reason", "detail"]),
        demo,
    )
    assert math.isnan(m["force_rmse_n"]) and math.isnan(m["max_force_error_n"])
    assert m["coverage"] == 0.0 and m["contact_onsets"] == 0


def test_settings_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="contact_force"):
        MetricSettings(contact_force=0.0)
    with pytest.raises(ValueError, match="settle_time"):
        MetricSettings(settle_time=-1.0)


def test_demo_path_rejects_a_single_sample() -> None:
    with pytest.raises(ValueError, match="N>=2"):
        DemoPath(np.zeros((1, 3)))


def test_orientation_error_of_a_composed_rotation() -> None:
    p, q = l_path()
    meas = quat_mul(rot_z(90), quat_from_rotvec([math.radians(30), 0, 0]))
    _, ori_err, _ = path_errors([[1.0, 0.5, 0.0]], meas[None], p, q)
    assert math.degrees(ori_err[0]) == pytest.approx(30.0, abs=1e-9)


def test_abort_during_interaction_is_no_release() -> None:
    df, demo = simple_run()
    events = events_frame(
        [
            Event(1.0, "transition", EXE, INTER, "grab"),
            Event(1.5, "abort", INTER, -1, "speed limit"),
        ]
    )
    (i,) = compute_run_metrics(df, events, demo)["interactions"]
    assert math.isnan(i["t_release_s"]) and math.isnan(i["resume_distance_m"])


def test_nearest_point_on_the_segment_before_the_nearest_sample() -> None:
    # a long segment (0,0,0) -> (1,0,0), then dense samples turning down along -y: the
    # point's four nearest samples are (1,0,0) and the first three after it, but its nearest
    # point on the path, 2 cm away, lies on the long segment before them
    tail = np.stack([np.ones(10), -0.01 * np.arange(1, 11), np.zeros(10)], axis=1)
    demo = np.concatenate([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], tail])
    proj = DemoPath(demo).project([[0.9, 0.02, 0.0]])
    assert proj.distance[0] == pytest.approx(0.02, abs=1e-12)
    assert (proj.segment[0], proj.fraction[0]) == (0, pytest.approx(0.9))
    assert proj.arc[0] == pytest.approx(0.9, abs=1e-12)


def test_position_and_orientation_errors_are_root_mean_squares_over_execute() -> None:
    demo = straight_demo()  # along x at y = 0, z = 0.15, identity orientation
    n = 40
    t = np.arange(n) * 0.05
    off = np.where(np.arange(n) % 2 == 0, 0.001, 0.003)  # 1 mm and 3 mm beside the demo
    pos = np.stack([np.linspace(0.4, 0.5, n), off, np.full(n, 0.15)], axis=1)
    quat = np.stack([rot_z(1.0 if i % 2 == 0 else 3.0) for i in range(n)])
    sub = np.full(n, EXE)
    sub[:4] = REACH
    pos[:4, 1] = 0.05  # far off while reaching: not counted
    df = run_frame(pos, quat, t, sub, np.full(n, 10.0), np.full(n, 10.0))
    m = compute_run_metrics(df, events_frame([]), demo)
    assert m["position_rmse_m"] == pytest.approx(math.sqrt(5.0) * 1e-3, rel=1e-9)  # not 2 mm
    assert m["position_max_m"] == pytest.approx(0.003, rel=1e-9)
    assert m["orientation_rmse_rad"] == pytest.approx(math.radians(math.sqrt(5.0)), rel=1e-6)
