"""The controller-side choices of the realistic cell, each against its specification.

Hybrid normal axis (``NormalAxis``, ``ContactMotion``'s virtual normal pose), the
hand-guiding dead band of ``InteractionMotion`` and the tangent-plane completion of the
metrics. Their defaults are the ideal cell's behaviour, checked here too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_dir_fakes import simple_run

from posedyn_cli.control.force_admittance import AdmittanceCParams
from posedyn_cli.control.motion import (
    ContactMotion,
    InteractionMotion,
    NormalAxis,
    SpeedLimits,
)
from posedyn_cli.geometry.quaternion import quat_from_rotvec, rotation_matrix
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.run_dir import events_frame
from posedyn_cli.metrics import MetricSettings, compute_run_metrics
from posedyn_cli.task.config import InteractionParams, ReproduceConfig

Q = quat_from_rotvec(np.array([0.3, -0.2, 0.1]))  # a tilted tool
DT = 0.02


def _z(q: np.ndarray) -> np.ndarray:
    return rotation_matrix(q)[:, 2]


def _step(v: np.ndarray) -> PlannerStep:
    return PlannerStep(np.asarray(v, float), np.zeros(3), np.zeros(3), Q.copy(), 10.0, False)


def test_shared_axis_leaves_the_planner_velocity_alone() -> None:
    v = np.array([0.01, -0.02, 0.03])
    out, vn = NormalAxis().planner_velocity(v, _z(Q), "execute")
    np.testing.assert_array_equal(out, v)
    assert vn == 0.0


@pytest.mark.parametrize("vn", [-0.05, -0.001, 0.004, 0.05])
def test_force_axis_drops_the_normal_part_in_contact_and_guards_the_approach(vn) -> None:
    z = _z(Q)
    tangent = np.cross(z, [1.0, 0.0, 0.0])
    tangent *= 0.03 / np.linalg.norm(tangent)
    v = tangent + vn * z
    axis = NormalAxis("force", approach_speed=0.015)
    executing, got_vn = axis.planner_velocity(v, z, "execute")
    np.testing.assert_allclose(executing, tangent, atol=1e-15)
    assert got_vn == pytest.approx(vn, abs=1e-15)
    # reaching: a guarded move towards the surface (+z_E) at the approach speed
    reaching, _ = axis.planner_velocity(v, z, "reach")
    assert float(reaching @ z) == pytest.approx(0.015, abs=1e-15)
    np.testing.assert_allclose(reaching - float(reaching @ z) * z, tangent, atol=1e-15)
    # interacting: towards the surface kept up to the approach speed, away from it dropped
    held, _ = axis.planner_velocity(v, z, "interact")
    assert float(held @ z) == pytest.approx(min(max(vn, 0.0), 0.015), abs=1e-15)
    np.testing.assert_allclose(held - float(held @ z) * z, tangent, atol=1e-15)


def test_virtual_normal_pose_integrates_the_planner_normal_velocity_and_resets() -> None:
    z = _z(Q)
    motion = ContactMotion.from_params(
        AdmittanceCParams(80.0, 3000.0, 10.0), SpeedLimits(), normal_axis=NormalAxis("force")
    )
    p = np.array([0.5, 0.0, 0.1])
    np.testing.assert_array_equal(motion.planner_position(p, Q, executing=True), p)
    for _ in range(5):
        cmd = motion.command(
            p, Q, _step(np.array([0.0, 0.0, 0.0]) - 0.01 * z), 10.0, 10.0, DT, executing=True
        )
        # no force error, no planner normal part: the command does not move along z_E
        assert float((cmd.position - p) @ z) == pytest.approx(0.0, abs=1e-12)
    assert motion.normal_offset == pytest.approx(-0.01 * 5 * DT, rel=1e-12)
    np.testing.assert_allclose(
        motion.planner_position(p, Q, executing=True), p - 0.001 * z, atol=1e-15
    )
    # outside execution the planner sees the measured pose
    np.testing.assert_array_equal(motion.planner_position(p, Q, executing=False), p)
    motion.reset()
    assert motion.normal_offset == 0.0


def test_shared_contact_motion_has_no_virtual_pose() -> None:
    motion = ContactMotion()
    p = np.array([0.5, 0.0, 0.1])
    motion.command(p, Q, _step(0.01 * _z(Q)), 10.0, 10.0, DT, executing=True)
    assert motion.normal_offset == 0.0
    assert motion.planner_position(p, Q, executing=True) is p


@pytest.mark.parametrize("magnitude", [0.0, 2.0, 3.4, 5.0, 20.0])
def test_deadband_shortens_the_operator_force_by_the_band(magnitude) -> None:
    params = InteractionParams(mass=(4.0,) * 3 + (0.1,) * 3, damping=(40.0,) * 3 + (0.4,) * 3)
    band = InteractionMotion.from_params(params.admittance, SpeedLimits(), deadband=(3.5, 0.2))
    plain = InteractionMotion.from_params(params.admittance, SpeedLimits())
    direction = np.array([0.6, -0.8, 0.0])
    wrench = np.concatenate([magnitude * direction, np.zeros(3)])
    step = _step(np.zeros(3))
    got = band.command(np.zeros(3), Q, step, wrench, DT).correction
    want = plain.command(
        np.zeros(3),
        Q,
        step,
        np.concatenate([max(magnitude - 3.5, 0.0) * direction, np.zeros(3)]),
        DT,
    ).correction
    np.testing.assert_allclose(got, want, atol=1e-15)
    if magnitude <= 3.5:
        assert not np.any(got)


def test_tangent_completion_leaves_out_the_offset_along_the_tool_axis() -> None:
    df, demo = simple_run(offset=0.0)
    df["z"] = df["z"] + 0.0035  # the mold sat 3.5 mm off the demo's: the tool followed it
    full = compute_run_metrics(df, events_frame([]), demo, MetricSettings(completion_axes="all"))
    # the default reads the done rule's distance: tangent while the last sample presses
    pressed = compute_run_metrics(df, events_frame([]), demo)
    assert df["fn"].iloc[-1] >= 3.0 and pressed["end_reached"] is True
    lifted = df.copy()
    lifted.loc[lifted.index[-1], "fn"] = 0.0
    assert compute_run_metrics(lifted, events_frame([]), demo)["end_reached"] is False
    tangent = compute_run_metrics(
        df, events_frame([]), demo, MetricSettings(completion_axes="tangent")
    )
    assert full["end_reached"] is False and full["final_distance_m"] == pytest.approx(0.0035)
    assert tangent["end_reached"] is True
    assert tangent["final_tangent_distance_m"] == pytest.approx(0.0, abs=1e-12)
    assert tangent["final_distance_m"] == full["final_distance_m"]
    assert tangent["position_rmse_m"] == pytest.approx(full["position_rmse_m"])
    df["y"] = df["y"] + 0.004  # 4 mm sideways is still incomplete
    assert (
        compute_run_metrics(df, events_frame([]), demo, MetricSettings(completion_axes="tangent"))[
            "end_reached"
        ]
        is False
    )
    assert "final_tangent_distance_m" not in full


def test_new_settings_are_validated_and_default_to_the_ideal_cell() -> None:
    cfg = ReproduceConfig()
    assert (cfg.planner_max_rate, cfg.normal_axis, cfg.planner_approach_speed) == (
        0.0,
        "shared",
        math.inf,
    )
    for bad in (
        {"normal_axis": "hybrid"},
        {"planner_max_rate": -1.0},
        {"planner_max_rate": math.inf},
        {"planner_approach_speed": 0.0},
    ):
        with pytest.raises(ValueError):
            ReproduceConfig(**bad)
    with pytest.raises(ValueError):
        MetricSettings(completion_axes="normal")
    with pytest.raises(ValueError):
        InteractionParams(deadband_force=-1.0)
