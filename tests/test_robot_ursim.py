"""The robot path against ``posedyn ursim``: the unmodified ur_rtde client in posedyn's
robot backend drives the emulated UR5e (skipped without ur_rtde).

Each emulator runs in a subprocess on its own loopback address (127.1.N.k); a fault test
starts it just before the stage connects (the stage's ``link_factory``), so the fault's
controller time falls into the run. A fault ends the run in either phase: during the
moves to the start (a one-line error naming the reason, nothing written) or during the
task (the run written, aborted, the reason in its events and metrics); the tests accept
both and check the reason.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rtde_control")
pytest.importorskip("rtde_receive")

from posedyn_cli.errors import DataError  # noqa: E402
from posedyn_cli.io.run_dir import RUN_DIR_FILES, read_run_dir  # noqa: E402
from posedyn_cli.robot.client import connect  # noqa: E402
from posedyn_cli.stages.robot_run import RobotOptions, reproduce_on_robot  # noqa: E402

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"
REFERENCE = REPO / "datasets" / "demos" / "layup-reference.parquet"
_NET = 1 + os.getpid() % 250
_count = iter(range(1, 250))


class Emulator:
    """``posedyn ursim`` in a subprocess; its counters from ``--stats`` when stopped."""

    def __init__(self, tmp: Path, *args: object) -> None:
        self.host = f"127.1.{_NET}.{next(_count)}"
        self.stats_file = tmp / f"ursim-{self.host}.json"
        cmd = [sys.executable, "-m", "posedyn_cli", "ursim", "--host", self.host,
               "--pipeline", str(PIPELINE), "--stats", str(self.stats_file),
               *map(str, args)]  # fmt: skip
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert self.proc.stdout is not None
        end, line = time.monotonic() + 120, ""
        while time.monotonic() < end and self.proc.poll() is None:
            if select.select([self.proc.stdout], [], [], 0.5)[0]:
                line = self.proc.stdout.readline()
                break
        if not line.startswith("ursim ready"):
            self.proc.kill()
            pytest.fail(f"ursim did not start: {line!r}\n{self.proc.communicate()[1]}")
        self.stderr = ""

    def stop(self) -> dict[str, Any]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.stderr = self.proc.communicate()[1]
        return json.loads(self.stats_file.read_text()) if self.stats_file.exists() else {}


def _nominal_start() -> tuple[str, ...]:
    return ("--start", "nominal", "--demo", DEMO)


def _run(tmp: Path, emulators: list[Emulator], *args: object, **kw: Any):
    """The stage on the offline planner (no fit needed), the emulator started at connect."""

    def link(host: str, period: float):
        em = Emulator(tmp, *_nominal_start(), *args)
        emulators.append(em)
        return connect(em.host, period)

    return reproduce_on_robot(
        PIPELINE,
        DEMO,
        None,
        "offline",
        "nominal",
        tmp / "run",
        RobotOptions(host="ursim", max_overrun=kw.pop("max_overrun", 10.0), **kw),
        confirm=lambda plan: True,
        link_factory=link,
    )


def _ended_with(tmp: Path, emulators: list[Emulator], reason: str, *args: object) -> None:
    try:
        try:
            res = _run(tmp, emulators, *args)
        except DataError as exc:  # the fault came during the moves to the start
            assert reason in str(exc)
            return
        assert res.aborted is not None and reason in res.aborted, res.aborted
        run = read_run_dir(res.run_dir)
        assert run.metrics["aborted"] and reason in run.metrics["abort_reason"]
        assert any(reason in r for r in run.events["reason"])
    finally:
        for em in emulators:
            em.stop()


def test_dry_run_sends_no_motion_command(tmp_path):
    em = Emulator(tmp_path, *_nominal_start())
    try:
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "posedyn_cli",
                "reproduce",
                "--pipeline",
                PIPELINE,
                "--demo",
                DEMO,
                "--planner",
                "offline",
                "--scenario",
                "nominal",
                "-o",
                tmp_path / "run",
                "--robot",
                em.host,
                "--dry-run",
            ],  # fmt: skip
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        stats = em.stop()
    assert out.returncode == 0, out.stderr
    assert "0 motion commands sent" in out.stderr and "would command" in out.stderr
    assert stats["motion_commands"] == 0
    assert not (tmp_path / "run").exists()


def test_protective_stop_ends_the_run_with_its_reason(tmp_path):
    _ended_with(tmp_path, [], "protective stop", "--pstop-at", 6)


def test_dropped_connection_ends_the_run_with_its_reason(tmp_path):
    _ended_with(tmp_path, [], "lost connection", "--drop-at", 6)


def test_late_robot_state_ends_the_run_with_its_reason(tmp_path):
    # RTDE output half a second late: no new state within the stale time
    _ended_with(tmp_path, [], "no new robot state", "--delay-at", 6, "--delay", 0.5)


def test_a_missed_deadline_ends_the_run_with_its_reason(tmp_path, monkeypatch):
    from posedyn_cli.stages import robot_run

    real = robot_run.load_run_planner

    def slow_planner(*args: Any, **kw: Any):
        planner, name = real(*args, **kw)
        step = planner.step
        calls = iter(range(10**9))

        def late_step(p: np.ndarray, q: np.ndarray, dt: float):
            if next(calls) == 150:
                time.sleep(0.3)  # 15 periods of 20 ms
            return step(p, q, dt)

        planner.step = late_step  # type: ignore[method-assign]
        return planner, name

    monkeypatch.setattr(robot_run, "load_run_planner", slow_planner)
    emulators: list[Emulator] = []
    try:
        res = _run(tmp_path, emulators)
    finally:
        stats = [em.stop() for em in emulators]
    assert res.aborted is not None and "missed deadline" in res.aborted
    run = read_run_dir(res.run_dir)
    assert "missed deadline" in run.metrics["abort_reason"]
    assert sorted(p.name for p in res.run_dir.iterdir() if p.name in RUN_DIR_FILES) == sorted(
        RUN_DIR_FILES
    )
    assert stats[0]["motion_commands"] > 100  # it ran the task until the late period


def _cli(*args: object, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "posedyn_cli", *map(str, args)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def robot_demo2(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Demo 2 recorded on the emulated arm (its demo-2 hand pushes along the reference),
    the contact force from the emulator's S_out stream (the paper's two-sensor tool)."""
    tmp = tmp_path_factory.mktemp("chain")
    em = Emulator(tmp, "--hand", "demo2", "--reference", REFERENCE, "--start", "demo2")
    try:
        out = _cli(
            "demo-record", "--pipeline", PIPELINE, "--stage", 2, "--reference", REFERENCE,
            "-o", tmp / "demo2.parquet", "--robot", em.host, "--yes", "--control-period", 0.004,
            "--max-overrun", 10, "--outer-sensor", f"{em.host}:63351",
        )  # fmt: skip
    finally:
        em.stop()
    assert out.returncode == 0, out.stderr
    return tmp / "demo2.parquet"


