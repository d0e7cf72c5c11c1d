"""The simulated hand slows in turns (``[stroke] turn_acceleration``, ``turn_speed_limit``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from posedyn_cli.sim.config import OperatorConfig
from posedyn_cli.sim.operator import StrokeScript, smooth_path, turn_speed_limit


def _arc(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _u_turn(radius: float) -> np.ndarray:
    """10 cm out along y, a half circle of ``radius``, 10 cm back; about 1 mm spacing."""
    y = np.arange(0.0, 0.1, 0.001)
    a = np.linspace(0.0, math.pi, max(8, int(math.pi * radius / 0.001)))[1:-1]
    out = np.column_stack([np.zeros_like(y), y])
    turn = np.column_stack([radius - radius * np.cos(a), 0.1 + radius * np.sin(a)])
    back = np.column_stack([np.full_like(y, 2 * radius), y[::-1] + 0.0])
    back[:, 1] = np.arange(0.1, 0.0, -0.001)[: len(back)]
    return np.vstack([out, turn, back])


def test_a_straight_path_keeps_the_speed():
    p = np.column_stack([np.zeros(101), np.linspace(0, 0.1, 101)])
    np.testing.assert_allclose(turn_speed_limit(p, _arc(p), 0.04, 0.05), 0.04)


@pytest.mark.parametrize("radius", [0.005, 0.01, 0.02])
def test_a_turn_is_taken_at_the_sideways_acceleration(radius):
    p = _u_turn(radius)
    s = _arc(p)
    a = 0.05
    v = turn_speed_limit(p, s, 0.04, a)
    mid = np.argmin(np.abs(s - (0.1 + 0.5 * math.pi * radius)))
    # in the turn: sqrt(a r) (the 1 cm window blurs a 5 mm turn a little)
    assert v[mid] == pytest.approx(min(0.04, math.sqrt(a * radius)), rel=0.25)
    # brakes and speeds up at no more than a along the path
    dv2 = np.abs(np.diff(v**2)) / np.diff(s)
    assert np.all(dv2 <= 2 * a * (1 + 1e-9))
    # back to full speed on the straights
    assert v[0] == pytest.approx(0.04) and v[-1] == pytest.approx(0.04)
    assert np.all(v >= 0.1 * 0.04 - 1e-12)


def test_a_reversal_on_the_spot_is_passed_slowly_not_stopped_at():
    p = np.vstack(
        [
            np.column_stack([np.zeros(101), np.linspace(0, 0.1, 101)]),
            np.column_stack([np.zeros(100), np.linspace(0.1, 0, 101)[1:]]),
        ]
    )
    v = turn_speed_limit(p, _arc(p), 0.04, 0.05)
    # the 1 cm window reads the cusp as a turn of radius 5 mm / pi
    assert v.min() == pytest.approx(math.sqrt(0.05 * 0.005 / math.pi), rel=0.05)


def test_the_hand_reaches_the_end_of_a_zig_zag():
    """The script's schedule is long enough for the slowed turns, and slower than without."""
    pts = np.array([[0.0, 0.0], [0.0, 0.1], [0.006, 0.0], [0.012, 0.1]])
    path = smooth_path(pts)
    durations = {}
    for a in (0.0, 0.05):
        script = StrokeScript(
            path,
            lambda xy: np.zeros(len(xy)),
            np.array([1.0, 0, 0, 0]),
            0.1,
            0.04,
            5.0,
            0.0,
            OperatorConfig(
                stiffness=600.0,
                damping=30.0,
                rot_stiffness=20.0,
                rot_damping=3.0,
                axial_damping=20.0,
                max_force=60.0,
                tremor_amplitude=0.0,
                tremor_frequency=8.0,
                speed_variation=0.0,
            ),
            np.random.default_rng(1),
            turn_acceleration=a,
        )
        assert script.scripted_arc(script.duration) == pytest.approx(script.length)
        durations[a] = script.duration
    assert durations[0.05] > durations[0.0] + 0.5
