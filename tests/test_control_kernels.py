"""The compiled per-period kernels of the control stack agree with the numpy forms they replace.

``tip_wrenches`` against ``contact_wrench`` / ``operator_wrench``; the motion controllers'
commands against ``SpeedLimits.apply`` + ``integrate_pose`` (whose orientation step is the
kernel's own, ``geometry.quaternion_jit.qexp_step``; tests/test_quaternion_backends.py checks
that step against an oracle). Both sides do the same operations in the same order
(reductions through BLAS on both sides), so on one machine they are equal bit for bit; the
tolerance here is a few units in the last place, so that a BLAS whose SciPy and NumPy builds
round a dot product differently still passes while any wrong sign, lever arm, axis or cap
fails by orders of magnitude more.
"""

from __future__ import annotations

import numpy as np
import pytest

from posedyn_cli.control.admittance import Admittance6D, AdmittanceParams
from posedyn_cli.control.force_admittance import AdmittanceC, AdmittanceCParams
from posedyn_cli.control.motion import (
    ContactMotion,
    InteractionMotion,
    NormalAxis,
    SpeedLimits,
    integrate_pose,
)
from posedyn_cli.control.sensing import contact_wrench, operator_wrench, tip_wrenches
from posedyn_cli.geometry.quaternion import rotation_matrix
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.interfaces.robot import RobotState, ToolGeometry

TOOL = ToolGeometry(inner_sensor=0.04, handle=0.09, outer_sensor=0.16, tip=0.23)
RTOL, ATOL = 1e-14, 1e-14


def _close(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=RTOL, atol=ATOL)


def _unit(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _state(rng: np.random.Generator) -> RobotState:
    return RobotState(
        0.0,
        rng.normal(size=3),
        _unit(rng),
        rng.normal(size=6) * [30, 30, 30, 3, 3, 3],
        rng.normal(size=6) * [20, 20, 20, 2, 2, 2],
    )


def test_tip_wrenches_equal_the_sensing_functions() -> None:
    rng = np.random.default_rng(11)
    for _ in range(200):
        state = _state(rng)
        fe, op_b, op_e = tip_wrenches(state, TOOL)
        _close(fe, contact_wrench(state, TOOL))
        _close(op_b, operator_wrench(state, TOOL, "B"))
        _close(op_e, operator_wrench(state, TOOL, "E"))
    # a pull along +x_B on the handle reads as +x_B whatever the tool orientation
    state = _state(rng)
    rot = rotation_matrix(state.quaternion)
    pull = np.concatenate([rot.T @ [5.0, 0.0, 0.0], np.zeros(3)])
    s = RobotState(0.0, state.position, state.quaternion, pull, np.zeros(6))
    assert tip_wrenches(s, TOOL).operator_b[:3] == pytest.approx([5.0, 0.0, 0.0], abs=1e-12)


def _reference(position, quaternion, v, w, limits, dt):
    v, w = limits.apply(v, w)
    p, q = integrate_pose(position, quaternion, v, w, dt)
    return p, q, v, w


@pytest.mark.parametrize("enabled", [True, False])
@pytest.mark.parametrize("mode", ["shared", "force"])
@pytest.mark.parametrize("executing", [True, False])
def test_contact_command_equals_caps_then_integration(
    enabled: bool, mode: str, executing: bool
) -> None:
    rng = np.random.default_rng(12)
    limits = SpeedLimits(0.05, 0.3, enabled=enabled)
    for _ in range(50):
        p, q = rng.normal(size=3), _unit(rng)
        step = PlannerStep(rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.4, p, q, 3.0, False)
        motion = ContactMotion(
            AdmittanceC(AdmittanceCParams(max_speed=0.02)), limits, NormalAxis(mode, 0.01)
        )
        twin = ContactMotion(
            AdmittanceC(AdmittanceCParams(max_speed=0.02)), limits, NormalAxis(mode, 0.01)
        )
        fd, fe = rng.uniform(0, 20), rng.uniform(0, 20)
        cmd = motion.command(p, q, step, fd, fe, 0.002, executing=executing)
        # the numpy form: admittance C's rate along z_E added to the planner's velocity
        dvz = twin.admittance.update(fd - fe, 0.002)
        z_axis = rotation_matrix(q)[:, 2]
        v_plan, vn = twin.normal_axis.planner_velocity(
            step.linear_velocity, z_axis, "execute" if executing else "reach"
        )
        ref = _reference(p, q, v_plan + dvz * z_axis, step.angular_velocity, limits, 0.002)
        got = (cmd.position, cmd.quaternion, cmd.linear_velocity, cmd.angular_velocity)
        for a, b in zip(got, ref, strict=True):
            _close(a, b)
        _close(cmd.correction, np.concatenate([dvz * z_axis, np.zeros(3)]))
        # the planner's own normal velocity moves the virtual pose only when executing
        moved = vn * 0.002 if (mode == "force" and executing) else 0.0
        assert motion.normal_offset == pytest.approx(moved, abs=1e-18)
        assert mode == "shared" or not executing or abs(moved) > 0


def test_interaction_command_equals_caps_then_integration() -> None:
    rng = np.random.default_rng(13)
    limits = SpeedLimits(0.05, 0.3)
    params = AdmittanceParams((0.8, 0.8, 0.8, 0.1, 0.1, 0.1), (0.4,) * 6)
    for _ in range(50):
        p, q = rng.normal(size=3), _unit(rng)
        step = PlannerStep(rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.4, p, q, 3.0, False)
        wrench = rng.normal(size=6) * 10
        motion = InteractionMotion(Admittance6D(params), limits)
        cmd = motion.command(p, q, step, wrench, 0.002)
        twist = Admittance6D(params).update(wrench, 0.002)
        ref = _reference(
            p, q, step.linear_velocity + twist[:3], step.angular_velocity + twist[3:], limits, 0.002
        )
        got = (cmd.position, cmd.quaternion, cmd.linear_velocity, cmd.angular_velocity)
        for a, b in zip(got, ref, strict=True):
            _close(a, b)
        _close(cmd.correction, twist)


def test_admittance_a_update_is_eq_3() -> None:
    params = AdmittanceParams((0.8, 0.8, 0.8, 0.1, 0.1, 0.1), (0.4, 0.4, 0.4, 0.05, 0.05, 0.05))
    a = Admittance6D(params)
    f = np.array([10.0, -5.0, 1.0, 0.2, -0.1, 0.0])
    v1 = a.update(f, 0.002)
    v2 = a.update(f, 0.002)
    m, b = np.array(params.mass), np.array(params.damping)
    want1 = 0.002 * f / m
    _close(v1, want1)
    _close(v2, want1 + 0.002 * (f - b * want1) / m)
