"""One pose-DS step (learning/pose_ds_step.py) against its formulas, on an identity map.

With no maps, ``q_end`` = identity, ``x_end`` = 0, scale 1 and a zero ``g1`` the latent
space is the physical one, so each term of eqs. 8–12 can be read off the step's output:
along the line ``s ← s (1 − σ c)``, off it ``w ← w (1 − c)^a`` with ``c = v0 dt / ‖x‖``
and the resume gate ``σ = 1 / (1 + (d/d0)⁴)``; the orientation error decays by
``exp(β dt)``. Then the planner's latent speed ``v0 = ‖x_A,1‖ / ((N − 1) Δt)`` on a fit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ds_fixtures import make_demo

from posedyn_cli.geometry.quaternion import quat_from_rotvec, rotvec_from_quat
from posedyn_cli.learning.diffeo import FitSettings
from posedyn_cli.learning.pose_ds import PoseDSSettings, fit_pose_ds
from posedyn_cli.learning.pose_ds_step import OUT_POS, OUT_QUAT, OUT_SIZE, OUT_W, step_kernel

L = 0.2  # latent line length ‖x_A,1‖
V0 = 0.05  # latent speed
A = 4.0  # p_ratio
DT = 0.02
BETA = -2.0
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _step(pos, quat=IDENTITY, gate: float = 0.0, dt: float = DT, floor: float = 0.0) -> np.ndarray:
    out = np.zeros(OUT_SIZE)
    step_kernel(
        np.ascontiguousarray(pos, dtype=np.float64),
        np.ascontiguousarray(quat, dtype=np.float64),
        dt,
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros(0),
        np.zeros(0),
        1.0,
        np.zeros(3),
        IDENTITY.copy(),
        np.array([1.0, 0.0, 0.0]),
        L,
        A,
        V0,
        DT,
        np.zeros(3),
        np.zeros((4, 10, 3)),
        BETA,
        gate,
        10.0,
        10.0,
        floor,
        out,
        10.0,
        10.0,
        0.0,
        np.zeros((0, 7)),
        np.zeros((0, 7)),
    )
    return out


@pytest.mark.parametrize("ratio", [0.0, 0.5, 1.0, 2.0, 3.0])
def test_resume_gate_scales_the_progress_by_one_over_one_plus_the_fourth_power(ratio) -> None:
    d0 = 0.004
    s, d = 0.1, ratio * d0
    out = _step([s, d, 0.0], gate=d0)
    c = V0 * DT / math.hypot(s, d)
    sigma = (1.0 - out[OUT_POS][0] / s) / c
    assert sigma == pytest.approx(1.0 / (1.0 + ratio**4), rel=1e-9)
    if ratio == 1.0:
        assert sigma == pytest.approx(0.5)
    if ratio == 2.0:
        assert sigma == pytest.approx(1.0 / 17.0)
    # the return to the line is not gated: the off-line part shrinks by (1 − c)^a
    assert out[OUT_POS][1] == pytest.approx(d * (1.0 - c) ** A, rel=1e-12, abs=1e-18)
    # without the gate the progress is the paper's, c
    free = _step([s, d, 0.0], gate=0.0)
    assert free[OUT_POS][0] == pytest.approx(s * (1.0 - c), rel=1e-12)


def test_on_the_line_the_latent_speed_is_v0_and_off_it_the_return_is_a_times_faster() -> None:
    out = _step([0.12, 0.0, 0.0])
    np.testing.assert_allclose(out[OUT_POS], [0.12 - V0 * DT, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(out[:3], [-V0, 0.0, 0.0], rtol=1e-12, atol=1e-15)
    s, w = 0.12, 0.01
    out = _step([s, 0.0, w])
    c = V0 * DT / math.hypot(s, w)
    assert out[OUT_POS][2] / w == pytest.approx((1.0 - c) ** A, rel=1e-12)
    assert out[OUT_POS][0] / s == pytest.approx(1.0 - c, rel=1e-12)


@pytest.mark.parametrize("dt", [0.002, 0.02, 0.1])
def test_orientation_error_decays_by_exp_beta_dt(dt) -> None:
    err = np.array([0.3, -0.2, 0.1])  # rad, about a fixed axis
    out = _step([0.12, 0.0, 0.0], quat=quat_from_rotvec(err), dt=dt)
    f = math.exp(BETA * dt)
    np.testing.assert_allclose(rotvec_from_quat(out[OUT_QUAT]), err * f, rtol=1e-9)
    # the commanded angular velocity turns the measured orientation into the new one
    np.testing.assert_allclose(out[OUT_W], err * (f - 1.0) / dt, rtol=1e-9)


def test_planner_latent_speed_is_the_line_length_over_the_demo_duration() -> None:
    t, p, q, _ = make_demo("arc", n=60, noise=False)
    settings = PoseDSSettings(matching=FitSettings(n_maps=40))
    model = fit_pose_ds(t, p, q, None, settings)
    planner = model.planner()
    u = model.x_a1 / np.linalg.norm(model.x_a1)
    step = planner.step(p[0], q[0], DT)
    lat0 = np.array([planner.latent[k] for k in ("latent_x", "latent_y", "latent_z")])
    planner.step(step.position, step.quaternion, DT)
    lat1 = np.array([planner.latent[k] for k in ("latent_x", "latent_y", "latent_z")])
    np.testing.assert_allclose(lat0, model.x_a1, atol=1e-9)  # the start maps to x_A,1
    v0 = np.linalg.norm(model.x_a1) / ((len(t) - 1) * model.dt)  # m/s along the line
    assert float((lat0 - lat1) @ u) / DT == pytest.approx(v0, rel=1e-6)


@pytest.mark.parametrize("s, d", [(0.1, 0.002), (0.01, 0.002), (0.003, 0.001), (0.0002, 0.0)])
def test_rate_floor_bounds_the_per_step_contraction_and_is_inactive_where_slower(s, d) -> None:
    rate = 15.0
    floor = math.exp(-rate * DT)
    free = _step([s, d, 0.0])
    out = _step([s, d, 0.0], floor=floor)
    nx = math.hypot(s, d)
    if nx >= L / 10:
        c = V0 * DT / nx
        ratio_s, wr = 1.0 - c, (1.0 - c) ** A
    else:  # within one sample spacing of the end: gamma1 = 1 / dt_demo
        ratio_s = wr = math.exp(-DT / DT)
        wr = ratio_s**A
    # each latent component shrinks by the DS's own factor or by the floor, whichever is less
    assert out[OUT_POS][0] == pytest.approx(s * max(ratio_s, floor), rel=1e-12)
    assert out[OUT_POS][1] == pytest.approx(d * max(wr, floor), rel=1e-12, abs=1e-18)
    assert out[OUT_POS][0] >= free[OUT_POS][0] - 1e-15
    # still convergent: every component shrinks
    assert abs(out[OUT_POS][0]) < s and abs(out[OUT_POS][1]) <= d
