"""Eq. 17 as printed (on the measured tool), the offline experiment as printed (the demo as
the reference of a classic admittance loop) and the joints' integral action."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_dmp import synthetic_demo

from posedyn_cli.control.force_admittance import AdmittanceC, AdmittanceCParams, MeasuredMotion
from posedyn_cli.control.motion import ContactMotion, SpeedLimits
from posedyn_cli.interfaces.planner import ReferencePlanner
from posedyn_cli.learning.playback import OfflinePlanner
from posedyn_cli.sim.realism_config import ServoConfig


def _observed(
    positions: list[list[float]], cutoff: float = 0.0, dt: float = 0.02
) -> MeasuredMotion:
    m = MeasuredMotion(cutoff)
    for p in positions:
        m.observe(np.array(p), np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), dt)
    return m


def test_measured_motion_takes_backward_differences_of_the_measured_position() -> None:
    dt = 0.02
    # z = 1 + 0.5 t + 2 t^2 sampled at 0, dt, 2 dt, 3 dt
    zs = [1 + 0.5 * t + 2 * t * t for t in (0, dt, 2 * dt, 3 * dt)]
    m = MeasuredMotion()
    m.observe(np.array([0, 0, zs[0]]), np.array([0, 0, 1.0]), np.zeros(3), np.zeros(3), dt)
    assert np.all(m.velocity == 0) and np.all(m.acceleration == 0)
    m.observe(np.array([0, 0, zs[1]]), np.array([0, 0, 1.0]), np.zeros(3), np.zeros(3), dt)
    assert m.velocity[2] == pytest.approx((zs[1] - zs[0]) / dt)
    assert m.acceleration[2] == 0.0  # one velocity: no acceleration yet
    for z in zs[2:]:
        m.observe(np.array([0, 0, z]), np.array([0, 0, 1.0]), np.zeros(3), np.zeros(3), dt)
    assert m.velocity[2] == pytest.approx((zs[3] - zs[2]) / dt, rel=1e-9)
    assert m.acceleration[2] == pytest.approx(4.0, rel=1e-6)  # the second difference of 2 t^2


def test_the_low_pass_shrinks_the_noise_a_second_difference_multiplies() -> None:
    rng = np.random.default_rng(3)
    noisy = [[0.0, 0.0, 1e-5 * rng.standard_normal()] for _ in range(400)]
    raw = MeasuredMotion(0.0)
    filtered = MeasuredMotion(10.0)
    a_raw, a_filt = [], []
    for p in noisy:
        for m, out in ((raw, a_raw), (filtered, a_filt)):
            m.observe(np.array(p), np.array([0, 0, 1.0]), np.zeros(3), np.zeros(3), 0.02)
            out.append(m.acceleration[2])
    assert np.std(a_filt[50:]) < 0.2 * np.std(a_raw[50:])
    # a constant velocity is passed with unit gain once the filter has settled
    ramp = _observed([[0.0, 0.0, 0.01 * k * 0.02] for k in range(300)], cutoff=10.0)
    assert ramp.velocity[2] == pytest.approx(0.01, rel=1e-6)
    assert abs(ramp.acceleration[2]) < 1e-6


def test_printed_step_is_eq17_term_by_term() -> None:
    p = AdmittanceCParams(mass=2.0, damping=4.0, stiffness=50.0, discretisation="printed")
    c = AdmittanceC(p, capped=False)
    dt = 0.02
    m = MeasuredMotion()
    z = np.array([0.0, 0.0, 1.0])
    # measured tool z: 0.100, 0.101, 0.103 (x_e = 0.103, xe_dot = 0.1, xe_ddot = 2.5)
    for x in (0.100, 0.101, 0.103):
        m.observe(
            np.array([0.3, 0.1, x]), z, np.array([0.3, 0.1, 0.104]), np.array([0, 0, 0.12]), dt
        )
    df = 1.5
    # ẍ_cz = (Δf − b_f [ẋ_c(k−1) − ẋ_e] − k_f [x_c(k−1) − x_e]) / m_f + ẍ_e
    acc = (df - 4.0 * (0.12 - 0.1) - 50.0 * (0.104 - 0.103)) / 2.0 + 2.5
    assert c.update_printed(df, dt, m) == pytest.approx(acc * dt + 0.1, rel=1e-9)
    assert c.error == pytest.approx(0.104 - 0.103)
    # the tool axis is the measured one: a tool turned to x reads the x components
    m2 = MeasuredMotion()
    for x in (0.100, 0.101, 0.103):
        m2.observe(
            np.array([x, 7.0, -3.0]),
            np.array([1.0, 0, 0]),
            np.array([0.104, 0, 0]),
            np.array([0.12, 5.0, 5.0]),
            dt,
        )
    c2 = AdmittanceC(p, capped=False)
    assert c2.update_printed(df, dt, m2) == pytest.approx(acc * dt + 0.1, rel=1e-9)
    # the cap applies as in the other steps
    capped = AdmittanceC(AdmittanceCParams(discretisation="printed", max_speed=0.01))
    assert capped.update_printed(1e3, dt, m) == 0.01


def test_contact_motion_feeds_the_printed_step_and_only_it() -> None:
    printed = ContactMotion.from_params(
        AdmittanceCParams(discretisation="printed", derivative_cutoff=10.0), SpeedLimits()
    )
    assert printed.motion is not None and printed.motion.cutoff == 10.0
    implicit = ContactMotion.from_params(AdmittanceCParams(), SpeedLimits())
    assert implicit.motion is None
    q = np.array([1.0, 0.0, 0.0, 0.0])
    implicit.observe(np.zeros(3), q, np.zeros(3), np.zeros(3), 0.02)  # a no-op
    assert implicit.motion is None
    for k in range(3):
        printed.observe(np.array([0, 0, 0.001 * k]), q, np.zeros(3), np.zeros(3), 0.02)
    keep = 1 / (1 + 2 * math.pi * 10.0 * 0.02)  # the first-order low-pass at 10 Hz
    v1 = (1 - keep) * 0.05
    assert printed.motion.velocity[2] == pytest.approx(keep * v1 + (1 - keep) * 0.05)


def test_explicit_is_refused_with_both_new_names() -> None:
    with pytest.raises(ValueError, match="explicit-correction.*printed"):
        AdmittanceCParams(discretisation="explicit")
    with pytest.raises(ValueError, match="derivative_cutoff"):
        AdmittanceCParams(discretisation="printed", derivative_cutoff=math.inf)


def test_printed_offline_is_a_reference_planner_of_the_demo() -> None:
    demo = synthetic_demo()
    printed = OfflinePlanner.from_demo(demo, mode="printed")
    assert isinstance(printed, ReferencePlanner) and printed.commands_reference
    p0, q0 = printed.reference_start()
    assert np.array_equal(p0, demo.positions[0])
    ref = OfflinePlanner.from_demo(demo, mode="reference")
    assert not ref.commands_reference
    # its steps are the demo's own velocities, whatever the measured pose (no feedback gain)
    ff = OfflinePlanner.from_demo(demo, mode="feed-forward")
    far = np.array(demo.positions[0]) + 0.05
    a = printed.step(far, demo.quaternions[0], 0.02)
    b = ff.step(far, demo.quaternions[0], 0.02)
    assert np.array_equal(a.linear_velocity, b.linear_velocity)
    with pytest.raises(ValueError, match="printed"):
        OfflinePlanner.from_demo(demo, mode="trajectory")


def test_joint_integral_time_is_checked() -> None:
    assert ServoConfig().joint_integral_time == 0.0
    assert ServoConfig(joint_integral_time=0.1).joint_integral_time == 0.1
    with pytest.raises(ValueError, match="joint_integral_time"):
        ServoConfig(joint_integral_time=-1.0)


class _SteadyPush:
    """A hand that pushes the handle with a constant force (N, {B})."""

    def __init__(self, force: tuple[float, float, float]) -> None:
        self.force = np.array([*force, 0.0, 0.0, 0.0])

    def wrench(self, *_: object) -> np.ndarray:
        return self.force


@pytest.mark.parametrize("integral_time", [0.0, 0.1])
def test_joint_integral_action_removes_the_steady_deflection(integral_time: float) -> None:
    from pathlib import Path

    from posedyn_cli.config import load_pipeline, section
    from posedyn_cli.geometry.quaternion import quat_from_matrix
    from posedyn_cli.sim.config import CellConfig
    from posedyn_cli.sim.real_cell import RealisticCell
    from posedyn_cli.sim.realism_config import RealismConfig
    from posedyn_cli.sim.setup import mold_field_from_pipeline

    pl = load_pipeline(Path(__file__).parents[1] / "pipelines" / "paper.toml")
    cfg = section(pl, "cell", CellConfig)
    servo = ServoConfig(lookahead_time=0.03, gain=2000.0, joint_integral_time=integral_time)
    cell = RealisticCell(cfg, mold_field_from_pipeline(pl, cfg), RealismConfig(servo=servo))
    q = quat_from_matrix(np.column_stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]]))
    p0 = np.array([0.5, 0.0, float(cell.mold.height(np.array([0.5, 0.0]))) + 0.05])
    cell.reset(p0, q)
    cell.set_hand(_SteadyPush((20.0, 0.0, 0.0)))
    for _ in range(100):  # 2 s at 50 Hz, the same pose commanded throughout
        cell.command(p0, q)
    deflection = float(np.linalg.norm(cell.read().position - p0))
    if integral_time == 0.0:
        assert deflection > 2e-4  # a PD servo yields to the steady 20 N: creep under eq. 15
    else:
        assert deflection < 0.1 * 2e-4  # the integral holds the set-point (T_i = 0.1 s)


def _offline_episode(mode: str, lag: float):
    from motion_fakes import FakeRobot

    from posedyn_cli.control.admittance import AdmittanceParams
    from posedyn_cli.control.episode import EpisodeControllers, run_episode
    from posedyn_cli.control.motion import InteractionMotion
    from posedyn_cli.control.supervisor import Supervisor, SupervisorParams
    from posedyn_cli.interfaces.subtask import Subtask

    demo = synthetic_demo()
    planner = OfflinePlanner.from_demo(demo, mode=mode)
    # the arm starts 2 mm beside the demo's first pose and (lag > 0) trails its command
    robot = FakeRobot(demo.positions[0] + [0.002, 0.0, 0.0], demo.quaternions[0], lag=lag)
    sup = Supervisor(
        SupervisorParams(), demo.positions[-1], 30.0, len(demo.t) - 1.0, Subtask.EXECUTE
    )
    a = AdmittanceParams(mass=(0.8, 0.8, 0.8, 0.1, 0.1, 0.1), damping=(0.4,) * 6)
    controllers = EpisodeControllers(
        ContactMotion.from_params(AdmittanceCParams(), SpeedLimits()),
        InteractionMotion.from_params(a, SpeedLimits()),
        sup,
    )
    log = run_episode(robot, planner, controllers, command_base="measured")
    return demo, planner, log.arrays()


def test_printed_offline_commands_the_reference_whatever_the_arm_does() -> None:
    demo, planner, tight = _offline_episode("printed", lag=0.0)
    _, _, lagging = _offline_episode("printed", lag=0.5)
    # until the tool meets the fake's surface at z = 0 (the contact force then differs)
    free = (tight["position"][:, 2] > 0)[: len(lagging["position"])] & (
        lagging["position"][: len(tight["position"]), 2] > 0
    )
    n = int(np.argmin(free)) if not free.all() else len(free)
    assert n > 20
    # the command never reads the measured pose: the same for an arm that lags its command
    assert np.array_equal(tight["command_position"][:n], lagging["command_position"][:n])
    # it is the reference plus admittance C's corrections along the tool axis: each step's
    # command increment less the reference's is along the previous command's tool axis
    from posedyn_cli.geometry.quaternion import tool_axis

    cmd, cq = tight["command_position"], tight["command_quaternion"]
    ref = np.array([planner.reference(0.02 * (k + 1))[0] for k in range(n)])
    assert np.allclose(
        cmd[0] - ref[0],
        float((cmd[0] - ref[0]) @ tool_axis(demo.quaternions[0]))
        * np.array(tool_axis(demo.quaternions[0])),
        atol=1e-12,
    )
    for k in range(1, n):
        extra = (cmd[k] - cmd[k - 1]) - (ref[k] - ref[k - 1])
        z = np.array(tool_axis(cq[k - 1]))
        assert np.linalg.norm(extra - (extra @ z) * z) < 1e-12
    # the measured-pose playback (eq. 15) commands otherwise when the arm lags
    _, _, ff_tight = _offline_episode("feed-forward", lag=0.0)
    _, _, ff_lag = _offline_episode("feed-forward", lag=0.5)
    assert not np.allclose(ff_tight["command_position"][:n], ff_lag["command_position"][:n])


def test_a_run_that_never_recontacted_has_no_resume_distance_to_golden() -> None:
    """A let-go never followed by a recontact leaves no resume distance: that run's result,
    not a gap the golden writer must refuse; a recontact without the distance still is."""
    from pathlib import Path
    from types import SimpleNamespace

    from posedyn_cli.errors import DataError
    from posedyn_cli.report.golden import check_golden_metrics
    from posedyn_cli.report.tables import METRICS

    golden = {m.source: 1.0 for m in METRICS if m.golden}

    def row(**metrics: object) -> SimpleNamespace:
        run = SimpleNamespace(metrics={**golden, **metrics}, path=Path("/runs/ds-interaction"))
        return SimpleNamespace(runs=[run], planner="ds", scenario="interaction")

    never = row(n_interactions=2, resume_distances_m=[None, None], resume_distance_max_m=None)
    check_golden_metrics([never])
    lost = row(n_interactions=2, resume_distances_m=[0.01, None], resume_distance_max_m=None)
    with pytest.raises(DataError, match="resume_distance_max_m"):
        check_golden_metrics([lost])
