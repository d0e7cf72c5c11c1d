"""posedyn ursim's simulated operators and start poses, and its period without a client
(the emulator built in-process on free ports; no ur_rtde needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from posedyn_cli.config import load_pipeline
from posedyn_cli.errors import ConfigError
from posedyn_cli.geometry.quaternion import angular_distance, rotation_matrix
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.task.scenario import TOUCH_OFF_TRAVEL, start_pose
from posedyn_cli.task.setup import task_settings_of
from posedyn_cli.ursim.arm import Mode
from posedyn_cli.ursim.control_script import Cmd
from posedyn_cli.ursim.server import UrSim

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "realistic.toml"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
REFERENCE = REPO / "datasets" / "demos" / "layup-reference.parquet"
FREE = {"rtde": 0, "dashboard": 0, "script": (0,)}


def make(**kw: object) -> UrSim:
    return UrSim(PIPELINE, "127.0.0.1", ports=FREE, ft_port=0, **kw)  # type: ignore[arg-type]


def tip(sim: UrSim) -> tuple[np.ndarray, np.ndarray]:
    st = sim.arm.cell.read()
    return st.position, st.quaternion


def test_a_scenario_hand_starts_at_the_scenarios_pose_and_waits_for_the_script() -> None:
    sim = make(hand="interaction", demo=DEMO2, seed=3)
    try:
        demo = read_trajectory(DEMO2)
        settings = task_settings_of(load_pipeline(PIPELINE), "interaction")
        p, q = start_pose(demo, settings.reproduce.scenario)
        assert settings.touch_off_speed > 0  # realistic: backed off for the touch-off
        p = p - 0.5 * TOUCH_OFF_TRAVEL * rotation_matrix(q)[:, 2]
        tp, tq = tip(sim)
        assert np.linalg.norm(tp - p) < 1e-4 and float(angular_distance(tq, q)) < 1e-3
        assert sim.hand is not None and sim.hand.t0 is None
        sim.script_received('def rtde_control():\n  textmsg("RTDE Control Script Loaded")\nend')
        assert sim.state.program_running and sim.hand.t0 == sim.arm.cell.time
    finally:
        sim.net.close()


def test_the_demo2_hand_pushes_along_the_tool_axis_once_started() -> None:
    sim = make(hand="demo2", reference=REFERENCE)
    try:
        ref = read_trajectory(REFERENCE)
        tp, _ = tip(sim)
        assert np.linalg.norm(tp - ref.positions[0]) < 1e-4  # [demo2].start_gap = 0
        sim.script_received('def rtde_control():\n  textmsg("RTDE Control Script Loaded")\nend')
        for _ in range(200):
            sim._period(0.0)
            sim.k += 1
        w = sim.arm.cell.hand_wrench
        z = sim.arm.r[:, 2]
        assert float(w[:3] @ z) > 1.0  # pressing along +z_tool, into the mold
    finally:
        sim.net.close()


def test_unknown_choices_and_missing_files_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="--hand must be one of"):
        make(hand="juggler")
    with pytest.raises(ConfigError, match="needs --reference"):
        make(hand="demo2")
    with pytest.raises(ConfigError, match="--start must be one of"):
        make(start="none")


def test_without_a_program_the_arm_holds_and_a_servo_target_moves_it() -> None:
    sim = make()
    try:
        p0 = sim.arm.p.copy()
        for _ in range(50):
            sim._period(0.0)
            sim.k += 1
        assert np.linalg.norm(sim.arm.p - p0) < 1e-5
        sim.script_received('def rtde_control():\n  textmsg("RTDE Control Script Loaded")\nend')
        regs = sim.state.registers
        target = list(sim.arm.tcp_pose())
        target[2] += 0.01
        regs.in_double[:11] = [*target, 0.1, 0.1, 0.002, 0.1, 300.0]
        regs.in_int[0] = int(Cmd.SERVOL)
        for _ in range(1000):
            sim._period(0.0)
            sim.k += 1
        assert sim.arm.mode == Mode.SERVO and regs.out_int[0] == 1  # ready, real-time
        assert abs(sim.arm.p[2] - target[2]) < 5e-4
        regs.in_int[0] = int(Cmd.STOP_SCRIPT)
        sim._period(0.0)
        assert not sim.state.program_running
    finally:
        sim.net.close()


@pytest.mark.parametrize("how, code", [("duration", 0), ("sigterm", 143)])
def test_the_stats_file_is_written_on_exit(tmp_path: Path, how: str, code: int) -> None:
    import json
    import os
    import select
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "stats.json"
    host = f"127.0.{20 + os.getpid() % 200}.{250 if how == 'duration' else 251}"
    args = [sys.executable, "-m", "posedyn_cli", "ursim", "--host", host,
            "--pipeline", str(PIPELINE), "--stats", str(out)]  # fmt: skip
    if how == "duration":
        args += ["--duration", "1"]
    p = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    assert select.select([p.stdout], [], [], 120)[0], "no ready line"
    line = p.stdout.readline()
    assert line.startswith("ursim ready"), p.communicate()[1]
    if how == "sigterm":
        time.sleep(1.0)
        p.send_signal(signal.SIGTERM)
    assert p.wait(60) == code
    s = json.loads(out.read_text())
    assert s["cycles"] >= (500 if how == "duration" else 10)
    assert s["motion_commands"] == 0 and "step_ms" in s and "overruns" in s