def test_chain_demo_record_on_the_robot_is_a_demo(robot_demo2):
    from posedyn_cli.io.trajectory import read_trajectory

    d = read_trajectory(robot_demo2, kinds=("demo",))
    assert d.meta["source"] == "robot" and d.fields["fz"]["frame"] == "E"
    assert np.median(np.diff(d.t)) == pytest.approx(0.004, rel=0.05)
    # the hand pushed the tool onto the mold: the demo holds a pressing force
    assert np.median(d.data["fz"]) > 3.0


def test_chain_fit_and_reproduce_on_the_robot(robot_demo2, tmp_path):
    model = tmp_path / "model.npz"
    fit = _cli("fit", robot_demo2, "-o", model, "--maps", 60)
    assert fit.returncode == 0, fit.stderr
    em = Emulator(tmp_path, "--start", "nominal", "--demo", robot_demo2)
    try:
        out = _cli(
            "reproduce", "--pipeline", PIPELINE, "--demo", robot_demo2, "--model", model,
            "--planner", "ds", "--scenario", "nominal", "-o", tmp_path / "run",
            "--robot", em.host, "--yes", "--max-overrun", 10, "--outer-sensor", f"{em.host}:63351",
        )  # fmt: skip
    finally:
        stats = em.stop()
    assert out.returncode == 0, out.stderr
    run = read_run_dir(tmp_path / "run")
    assert set(RUN_DIR_FILES) <= {p.name for p in (tmp_path / "run").iterdir()}
    assert run.metrics["outcome"] == "completed", run.metrics.get("outcome_reason")
    assert stats["motion_commands"] == run.metrics["extra"]["robot"]["motion_commands"]


def test_reproduce_with_the_emulators_interaction_hand(tmp_path):
    # the emulator's hand grabs and pulls twice (the interaction scenario's script); the
    # robot path has no simulated hand of its own and meets it as a real operator
    em = Emulator(tmp_path, "--hand", "interaction", "--demo", DEMO, "--start", "nominal")
    try:
        out = _cli(
            "reproduce", "--pipeline", PIPELINE, "--demo", DEMO, "--planner", "offline",
            "--scenario", "nominal", "-o", tmp_path / "run", "--robot", em.host, "--yes",
            "--max-overrun", 10, "--allow-aborted", "--outer-sensor", f"{em.host}:63351",
        )  # fmt: skip
    finally:
        em.stop()
    assert out.returncode == 0, out.stderr
    run = read_run_dir(tmp_path / "run")
    entered = run.events[(run.events["kind"] == "transition") & (run.events["to_subtask"] == 3)]
    assert len(entered) >= 1, run.events.to_string()


def test_ctrl_c_stops_the_arm_before_the_command_exits(tmp_path):
    em = Emulator(tmp_path, *_nominal_start())
    proc = subprocess.Popen(
        [sys.executable, "-m", "posedyn_cli", "reproduce", "--pipeline", str(PIPELINE),
         "--demo", str(DEMO), "--planner", "offline", "--scenario", "nominal",
         "-o", str(tmp_path / "run"), "--robot", em.host, "--yes", "--max-overrun", "10"],
        cwd=REPO, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        end, seen = time.monotonic() + 120, ""
        while time.monotonic() < end and "limits:" not in seen:
            seen += proc.stderr.readline()
        time.sleep(4.0)  # the approach and the touch-down done, the task running
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
        stats = em.stop()
    assert proc.returncode == 130, seen + rest
    assert "posedyn: interrupted" in rest
    assert stats["commands"].get("SERVO_STOP", 0) == 1  # the arm was stopped
    assert stats["motion_commands"] > 50
    assert not (tmp_path / "run").exists()
