"""The UR robot backend against a kinematic stand-in of ur_rtde (tests/robot_fakes.py):
the frames, the limits, every stop rule, the dry run and the run directory."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from posedyn_cli.control.sensing import contact_wrench, inner_wrench, operator_wrench
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.interfaces.robot import RobotState, ToolGeometry
from posedyn_cli.io.run_dir import RUN_DIR_FILES, read_run_dir
from posedyn_cli.robot import client
from posedyn_cli.robot.frames import pose_from_ur, pose_to_ur, tcp_offset, wrench_at_sensor
from posedyn_cli.robot.limits import SafetyLimits, workspace_box
from posedyn_cli.robot.ur_robot import GuardedPlanner, RobotStopError, ServoSettings, UrRobot
from tests.robot_fakes import FakeArm

REPO = Path(__file__).resolve().parents[1]
TOOL = ToolGeometry(inner_sensor=0.01, handle=0.06, outer_sensor=0.12, tip=0.22)
DOWN = quat_from_rotvec([math.pi, 0.0, 0.0])  # tool z along -z_B
PIPELINE = REPO / "pipelines" / "layup.toml"
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"


def _limits(**kw: object) -> SafetyLimits:
    args: dict = dict(
        max_linear_speed=0.25,
        max_angular_speed=1.0,
        max_force=50.0,
        lo=(-1.0, -1.0, -1.0),
        hi=(1.0, 1.0, 1.0),
        lead_time=0.12,
    )
    args.update(kw)
    return SafetyLimits(**args)


def _robot(arm: FakeArm, **kw: object) -> UrRobot:
    return UrRobot(arm.link(), TOOL, arm.period, kw.pop("limits", _limits()), **kw)  # type: ignore[arg-type]


# -- frames --------------------------------------------------------------------------


def test_pose_round_trip_and_tcp():
    q = quat_mul(quat_from_rotvec([0.3, -0.2, 0.1]), DOWN)
    p = np.array([0.5, -0.1, 0.2])
    pose = pose_to_ur(p, q)
    assert np.linalg.norm(pose[3:]) <= math.pi + 1e-12
    p2, q2 = pose_from_ur(pose)
    assert np.allclose(p2, p)
    assert abs(abs(float(q2 @ q)) - 1.0) < 1e-12
    assert tcp_offset(TOOL) == [0.0, 0.0, 0.22, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="6 finite"):
        pose_from_ur([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])


def test_press_reads_as_positive_contact_force():
    # the mold pushes the tool up (+z_B) with 10 N; the tool points down: F_e,z = +10 N
    w = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]
    inner = wrench_at_sensor(w, DOWN, TOOL.tip, TOOL.inner_sensor)
    outer = wrench_at_sensor(w, DOWN, TOOL.tip, TOOL.outer_sensor)
    state = RobotState(0.0, np.zeros(3), DOWN, inner, outer)
    assert contact_wrench(state, TOOL)[2] == pytest.approx(10.0)
    # one sensor for both: the operator's wrench is nothing
    assert np.allclose(operator_wrench(state, TOOL, "B"), 0.0, atol=1e-12)


def test_wrench_moved_to_the_sensor_and_back_to_the_tip():
    # a sideways push on the tip, no torque about it: S_in sees the lever's torque, and
    # moved back to the tip by the controllers' code the torque is gone again
    q = quat_mul(quat_from_rotvec([0.0, 0.4, 0.0]), DOWN)
    w = np.array([5.0, -2.0, 3.0, 0.0, 0.0, 0.0])
    inner = wrench_at_sensor(w, q, TOOL.tip, TOOL.inner_sensor)
    assert np.linalg.norm(inner[3:]) == pytest.approx(
        (TOOL.tip - TOOL.inner_sensor) * np.linalg.norm(np.cross([0, 0, 1], inner[:3]))
    )
    state = RobotState(0.0, np.zeros(3), q, inner, np.zeros(6))
    back = inner_wrench(state, TOOL, "B")
    assert np.allclose(back, w, atol=1e-12)


def test_missing_ur_rtde_is_one_line(monkeypatch):
    def no_module(name: str):
        raise ImportError(name)

    monkeypatch.setattr(client.importlib, "import_module", no_module)
    with pytest.raises(ConfigError, match=r"pip install posedyn\[robot\]"):
        client.connect("127.0.0.9", 0.02)


# -- limits --------------------------------------------------------------------------


def test_limits_name_each_breach():
    lim = _limits(lo=(0.0, -0.5, 0.0), hi=(1.0, 0.5, 0.5))
    p, q = np.array([0.5, 0.0, 0.2]), DOWN
    assert lim.check_command(p, q, p, q) is None
    assert "workspace: z" in lim.check_command(p + [0, 0, 0.4], q, p, q)
    far = p + [0.0, 0.031, 0.0]  # 0.25 m/s x 0.12 s = 30 mm
    assert "ahead of the arm" in lim.check_command(far, q, p, q)
    turned = quat_mul(quat_from_rotvec([0.0, 0.0, 0.13]), q)  # 1 rad/s x 0.12 s
    assert "turned from the arm" in lim.check_command(p, turned, p, q)
    assert lim.check_reading(np.zeros(6), np.zeros(6), np.zeros(6)) is None
    assert "S_out force" in lim.check_reading(np.zeros(6), np.zeros(6), np.array([0, 0, 51.0]))
    assert "TCP speed" in lim.check_reading([0.4, 0, 0, 0, 0, 0], np.zeros(6), np.zeros(6))
    lo, hi = workspace_box(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]), 0.1)
    assert lo == (-0.1, -0.1, -0.1) and hi == (1.1, 2.1, 3.1)


# -- the robot and its stop rules ----------------------------------------------------


def _streaming(arm: FakeArm, **kw: object) -> tuple[UrRobot, RobotState]:
    robot = _robot(arm, **kw)
    robot.set_tool()
    robot.start()
    return robot, robot.read()


def test_commands_stream_with_servol_and_the_watchdog():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm)
    assert arm.tcp == [0.0, 0.0, 0.22, 0.0, 0.0, 0.0]
    assert arm.watchdog == pytest.approx(10.0)
    for k in range(5):
        robot.command(state.position + [0.0, 0.001 * (k + 1), 0.0], state.quaternion)
        new = robot.read()
    # one servoL to enter servo mode at the present pose, then one per period
    assert arm.calls["servoL"] == 6 and arm.calls["kickWatchdog"] >= 6
    assert new.position[1] == pytest.approx(0.005)
    assert new.t - state.t == pytest.approx(5 * arm.period)
    assert len(robot.timing.work) == 5


def test_speedl_reaches_the_commanded_pose():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm, servo=ServoSettings(mode="speedL"))
    robot.command(state.position + [0.002, 0.0, 0.0], state.quaternion)
    assert arm.calls["speedL"] == 2 and arm.calls["servoL"] == 0  # the mode's zero, then one
    assert robot.read().position[0] == pytest.approx(0.502)
    robot.stop("done")
    assert arm.calls["speedStop"] == 1


@pytest.mark.parametrize(
    ("fault", "reason"),
    [
        ("protective", "protective stop"),
        ("estop", "emergency stop"),
        ("drop", "lost connection"),
        ("script", "control script is no longer running"),
    ],
)
def test_a_fault_of_the_robot_stops_with_its_reason(fault, reason):
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm)

    def inject(n: int) -> None:
        if n == 3:
            setattr(
                arm,
                {
                    "protective": "protective",
                    "estop": "estop",
                    "drop": "connected",
                    "script": "program_running",
                }[fault],
                fault in ("protective", "estop"),
            )

    arm.on_motion = inject
    with pytest.raises(RobotStopError, match=reason):
        for _ in range(10):
            robot.command(state.position, state.quaternion)
            state = robot.read()
    robot.stop()
    assert robot.stop_reason is not None and reason in robot.stop_reason
    # a stop is sent where the link and the program are there; else the controller holds
    assert arm.calls["servoStop"] == (1 if fault in ("protective", "estop") else 0)


def test_a_frozen_robot_clock_is_a_lost_connection():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm, stale_time=0.05)
    arm.freeze_time = True
    with pytest.raises(RobotStopError, match="no new robot state"):
        for _ in range(100):
            robot.command(state.position, state.quaternion)
            state = robot.read()
            time.sleep(0.002)


def test_a_slow_period_is_a_missed_deadline():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN, period=0.01)
    robot, state = _streaming(arm, max_overrun=3.0)
    robot.command(state.position, state.quaternion)
    state = robot.read()
    time.sleep(0.05)  # 5 periods of work, above the 20 ms floor
    with pytest.raises(RobotStopError, match="missed deadline"):
        robot.command(state.position, state.quaternion)
    assert arm.calls["servoL"] == 2  # the mode's and one period's: the late one is not sent


def test_a_command_beyond_the_limits_is_not_sent():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm, limits=_limits(hi=(1.0, 1.0, 0.25)))
    with pytest.raises(RobotStopError, match="outside the workspace"):
        robot.command(state.position + [0.0, 0.0, 0.06], state.quaternion)
    assert arm.calls["servoL"] == 1  # only the one that holds the pose


def test_a_planner_exception_ends_the_run_at_the_next_command():
    class Broken:
        name = "broken"
        has_force = True

        def reset(self, p, q):
            pass

        def step(self, p, q, dt):
            raise ZeroDivisionError("boom")

        def desired_force(self, i):
            return 1.0

    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm)
    guarded = GuardedPlanner(Broken(), robot.fail)
    step = guarded.step(state.position, state.quaternion, 0.02)
    assert isinstance(step, PlannerStep) and np.allclose(step.position, state.position)
    with pytest.raises(RobotStopError, match="planner exception.*ZeroDivisionError: boom"):
        robot.command(step.position, step.quaternion)
    assert arm.calls["servoL"] == 1  # only the one that holds the pose


def test_a_dry_run_sends_nothing_and_ends_after_its_time():
    arm = FakeArm([0.5, 0.0, 0.2], DOWN)
    robot, state = _streaming(arm, dry_run=True, dry_run_time=0.05)
    with pytest.raises(RobotStopError, match="dry run"):
        for _ in range(1000):
            robot.command(state.position + [0.001, 0, 0], state.quaternion)
            state = robot.read()
    assert arm.motions() == 0 and arm.watchdog is None
    assert len(robot.dry_commands) >= 1
    robot.stop()
    assert arm.calls["servoStop"] == 0


# -- the stage ------------------------------------------------------------------------


def _demo_arm(period: float = 0.02) -> FakeArm:
    from posedyn_cli.io.trajectory import read_trajectory

    demo = read_trajectory(DEMO)
    pos = demo.positions

    # the fake's surface runs through the demo's path, 5 mm above its tip: ~12 N pressed
    def surface(x: float, y: float) -> float:
        i = int(np.argmin((pos[:, 0] - x) ** 2 + (pos[:, 1] - y) ** 2))
        return float(pos[i, 2]) + 0.005

    from posedyn_cli.geometry.quaternion import rotation_matrix

    z = rotation_matrix(demo.quaternions[0])[:, 2]
    return FakeArm(pos[0] - 0.04 * z, demo.quaternions[0], period, surface)


def _stage(arm: FakeArm, out: Path, **kw: object):
    from posedyn_cli.stages.robot_run import RobotOptions, reproduce_on_robot

    opts = RobotOptions(host="127.0.0.9", **kw.pop("options", {}))  # type: ignore[arg-type]
    return reproduce_on_robot(
        PIPELINE,
        DEMO,
        None,
        "offline",
        "nominal",
        out,
        opts,
        link_factory=lambda host, period: arm.link(host),
        **kw,
    )


def test_stage_dry_run_moves_nothing_and_writes_nothing(tmp_path):
    arm = _demo_arm()
    res = _stage(arm, tmp_path / "run", options={"dry_run": True, "dry_run_time": 0.3})
    assert res.run_dir is None and not (tmp_path / "run").exists()
    assert arm.motions() == 0
    assert res.metrics["commands_logged"] >= 10 and res.metrics["motion_commands_sent"] == 0
    assert any("would command" in line for line in res.lines)


def test_stage_refuses_to_move_without_confirmation(tmp_path):
    arm = _demo_arm()
    with pytest.raises(ConfigError, match="--yes"):
        _stage(arm, tmp_path / "run")
    with pytest.raises(ConfigError, match="not confirmed"):
        _stage(arm, tmp_path / "run", confirm=lambda plan: False)
    assert arm.motions() == 0


def test_stage_runs_the_task_into_a_run_directory(tmp_path):
    arm = _demo_arm()
    res = _stage(arm, tmp_path / "run", confirm=lambda plan: True)
    assert res.aborted is None, res.aborted
    assert sorted(p.name for p in res.run_dir.iterdir() if p.name in RUN_DIR_FILES) == sorted(
        RUN_DIR_FILES
    )
    run = read_run_dir(res.run_dir)
    m = run.metrics
    assert m["end_state"] == "done" and m["coverage"] > 0.9
    assert m["position_rmse_m"] < 0.005
    robot = m["extra"]["robot"]
    assert robot["motion_commands"] == arm.motions() > 0
    assert arm.calls["zeroFtSensor"] == 1 and arm.calls["servoStop"] == 1
    assert "robot_work_s" in run.run.data.columns
    assert arm.bias[2] == 0.0  # zeroed in free space, before the contact


def test_stage_protective_stop_is_an_aborted_run_with_its_reason(tmp_path):
    arm = _demo_arm()

    def stop_at(n: int) -> None:
        if n == 200:
            arm.protective = True

    arm.on_motion = stop_at
    res = _stage(arm, tmp_path / "run", confirm=lambda plan: True)
    assert res.aborted is not None and "protective stop" in res.aborted
    run = read_run_dir(res.run_dir)
    assert run.metrics["aborted"] and "protective stop" in run.metrics["abort_reason"]
    reasons = run.events["reason"].tolist()
    assert any("protective stop" in r for r in reasons)
    assert arm.calls["servoStop"] == 1
    doc = json.loads((res.run_dir / "metrics.json").read_text())
    assert doc["outcome"] == "aborted"


def test_stage_ctrl_c_stops_the_arm_and_writes_nothing(tmp_path):
    arm = _demo_arm()

    def interrupt(n: int) -> None:
        if n == 150:
            raise KeyboardInterrupt

    arm.on_motion = interrupt
    with pytest.raises(KeyboardInterrupt):
        _stage(arm, tmp_path / "run", confirm=lambda plan: True)
    assert arm.calls["servoStop"] == 1 and arm.calls["stopScript"] == 1
    assert not (tmp_path / "run").exists()


def test_stage_refuses_an_arm_far_from_its_task(tmp_path):
    arm = _demo_arm()
    arm.p = arm.p + np.array([0.0, 0.0, 0.35])
    arm.p_prev = arm.p.copy()
    with pytest.raises(DataError, match="from the approach pose"):
        _stage(arm, tmp_path / "run", confirm=lambda plan: True)
    assert arm.motions() == 0


def test_stage_unreachable_robot_is_one_line(tmp_path):
    from posedyn_cli.stages.robot_run import RobotOptions, reproduce_on_robot

    def refuse(host: str, period: float):
        raise DataError(f"--robot {host}: cannot open the RTDE receive interface (refused)")

    with pytest.raises(DataError, match="--robot 127.0.0.9"):
        reproduce_on_robot(
            PIPELINE,
            DEMO,
            None,
            "offline",
            "nominal",
            tmp_path / "run",
            RobotOptions(host="127.0.0.9", dry_run=True),
            link_factory=refuse,
        )


# -- the external sensor's stream ---------------------------------------------------


def test_socket_sensor_reads_the_latest_line_and_reports_a_silent_stream():
    import socket
    import threading

    from posedyn_cli.robot.sensors import SensorError, SocketSensor, TaredSensor

    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    lines = [b"( 1.0 , 2.0 , 3.0 , 0.1 , 0.2 , 0.3 )\n", b"4 5 6 0.4 0.5 0.6\n"]
    go_on, done = threading.Event(), threading.Event()

    def serve() -> None:
        conn, _ = server.accept()
        conn.sendall(lines[0])
        go_on.wait(5)
        conn.sendall(lines[1])
        done.wait(5)  # then silent, still connected
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    sensor = SocketSensor("127.0.0.1", port, timeout=0.3)
    try:
        assert np.allclose(sensor.read(), [1, 2, 3, 0.1, 0.2, 0.3])
        tared = TaredSensor(sensor)
        tared.tare()
        go_on.set()
        time.sleep(0.1)
        assert np.allclose(tared.read(), [3, 3, 3, 0.3, 0.3, 0.3])
        time.sleep(0.5)
        with pytest.raises(SensorError, match="no reading for"):
            sensor.read()
        done.set()
        time.sleep(0.3)
        with pytest.raises(SensorError, match="stream was closed"):
            sensor.read()
    finally:
        done.set()
        sensor.close()
        server.close()


def test_outer_sensor_address_is_checked():
    from posedyn_cli.robot.sensors import parse_sensor_address

    assert parse_sensor_address("127.0.0.5:63351") == ("127.0.0.5", 63351)
    for bad in ("127.0.0.5", ":63351", "host:0", "host:port"):
        with pytest.raises(ConfigError, match="--outer-sensor"):
            parse_sensor_address(bad)
