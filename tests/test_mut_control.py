"""Behaviour of the control parameters and helpers that mutation testing found unchecked.

Mostly the validation of the gain and threshold tables at their boundaries (zero damping is
allowed, zero mass is not) and the messages that name the bad field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from motion_fakes import DOWN, FakeRobot, HandOperator, LinePlanner

from posedyn_cli.control.admittance import (
    Admittance1D,
    Admittance1DParams,
    Admittance6D,
    AdmittanceParams,
)
from posedyn_cli.control.episode import EpisodeControllers, planner_pose, run_episode
from posedyn_cli.control.force_admittance import AdmittanceC, AdmittanceCParams
from posedyn_cli.control.motion import (
    ContactMotion,
    InteractionMotion,
    SpeedLimits,
    integrate_pose,
)
from posedyn_cli.control.supervisor import REACH, Supervisor, SupervisorParams
from posedyn_cli.geometry import quaternion as Q
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.interfaces.subtask import Subtask

SIX = (1.0,) * 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mass": (1.0,) * 5}, "^mass and damping need 6 values each$"),
        ({"damping": (0.3,) * 7}, "^mass and damping need 6 values each$"),
        ({"mass": (1.0,) * 5 + (0.0,)}, "^mass must be > 0 and damping ≥ 0$"),
        ({"damping": (0.3,) * 5 + (-0.1,)}, "^mass must be > 0 and damping ≥ 0$"),
    ],
)
def test_admittance_a_params_are_checked(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        AdmittanceParams(**kwargs)


def test_admittance_boundaries_zero_damping_is_allowed() -> None:
    AdmittanceParams(mass=SIX, damping=(0.0,) * 6)
    Admittance1DParams(mass=1.0, damping=0.0)
    AdmittanceCParams(damping=0.0, stiffness=0.0)
    for bad in ({"mass": 0.0}, {"damping": -1e-9}):
        with pytest.raises(ValueError, match="^mass must be > 0 and damping ≥ 0$"):
            Admittance1DParams(**bad)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mass": 0.0}, "^mass must be > 0$"),
        ({"damping": -1.0}, "^damping and stiffness must be >= 0$"),
        ({"stiffness": -1.0}, "^damping and stiffness must be >= 0$"),
        ({"max_speed": 0.0}, "^max_speed must be > 0$"),
    ],
)
def test_admittance_c_params_are_checked(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        AdmittanceCParams(**kwargs)


def test_speed_limits_are_checked_and_cap_each_part_alone() -> None:
    for bad in ({"linear": 0.0}, {"angular": 0.0}):
        with pytest.raises(ValueError, match="^speed limits must be finite and > 0$"):
            SpeedLimits(**bad)
    caps = SpeedLimits(linear=0.1, angular=0.5)
    v, w = caps.apply(np.array([0.3, 0.4, 0.0]), np.array([0.0, 0.0, 0.2]))
    assert np.isclose(np.linalg.norm(v), 0.1) and np.allclose(v / 0.1, [0.6, 0.8, 0.0])
    assert np.allclose(w, [0.0, 0.0, 0.2])  # under its cap: unchanged
    v, w = caps.apply(np.array([0.0, 0.05, 0.0]), np.array([0.0, 3.0, 4.0]))
    assert np.allclose(v, [0.0, 0.05, 0.0]) and np.allclose(w, [0.0, 0.3, 0.4])


def test_admittance_reset_and_one_step_values() -> None:
    a = Admittance6D(AdmittanceParams(mass=(2.0,) * 6, damping=(0.5,) * 6))
    a.reset(np.ones(6))
    out = a.update(np.full(6, 1.0), dt=0.1)
    # v + dt (F - b v) / m = 1 + 0.1 (1 - 0.5) / 2
    assert np.allclose(out, 1.025)
    out[0] = 99.0  # a copy: the controller's state is untouched
    assert np.isclose(a.velocity[0], 1.025)
    a.reset()
    assert np.allclose(a.velocity, 0.0)
    b = Admittance1D(Admittance1DParams(mass=2.0, damping=0.5))
    b.reset(1.0)
    assert np.isclose(b.update(1.0, dt=0.1), 1.025)
    c = AdmittanceC(AdmittanceCParams(mass=1.0, damping=0.0, stiffness=0.0, max_speed=1.0))
    c.reset(rate=0.2)
    assert c.error == 0.0 and c.rate == 0.2


@pytest.mark.parametrize(
    "name",
    [
        "enter_force_y",
        "release_force_x",
        "release_force_y",
        "contact_force",
        "done_distance",
        "reach_alpha",
        "execute_alpha",
        "max_contact_force",
        "stall_time",
        "settle_time",
    ],
)
def test_supervisor_thresholds_must_be_positive(name: str) -> None:
    with pytest.raises(ValueError, match=f"{name} must be > 0, got 0"):
        SupervisorParams(**{name: 0.0})


def test_supervisor_choices_and_floors() -> None:
    with pytest.raises(ValueError, match="^interaction_wrench must be 'operator' or 'inner'$"):
        SupervisorParams(interaction_wrench="hand")
    with pytest.raises(ValueError, match="^interaction_frame must be 'E' or 'B'$"):
        SupervisorParams(interaction_frame="C")
    with pytest.raises(ValueError, match="reach_force_floor must be >= 0, got -1"):
        SupervisorParams(reach_force_floor=-1.0)
    with pytest.raises(ValueError, match="release_dwell must be >= 0, got -0.1"):
        SupervisorParams(release_dwell=-0.1)
    with pytest.raises(
        ValueError, match=r"^release_force_y must be below enter_force_y \(hysteresis\)$"
    ):
        SupervisorParams(release_force_y=8.0, enter_force_y=8.0)
    SupervisorParams(
        reach_force_floor=0.0, release_dwell=0.0, interaction_wrench="inner", interaction_frame="B"
    )
    with pytest.raises(ValueError, match="^initial subtask must be 'reach' or 'execute'$"):
        Supervisor(SupervisorParams(), np.zeros(3), 10.0, initial="hold")
    s = Supervisor(SupervisorParams(), [0, 0, 1], 10.0)
    assert s.subtask == REACH and s.end_position.dtype == np.float64


def _episode_controllers(**sup: object) -> tuple[LinePlanner, EpisodeControllers]:
    planner = LinePlanner(force=20.0, depth=0.004)
    a = AdmittanceParams(mass=(0.8, 0.8, 0.8, 0.1, 0.1, 0.1), damping=(0.4,) * 6)
    supervisor = Supervisor(
        SupervisorParams(**sup), planner.end, 30.0, planner.n - 1.0, Subtask.EXECUTE
    )
    return planner, EpisodeControllers(
        ContactMotion.from_params(AdmittanceCParams(), SpeedLimits()),
        InteractionMotion.from_params(a, SpeedLimits(0.2, 1.0)),
        supervisor,
    )


def test_episode_log_of_a_robot_whose_clock_starts_late() -> None:
    robot = FakeRobot([0.0, 0.0, -0.0015])
    robot.t = 7.0
    planner, controllers = _episode_controllers()
    seen: list[float] = []
    hooked: list[tuple[float, float]] = []
    log = run_episode(
        robot, planner, controllers, hook=lambda t, s: hooked.append((t, s.t)), progress=seen.append
    )
    a = log.arrays()
    n = len(log)
    assert np.allclose(a["t"], np.arange(n) * robot.control_period)  # time since the start
    assert seen == list(a["t"])
    # the hook runs before each command, not after the last row
    assert len(hooked) == n - 1 and all(np.isclose(s - t, 7.0) for t, s in hooked)
    assert a["subtask"][-1] == Subtask.DONE and set(a["subtask"][:-1].tolist()) == {Subtask.EXECUTE}
    assert np.allclose(a["normal_force"], a["contact"][:, 2])
    assert a["position"].shape == (n, 3) and a["quaternion"].shape == (n, 4)
    assert np.all(np.isfinite(a["step_time"])) and np.all(a["step_time"] >= 0.0)
    assert np.all(np.diff(a["demo_index"]) >= 0) and a["demo_index"][-1] > 0
    assert np.allclose(a["operator"], 0.0, atol=1e-9)  # nobody touches the tool
    # the commanded pose of a row is where the robot is at the next row (no lag)
    assert np.allclose(a["command_position"][:-1], a["position"][1:], atol=1e-12)
    assert np.allclose(a["command_position"][-1], a["position"][-1])
    assert np.any(a["correction_z"][:-1] != 0.0) and a["correction_z"][-1] == 0.0
    assert log.final_subtask == Subtask.DONE and not log.aborted and log.abort_reason is None
    assert log.wall_time > 0.0


def test_episode_checks_its_command_base() -> None:
    planner, controllers = _episode_controllers()
    with pytest.raises(ValueError, match="^command_base must be 'commanded' or 'measured'$"):
        run_episode(FakeRobot([0.0, 0.0, -0.0015]), planner, controllers, command_base="x")


@pytest.mark.parametrize(("wrench", "frame"), [("operator", "B"), ("inner", "E"), ("inner", "B")])
def test_episode_interaction_rules_on_each_wrench_and_frame(wrench: str, frame: str) -> None:
    # a hand pulling up and sideways: every reading of its wrench enters the interaction
    hand = HandOperator(t_grab=1.0, t_move=0.5, t_release=3.0, offset=[0.0, 0.03, 0.03])
    robot = FakeRobot([0.0, 0.0, -0.0015], operator=hand)
    planner, controllers = _episode_controllers(interaction_wrench=wrench, interaction_frame=frame)
    log = run_episode(robot, planner, controllers, command_base="measured")
    targets = [e.target for e in log.events]
    assert targets[0] == Subtask.INTERACTION and 1.0 <= log.events[0].t < 1.6
    assert log.final_subtask == Subtask.DONE


def test_integrate_pose_matches_the_quaternion_toolkit() -> None:
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = Q.quat_normalize(rng.normal(size=4))
        w = rng.normal(size=3)
        v = rng.normal(size=3)
        p, q1 = integrate_pose(np.array([1, 2, 3]), q, v, w, 0.1)
        assert np.allclose(p, [1, 2, 3] + 0.1 * v) and p.dtype == np.float64
        assert np.allclose(q1, Q.quat_mul(Q.quat_from_rotvec(0.1 * w), q), atol=1e-12)
    # a turn below the series switch-over keeps its relative accuracy
    _, q1 = integrate_pose(
        np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0.0, 0.0, 1e-11]), 0.1
    )
    assert np.isclose(q1[3], 0.5e-12, rtol=1e-9, atol=0) and q1[0] == 1.0


def _sup(**kw: object) -> Supervisor:
    return Supervisor(
        SupervisorParams(**kw), np.array([0.1, 0.0, 0.0]), max_duration=100.0, last_index=99.0
    )


def test_supervisor_reasons_give_the_distance_in_mm() -> None:
    z = np.zeros(3)
    s = _sup()
    s.update(0.0, np.array([0.098, 0.0, 0.0]), z, z, 1.0, False)
    assert s.subtask == Subtask.DONE and s.events[-1].reason == "end point reached (2.0 mm)"
    s = _sup(settle_time=0.5)
    far = np.array([0.05, 0.0, 0.0])
    for k in range(8):
        s.update(0.1 * k, far, z, z, 2.0 * k, True)
    assert s.subtask == Subtask.INCOMPLETE and s.events[-1].t == pytest.approx(0.6)
    assert s.events[-1].reason == "planner finished; tool 50.0 mm from the end point"
    s = _sup(stall_time=1.0)
    for k in range(30):
        s.update(0.1 * k, far, z, z, 99.0, False)
    assert s.events[-1].reason == (
        "planner at the end of the demo for 1 s; tool 50.0 mm from the end point"
    )


def test_stall_abort_says_where_the_tool_is() -> None:
    z = np.zeros(3)
    path = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]])
    s = Supervisor(
        SupervisorParams(stall_time=1.0),
        np.array([0.1, 0.0, 0.0]),
        100.0,
        last_index=99.0,
        path=path,
    )
    s.desired_force_for(Subtask.EXECUTE, 12.34)
    tool = np.array([0.05, 0.004, 0.0])
    for k in range(30):
        s.update(0.1 * k, tool, np.array([0.0, 0.0, 7.25]), z, 20.0, False)
    assert s.subtask == Subtask.ABORTED
    assert s.abort_reason == (
        "no progress along the demo for 1 s (stuck at sample 20; tool at "
        "(0.0500, 0.0040, 0.0000) m, 4.0 mm off the demo path; desired "
        "force 12.3 N, measured 7.2 N)"
    )
    # without a path the distance is left out
    s = Supervisor(
        SupervisorParams(stall_time=1.0), np.array([0.1, 0.0, 0.0]), 100.0, last_index=99.0
    )
    for k in range(30):
        s.update(0.1 * k, tool, np.array([0.0, 0.0, 1.0]), z, 20.0, False)
    assert s.abort_reason.endswith(
        "(stuck at sample 20; tool at (0.0500, 0.0040, 0.0000) m; "
        "desired force nan N, measured 1.0 N)"
    )
    s = Supervisor(
        SupervisorParams(stall_time=1.0),
        np.array([0.1, 0.0, 0.0]),
        100.0,
        last_index=99.0,
        path=np.zeros((0, 3)),
    )
    for k in range(30):
        s.update(0.1 * k, tool, z, z, 20.0, False)
    assert "mm off the demo path" not in s.abort_reason


def test_desired_force_is_alpha_times_the_demo_force_with_floor_and_limit() -> None:
    s = _sup(reach_alpha=0.5, execute_alpha=1.0, reach_force_floor=4.5, max_contact_force=50.0)
    assert s.desired_force_for(Subtask.EXECUTE, 2.0) == 2.0  # no floor in execution
    assert s.desired_force_for(Subtask.REACH, 20.0) == 10.0
    assert s.desired_force_for(Subtask.REACH, 2.0) == 4.5  # the floor outside execution
    assert s.desired_force_for(Subtask.INTERACTION, 0.0) == 4.5
    assert s.clipped_periods == 0 and s.clipped_max == 0.0
    # the default limit is 0.8 of the contact-force stop; each clipped period is counted
    assert s.desired_force_limit == pytest.approx(40.0)
    assert s.desired_force_for(Subtask.EXECUTE, 40.0) == 40.0 and s.clipped_periods == 0
    assert s.desired_force_for(Subtask.EXECUTE, 45.0) == 40.0
    assert s.desired_force_for(Subtask.EXECUTE, 60.0) == 40.0
    assert s.desired_force_for(Subtask.EXECUTE, 41.0) == 40.0
    assert s.clipped_periods == 3 and s.clipped_max == 60.0
    assert s.last_desired == 40.0
    s.desired_force_for(Subtask.EXECUTE, 3.0)
    assert s.last_desired == 3.0
    limited = _sup(max_desired_force=20.0)
    assert limited.desired_force_limit == 20.0
    assert limited.desired_force_for(Subtask.EXECUTE, 25.0) == 20.0 and limited.clipped_periods == 1


def test_abort_keeps_the_first_reason() -> None:
    s = _sup()
    s.abort(1.0, "first")
    s.abort(2.0, "second")
    assert s.abort_reason == "first" and s.subtask == Subtask.ABORTED
    assert [(e.t, e.target, e.reason) for e in s.events] == [(1.0, Subtask.ABORTED, "first")]


def test_planner_pose_removes_the_correction_along_the_tool_axis() -> None:
    # tool pointing down: z_E = -z_B, so a correction of +2 mm (into the surface) is 2 mm
    # below the planner's pose
    p = planner_pose(np.array([0.1, 0.2, 0.3]), DOWN, 0.002)
    assert np.allclose(p, [0.1, 0.2, 0.302], atol=1e-15)
    q = Q.quat_from_rotvec([0.0, np.pi / 2, 0.0])  # z_E along +x_B
    assert np.allclose(planner_pose(np.zeros(3), q, -0.01), [0.01, 0.0, 0.0], atol=1e-15)
    assert np.allclose(planner_pose([1, 2, 3], q, 0), [1.0, 2.0, 3.0])


class _NaNPlanner(LinePlanner):
    """The line planner that returns a NaN velocity (and position) from step ``bad_at``."""

    def __init__(self, bad_at: int, **kw: object) -> None:
        super().__init__(**kw)
        self.bad_at, self.k = bad_at, 0

    def step(self, position, quaternion, dt):
        out = super().step(position, quaternion, dt)
        self.k += 1
        if self.k < self.bad_at:
            return out
        bad = np.array([np.nan, 0.0, 0.0])
        return PlannerStep(
            bad, out.angular_velocity, out.position + bad, out.quaternion, out.demo_index, False
        )


def test_a_non_finite_planner_output_stops_the_run_holding_the_pose() -> None:
    planner = _NaNPlanner(bad_at=6, force=20.0, depth=0.004)
    _, controllers = _episode_controllers()
    controllers.supervisor.end_position = planner.end
    robot = FakeRobot([0.0, 0.0, -0.0015])
    log = run_episode(robot, planner, controllers)
    a = log.arrays()
    assert log.aborted and len(log) == 6
    assert log.abort_reason == (
        "non-finite command from planner at t=0.100 s (linear_velocity, position)"
    )
    # the last row holds the measured pose and keeps the demo index reached before
    assert np.array_equal(a["command_position"][-1], a["position"][-1])
    assert np.array_equal(a["command_quaternion"][-1], a["quaternion"][-1])
    assert a["demo_index"][-1] == a["demo_index"][-2]
    assert a["subtask"][-1] == Subtask.EXECUTE and a["correction_z"][-1] == 0.0
    assert np.isfinite(a["desired_force"]).all()


def test_non_finite_names_every_bad_value() -> None:
    from posedyn_cli.control.episode import _non_finite

    assert _non_finite(a=1.0, b=np.zeros(3)) == ""
    assert _non_finite(a=np.inf, b=[0.0, np.nan], c=2.0, d="text", e=None) == "a, b, d, e"


class _RecordingPlanner(LinePlanner):
    """The line planner, recording the poses it is reset at and stepped from."""

    def __init__(self, **kw: object) -> None:
        super().__init__(**kw)
        self.resets: list[tuple[np.ndarray, np.ndarray]] = []
        self.inputs: list[np.ndarray] = []

    def reset(self, position, quaternion) -> None:
        self.resets.append((np.array(position, float), np.array(quaternion, float)))

    def step(self, position, quaternion, dt):
        self.inputs.append(np.array(position, float))
        return super().step(position, quaternion, dt)


def _run(robot: FakeRobot, initial: str = Subtask.EXECUTE, planner=None, **kw: object):
    planner = planner or _RecordingPlanner(force=20.0, depth=0.004)
    a = AdmittanceParams(mass=(0.8, 0.8, 0.8, 0.1, 0.1, 0.1), damping=(0.4,) * 6)
    sup_kw = {k: kw.pop(k) for k in list(kw) if k in SupervisorParams.__dataclass_fields__}
    supervisor = Supervisor(SupervisorParams(**sup_kw), planner.end, 30.0, planner.n - 1.0, initial)
    controllers = EpisodeControllers(
        ContactMotion.from_params(AdmittanceCParams(), SpeedLimits()),
        InteractionMotion.from_params(a, SpeedLimits(0.2, 1.0)),
        supervisor,
    )
    return planner, run_episode(robot, planner, controllers, **kw)


def test_episode_log_columns_are_the_readings_and_the_subtask_values() -> None:
    robot = FakeRobot([0.0, 0.0, 0.01])  # 1 cm above the surface: reach, then execute
    q0 = robot.quaternion.copy()
    planner, log = _run(robot, initial=Subtask.REACH, reach_alpha=0.25, reach_force_floor=0.0)
    a = log.arrays()
    n = len(log)
    assert len(planner.resets) == 1
    assert np.allclose(planner.resets[0][0], [0.0, 0.0, 0.01])
    assert np.allclose(planner.resets[0][1], q0)
    sub = a["subtask"]
    assert sub[0] == Subtask.REACH and Subtask.EXECUTE in sub and sub[-1] == Subtask.DONE
    (switch,) = [e for e in log.events if e.target == Subtask.EXECUTE]
    k = int(np.flatnonzero(sub == Subtask.EXECUTE)[0])
    assert np.isclose(a["t"][k], switch.t)  # the row of a switch has the new subtask
    # α and the desired force follow the row's subtask (the last row: the one it ended in)
    body = slice(0, n - 1)
    alpha = np.where(sub[body] == Subtask.EXECUTE, 1.0, 0.25)
    assert np.allclose(a["alpha"][body], alpha)
    assert np.allclose(a["desired_force"][body], 20.0 * alpha)
    assert a["alpha"][-1] == 1.0 and a["desired_force"][-1] == 20.0
    assert a["inner"].shape == (n, 6) and a["outer"].shape == (n, 6)
    assert a["command_quaternion"].shape == (n, 4)
    # the outer sensor sees the contact only; -S_out along z_E is the pressing force
    assert np.allclose(a["outer"][:, 2], -a["contact"][:, 2], atol=1e-9)
    assert np.allclose(a["inner"][:, :3], a["outer"][:, :3], atol=1e-9)  # nobody holds it
    assert np.all(a["step_time"] >= 0.0) and a["step_time"].sum() <= log.wall_time


def test_interaction_rows_carry_no_force_correction() -> None:
    hand = HandOperator(t_grab=1.0, t_move=0.5, t_release=3.0, offset=[0.0, 0.03, 0.03])
    _, log = _run(FakeRobot([0.0, 0.0, -0.0015], operator=hand))
    a = log.arrays()
    inter = a["subtask"] == Subtask.INTERACTION
    assert inter.any() and np.all(a["correction_z"][inter] == 0.0)
    assert np.all(a["alpha"][inter] == SupervisorParams().reach_alpha)
    grab = log.events[0]
    assert a["subtask"][int(np.flatnonzero(np.isclose(a["t"], grab.t))[0])] == Subtask.INTERACTION


QUARTER_TURN = Q.quat_mul(Q.quat_from_rotvec([0.0, 0.0, np.pi / 2]), DOWN)


@pytest.mark.parametrize("wrench", ["operator", "inner"])
@pytest.mark.parametrize("frame", ["E", "B"])
def test_interaction_rules_read_the_axes_of_their_frame(wrench: str, frame: str) -> None:
    # the tool turned a quarter about z_B: a hand pushing along x_B pushes along ±y_E, which
    # starts an interaction in {E} axes; in {B} axes it is |f_x|, which has no threshold
    def push(t: float, tip: np.ndarray) -> np.ndarray:
        return np.array([12.0, 0.0, 0.0]) if 0.5 <= t < 0.7 else np.zeros(3)

    robot = FakeRobot([0.0, 0.0, -0.0015], quaternion=QUARTER_TURN, operator=push)
    _, log = _run(robot, interaction_wrench=wrench, interaction_frame=frame)
    entered = [e for e in log.events if e.target == Subtask.INTERACTION]
    assert bool(entered) is (frame == "E"), [e.reason for e in log.events]


def test_planner_input_measured_or_force_compensated() -> None:
    planner, log = _run(FakeRobot([0.0, 0.0, -0.0015]))
    assert np.allclose(np.array(planner.inputs), log.arrays()["position"])
    comp, log_c = _run(FakeRobot([0.0, 0.0, -0.0015]), planner_input="force-compensated")
    a = log_c.arrays()
    diff = np.array(comp.inputs) - a["position"]
    # the planner sees the measured pose less the controller's correction along z_E = -z_B
    assert np.allclose(diff[:, :2], 0.0, atol=1e-15)
    assert np.all(diff[0] == 0.0) and np.max(np.abs(diff[:, 2])) > 1e-4
    with pytest.raises(
        ValueError, match="^planner_input must be one of measured, force-compensated$"
    ):
        _run(FakeRobot([0.0, 0.0, -0.0015]), planner_input="compensated")


def test_command_base_on_a_lagging_arm() -> None:
    # the arm covers half of each commanded step: re-based on the measured pose every period
    # it moves at half the speed; added to the last command it keeps the planned speed
    commanded = _run(FakeRobot([0.0, 0.0, -0.0015], lag=0.5))[1]
    measured = _run(FakeRobot([0.0, 0.0, -0.0015], lag=0.5), command_base="measured")[1]
    tight = _run(FakeRobot([0.0, 0.0, -0.0015], lag=0.5), rebase_distance=1e-5)[1]
    assert commanded.final_subtask == measured.final_subtask == Subtask.DONE
    assert len(measured) > 1.6 * len(commanded)
    assert len(tight) > 1.6 * len(commanded)  # re-based every period, like "measured"
    a = commanded.arrays()
    gap = np.linalg.norm(a["command_position"][:-1] - a["position"][1:], axis=1)
    assert gap.max() > 1e-4  # the commands ran ahead of the arm without re-basing


def test_default_rebase_distance_is_5_mm() -> None:
    # a very slow arm falls behind its commands until they are 5 mm ahead, then re-bases
    _, log = _run(FakeRobot([0.0, 0.0, -0.0015], lag=0.97))
    a = log.arrays()
    ahead = np.linalg.norm(a["command_position"][:-1] - a["position"][1:], axis=1)
    step = 0.02 * 0.02  # one period of the planner's speed
    assert 0.005 - 2 * step < ahead.max() <= 0.005 + 3 * step


def test_a_non_finite_motion_command_names_the_command_and_the_inputs() -> None:
    class NaNForce(_RecordingPlanner):
        def desired_force(self, demo_index: float) -> float:
            return float("nan") if demo_index > 3 else self.force

    _, log = _run(FakeRobot([0.0, 0.0, -0.0015]), planner=NaNForce(force=20.0, depth=0.004))
    a = log.arrays()
    assert log.aborted and log.abort_reason.startswith(
        "non-finite command from the motion controller at t="
    )
    assert log.abort_reason.endswith("(position, desired_force, correction)")
    assert a["desired_force"][-1] == 0.0 and a["correction_z"][-1] == 0.0
    assert a["subtask"][-1] == Subtask.EXECUTE
    assert np.array_equal(a["command_position"][-1], a["position"][-1])

    class NaNRobot(FakeRobot):
        def read(self):
            s = super().read()
            if self.t > 0.1:
                s.wrench_inner[:] = np.nan
                s.wrench_outer[:] = np.nan
            return s

    _, log = _run(NaNRobot([0.0, 0.0, -0.0015]))
    assert log.aborted and log.abort_reason.endswith(
        "; non-finite input: contact_wrench, operator_wrench)"
    ), log.abort_reason


def test_a_planner_failing_at_once_holds_the_start() -> None:
    planner = _NaNPlanner(bad_at=1, force=20.0, depth=0.004)
    _, log = _run(FakeRobot([0.0, 0.0, -0.0015]), planner=planner)
    a = log.arrays()
    assert len(log) == 1 and a["demo_index"][0] == 0.0
    assert log.abort_reason == (
        "non-finite command from planner at t=0.000 s (linear_velocity, position)"
    )


Z3 = np.zeros(3)
FAR = np.array([0.05, 0.0, 0.0])


def test_safety_limits_are_exclusive_at_their_values() -> None:
    s = _sup(max_contact_force=50.0)
    s.update(0.0, FAR, np.array([0.0, 0.0, 50.0]), Z3, 0.0, False)  # exactly the range
    assert s.subtask == Subtask.EXECUTE and s.abort_reason is None
    s.update(0.1, FAR, np.array([0.0, 30.0, 40.0001]), Z3, 1.0, False)
    assert s.subtask == Subtask.ABORTED
    s = Supervisor(SupervisorParams(), np.array([0.1, 0.0, 0.0]), max_duration=2.0)
    s.update(2.0, FAR, Z3, Z3, 0.0, False)  # exactly the duration
    assert s.subtask == Subtask.REACH
    s.update(2.25, FAR, Z3, Z3, 1.0, False)
    assert s.subtask == Subtask.INCOMPLETE and s.abort_reason is None
    assert s.events[-1].reason == "time limit: task not completed within 2.0 s"


def test_done_distance_is_inclusive_and_reported_in_mm() -> None:
    s = _sup()
    s.update(0.0, np.array([0.1, 0.003, 0.0]), Z3, Z3, 0.0, False)
    assert s.subtask == Subtask.DONE and s.events[-1].reason == "end point reached (3.0 mm)"
    s = _sup(done_distance=0.1)
    s.update(0.0, np.array([0.01, 0.0, 0.0]), Z3, Z3, 0.0, False)
    assert s.events[-1].reason == "end point reached (90.0 mm)"


def test_contact_reason_and_the_first_grab_reason() -> None:
    s = _sup()
    s.update(0.0, FAR, np.array([0.0, 0.0, 4.0]), Z3, 0.0, False)
    assert s.subtask == Subtask.EXECUTE and s.events[-1].reason == "contact |f_z| 4.0 N"
    s.update(0.1, FAR, np.array([0.0, 0.0, 4.0]), np.array([1.0, 9.0, 0.0]), 1.0, False)
    assert s.events[-1].reason == "operator force |f_y| 9.0 N, |f_x| 1.0 N"


def test_enter_force_x_is_exclusive() -> None:
    s = _sup(enter_force_x=6.0)
    s.update(0.0, FAR, Z3, np.array([6.0, 0.0, 0.0]), 0.0, False)
    assert s.subtask == Subtask.REACH
    s.update(0.1, FAR, Z3, np.array([6.5, 0.0, 0.0]), 1.0, False)
    assert s.subtask == Subtask.INTERACTION


def test_planner_done_settle_counts_from_when_it_finished() -> None:
    s = _sup(settle_time=0.5)
    for k in range(40):
        t = 0.25 * k
        s.update(t, FAR, Z3, Z3, 2.0 * k, t >= 5.0)
        if s.finished:
            break
    assert s.subtask == Subtask.INCOMPLETE and s.events[-1].t == 5.75


def _grabbed(**kw: object) -> Supervisor:
    s = _sup(**kw)
    s.update(0.0, FAR, Z3, np.array([0.0, 9.0, 0.0]), 0.0, False)
    assert s.subtask == Subtask.INTERACTION
    return s


def test_release_thresholds_are_exclusive() -> None:
    s = _grabbed(release_dwell=0.0)
    s.update(0.25, FAR, Z3, np.array([4.0, 0.0, 0.0]), 0.0, False)  # |f_x| = 4 N: still held
    s.update(0.5, FAR, Z3, np.array([0.0, 2.0, 0.0]), 0.0, False)  # |f_y| = 2 N: still held
    assert s.subtask == Subtask.INTERACTION
    s.update(0.75, FAR, Z3, np.array([3.9, 1.9, 0.0]), 0.0, False)
    assert s.subtask == Subtask.REACH


def test_landing_at_exactly_the_contact_force_cuts_the_dwell_short() -> None:
    s = _grabbed(release_dwell=2.0)
    s.update(0.25, FAR, np.array([0.0, 0.0, 1.0]), np.array([0.0, 9.0, 0.0]), 0.0, False)
    s.update(0.5, FAR, np.array([0.0, 0.0, 3.0]), Z3, 0.0, False)  # lands at 3 N
    assert s.subtask == Subtask.REACH and "dwell cut short" in s.events[-1].reason


def test_a_grab_at_exactly_the_contact_force_is_still_in_contact() -> None:
    # |f_z| = 3 N counts as contact: the grab did not leave the mold, the dwell runs on
    s = _sup(release_dwell=2.0)
    s.update(0.0, FAR, np.array([0.0, 0.0, 3.0]), Z3, 0.0, False)
    s.update(0.25, FAR, np.array([0.0, 0.0, 3.0]), np.array([0.0, 9.0, 0.0]), 1.0, False)
    assert s.subtask == Subtask.INTERACTION
    s.update(0.5, FAR, np.array([0.0, 0.0, 3.0]), Z3, 1.0, False)
    s.update(0.75, FAR, np.array([0.0, 0.0, 3.0]), Z3, 1.0, False)
    assert s.subtask == Subtask.INTERACTION


def test_stall_timer_boundaries_and_interactions() -> None:
    # progress by exactly stall_progress each period is progress
    s = _sup(stall_time=1.0)
    for k in range(30):
        s.update(0.25 * k, FAR, Z3, Z3, float(k), False)
    assert not s.finished
    # no progress after t = 5: aborted once more than 1 s has passed, not at exactly 1 s
    s = _sup(stall_time=1.0)
    for k in range(40):
        t = 0.25 * k
        s.update(t, FAR, Z3, Z3, float(min(k, 20)), False)
        if s.finished:
            break
    assert s.subtask == Subtask.ABORTED and s.events[-1].t == 6.25
    # an interaction is no stall, however long it holds the arm
    s = _grabbed(stall_time=1.0)
    for k in range(1, 20):
        s.update(0.25 * k, FAR, Z3, np.array([0.0, 9.0, 0.0]), 0.0, False)
    assert s.subtask == Subtask.INTERACTION


def test_a_stall_one_sample_before_the_end_is_incomplete() -> None:
    s = _sup(stall_time=1.0)  # last_index 99, stall_progress 1
    for k in range(20):
        s.update(0.25 * k, FAR, Z3, Z3, 98.0, False)
    assert s.subtask == Subtask.INCOMPLETE


def test_motion_commands_keep_their_twists() -> None:
    step = PlannerStep(
        np.array([0.01, 0.0, 0.0]), np.array([0.0, 0.0, 0.1]), np.zeros(3), DOWN, 0.0, False
    )
    c = ContactMotion.from_params(AdmittanceCParams(), SpeedLimits(0.05, 0.2))
    assert c.limits == SpeedLimits(0.05, 0.2)
    cmd = c.command(np.zeros(3), DOWN, step, 10.0, 5.0, 0.02)
    assert cmd.correction.shape == (6,) and np.all(cmd.correction[3:] == 0.0)
    assert np.allclose(cmd.angular_velocity, [0.0, 0.0, 0.1])
    a = AdmittanceParams(mass=(1.0,) * 6, damping=(1.0,) * 6)
    i = InteractionMotion.from_params(a, SpeedLimits(1.0, 5.0))
    wrench = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    cmd = i.command(np.zeros(3), DOWN, step, wrench, 0.1)
    assert cmd.correction[5] > 0.0
    assert np.allclose(cmd.angular_velocity, step.angular_velocity + cmd.correction[3:])


def test_contact_motion_takes_its_gains() -> None:
    params = AdmittanceCParams(mass=2.0, damping=300.0)
    c = ContactMotion.from_params(params, SpeedLimits(0.05, 0.2))
    assert c.admittance.params == params


def test_wrench_readings_default_to_base_axes_and_check_the_frame() -> None:
    from posedyn_cli.control.sensing import inner_wrench, operator_wrench

    robot = FakeRobot(
        [0.0, 0.0, -0.001],
        quaternion=QUARTER_TURN,
        operator=lambda t, tip: np.array([5.0, 0.0, 0.0]),
    )
    state = robot.read()
    op_b = operator_wrench(state, robot.tool)
    assert np.allclose(op_b[:3], [5.0, 0.0, 0.0], atol=1e-9)
    assert np.allclose(op_b, operator_wrench(state, robot.tool, "B"))
    assert np.allclose(inner_wrench(state, robot.tool), inner_wrench(state, robot.tool, "B"))
    # in tool axes the push along x_B is along ±y_E
    assert np.isclose(abs(operator_wrench(state, robot.tool, "E")[1]), 5.0)
    assert np.isclose(abs(inner_wrench(state, robot.tool, "E")[1]), 5.0)
    for fn in (operator_wrench, inner_wrench):
        with pytest.raises(ValueError, match=r"^frame must be 'B' or 'E', got 'C'$"):
            fn(state, robot.tool, "C")


def test_admittance_c_implicit_step_with_stiffness() -> None:
    c = AdmittanceC(AdmittanceCParams(mass=1.0, damping=1.0, stiffness=50.0, max_speed=1.0))
    # from rest: ė₁ = Δf / (m/dt + b + k dt) = 0.5 / 16; then the spring pulls back on e
    assert c.update(0.5, 0.1) == pytest.approx(0.5 / 16.0, rel=1e-12)
    assert c.error == pytest.approx(0.1 * 0.5 / 16.0, rel=1e-12)
    expected = (1.0 * (0.5 / 16.0) / 0.1 + 0.5 - 50.0 * c.error) / 16.0
    assert c.update(0.5, 0.1) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "make",
    [
        lambda: SpeedLimits(math.inf, 1.0),
        lambda: SpeedLimits(0.1, math.inf),
    ],
)
def test_infinite_speed_limits_are_refused(make) -> None:
    with pytest.raises(ValueError, match="^speed limits must be finite and > 0$"):
        make()


def test_force_and_speed_params_must_be_finite() -> None:
    with pytest.raises(ValueError, match="^max_speed must be > 0$"):
        AdmittanceCParams(max_speed=math.inf)
    with pytest.raises(
        ValueError,
        match=r"^max_contact_force must be finite \(inf would turn "
        r"the stop off\)$",
    ):
        SupervisorParams(max_contact_force=math.inf)


def test_max_desired_force_range() -> None:
    for bad in (0.0, 50.5):
        with pytest.raises(
            ValueError, match="^max_desired_force must be > 0 and at most max_contact_force$"
        ):
            SupervisorParams(max_contact_force=50.0, max_desired_force=bad)
    for ok in (0.5, 50.0):
        params = SupervisorParams(max_contact_force=50.0, max_desired_force=ok)
        assert params.max_desired_force == ok


def test_integrate_pose_of_a_whole_radian() -> None:
    # one radian about z in one period: the exact sin(θ/2)/(θ/2), not its series
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    _, q1 = integrate_pose(np.zeros(3), q0, np.zeros(3), np.array([0.0, 0.0, 10.0]), 0.1)
    assert np.allclose(q1, [math.cos(0.5), 0.0, 0.0, math.sin(0.5)], rtol=0, atol=1e-14)


def test_abort_events_carry_the_reason() -> None:
    s = _sup()
    s.abort(0.5, "joint limit")
    assert s.events[-1].reason == "joint limit"


def test_admittance_c_explicit_correction_step() -> None:
    c = AdmittanceC(
        AdmittanceCParams(
            mass=2.0,
            damping=4.0,
            stiffness=50.0,
            max_speed=1.0,
            discretisation="explicit-correction",
        )
    )
    # ë = (Δf − b ė − k e) / m, ė ← ė + dt ë, e ← e + dt ė
    assert c.update(1.0, 0.1) == pytest.approx(0.1 * 1.0 / 2.0, rel=1e-12)
    e1 = 0.1 * 0.05
    assert c.error == pytest.approx(e1, rel=1e-12)
    expected = 0.05 + 0.1 * (1.0 - 4.0 * 0.05 - 50.0 * e1) / 2.0
    assert c.update(1.0, 0.1) == pytest.approx(expected, rel=1e-12)
    with pytest.raises(
        ValueError,
        match="^discretisation must be one of implicit, explicit-correction, printed$",
    ):
        AdmittanceCParams(discretisation="trapezoidal")
    with pytest.raises(ValueError, match="^discretisation 'explicit' was split: "):
        AdmittanceCParams(discretisation="explicit")


def test_a_non_finite_demo_index_is_named() -> None:
    class NaNIndex(LinePlanner):
        def step(self, position, quaternion, dt):
            out = super().step(position, quaternion, dt)
            return PlannerStep(
                out.linear_velocity,
                out.angular_velocity,
                out.position,
                out.quaternion,
                float("nan"),
                False,
            )

    _, log = _run(FakeRobot([0.0, 0.0, -0.0015]), planner=NaNIndex(force=20.0, depth=0.004))
    assert log.abort_reason == "non-finite command from planner at t=0.000 s (demo_index)"


def test_a_robot_error_is_logged_one_period_later() -> None:
    import time as _time

    robot = FakeRobot([0.0, 0.0, -0.0015], max_speed=0.001)
    tic = _time.perf_counter()
    _, log = _run(robot)
    elapsed = _time.perf_counter() - tic
    assert log.aborted and log.abort_reason == "tool speed over the limit"
    # the command of the last row failed: the stop is at the next period's time
    assert log.events[-1].t == pytest.approx(log.arrays()["t"][-1] + robot.control_period)
    assert 0.0 < log.wall_time <= elapsed
