"""posedyn ursim driven by the unmodified ur_rtde client (skipped without ur_rtde).

Each test starts ``posedyn ursim`` in a subprocess on its own loopback address (the
emulator's real-time loop must not share a GIL with the client) and talks to it with
``rtde_control``, ``rtde_receive`` and ``dashboard_client`` as a user would.
Tolerances: a servoL step target is reached within 2 mm; a speedL at 20 mm/s held for T s
of controller time moves 20·T ± 4 mm (the acceleration ramp, the client's timing); a
zeroed sensor reads a mean force below 4.5 N (the one noisy reading it subtracted:
1.17 N per axis, one sigma).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
dashboard_client = pytest.importorskip("dashboard_client")

from posedyn_cli.geometry.quaternion import quat_from_rotvec, rotation_matrix  # noqa: E402
from posedyn_cli.ursim.ft_stream import parse_wrench  # noqa: E402
from posedyn_cli.ursim.process import UrSimProcess  # noqa: E402

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "realistic.toml"
TIP = 0.22  # [cell].tip of the shipped pipelines
_NET = 20 + os.getpid() % 200  # one /24 per test process: runs side by side
_count = iter(range(1, 250))


def address() -> str:
    """A fresh loopback address for one emulator."""
    return f"127.0.{_NET}.{next(_count)}"


def start(*args: object) -> UrSimProcess:
    """``posedyn ursim`` on a fresh address with these options, ready."""
    return UrSimProcess(PIPELINE, address(), *args)


@pytest.fixture
def emulator(request: pytest.FixtureRequest) -> Iterator[UrSimProcess]:
    """An emulator with the options the test parametrizes it with (indirectly)."""
    em = start(*getattr(request, "param", ()))
    try:
        yield em
    finally:
        em.stop()


def pose(r: object) -> np.ndarray:
    return np.array(r.getActualTCPPose())  # type: ignore[attr-defined]


def wait_until(check, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check():
            return True
        time.sleep(0.02)
    return False


def mean_force(r: object, n: int = 50) -> np.ndarray:
    """The mean of ``n`` readings of actual_TCP_force, 4 ms apart."""
    samples = []
    for _ in range(n):
        samples.append(r.getActualTCPForce())  # type: ignore[attr-defined]
        time.sleep(0.004)
    return np.mean(samples, axis=0)


def servo_to(c: object, target: np.ndarray, seconds: float) -> None:
    """Stream one servoL target at 125 Hz for ``seconds``."""
    dt = 0.008
    for _ in range(int(seconds / dt)):
        t0 = c.initPeriod()  # type: ignore[attr-defined]
        c.servoL(list(target), 0.1, 0.1, dt, 0.1, 300)  # type: ignore[attr-defined]
        c.waitPeriod(t0)  # type: ignore[attr-defined]
    c.servoStop()  # type: ignore[attr-defined]


def test_receive_reads_the_served_pose_force_and_the_s_out_stream(emulator: UrSimProcess) -> None:
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        p = pose(r)
        # the default start: the stroke's first point, tool down; TCP = the flange
        z_tool = rotation_matrix(quat_from_rotvec(p[3:]))[:, 2]
        assert np.allclose(z_tool, [0, 0, -1], atol=1e-3)
        assert np.allclose(p[:2], [0.44, -0.20], atol=2e-3)
        f = np.array(r.getActualTCPForce())
        assert np.all(np.isfinite(f)) and np.linalg.norm(f[:3]) < 15.0
        assert r.getRobotMode() == 7 and r.getSafetyMode() == 1
        t1 = r.getTimestamp()
        time.sleep(0.5)
        assert r.getTimestamp() > t1
    finally:
        r.disconnect()
    with socket.create_connection((emulator.host, 63351), timeout=10) as s:
        stream = s.makefile("r")
        w = [parse_wrench(stream.readline()) for _ in range(5)]
    assert all(np.all(np.isfinite(x)) for x in w)


def test_control_servo_speed_stop_zero_and_the_counters(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        assert c.isConnected() and c.isProgramRunning()
        flange = pose(r)
        assert c.setTcp([0, 0, TIP, 0, 0, 0])
        assert wait_until(lambda: abs(pose(r)[2] - (flange[2] - TIP)) < 1e-3, 2.0)
        p0 = pose(r)
        target = p0.copy()
        target[:3] += [0.02, 0.0, 0.03]
        servo_to(c, target, 2.5)
        assert np.linalg.norm(pose(r)[:3] - target[:3]) < 2e-3
        p1, t1 = pose(r), r.getTimestamp()
        for _ in range(10):  # speedL held for 1 s, re-sent every 0.1 s
            assert c.speedL([0, 0.02, 0, 0, 0, 0], 0.5)
            time.sleep(0.1)
        held = r.getTimestamp() - t1  # the controller's time (behind the wall's under load)
        assert c.speedStop(2.0)
        c.stopL(2.0)  # returns nothing
        time.sleep(0.3)
        moved = pose(r)[:3] - p1[:3]
        assert abs(moved[1] - 0.02 * held) < 4e-3 and abs(moved[0]) < 1e-3, (moved, held)
        assert c.zeroFtSensor()
        time.sleep(0.1)
        f = mean_force(r)
        # zeroFtSensor subtracts one (noisy) reading: what is left is that reading's
        # noise, 1.17 N per axis (one sigma) for the realistic S_in
        assert np.linalg.norm(f[:3]) < 4.5, f
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()
    s = emulator.stats()
    assert s["commands"]["SERVOL"] > 100 and s["commands"]["SPEEDL"] == 10
    assert s["motion_commands"] == s["commands"]["SERVOL"] + s["commands"]["SPEEDL"]
    assert s["unsupported_commands"] == []


@pytest.mark.parametrize("emulator", [["--hand", "demo1"]], indirect=True)
def test_teach_mode_lets_the_demonstrators_hand_move_the_arm(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        p0 = pose(r)
        time.sleep(2.0)  # the hand lands and starts its stroke: the servoed arm holds
        assert np.linalg.norm(pose(r)[:2] - p0[:2]) < 1e-3
        assert c.teachMode()
        time.sleep(3.0)
        p1 = pose(r)
        assert np.linalg.norm(p1[:2] - p0[:2]) > 0.01, p1 - p0
        assert c.endTeachMode()
        time.sleep(0.2)
        p2 = pose(r)
        time.sleep(0.5)
        assert np.linalg.norm(pose(r)[:3] - p2[:3]) < 1e-3
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()
    assert emulator.stats()["commands"]["TEACH_MODE"] == 1


def test_the_watchdog_stops_the_arm(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        assert c.setWatchdog(10.0)
        p0 = pose(r)
        assert c.speedL([0, 0, 0.03, 0, 0, 0], 1.0)  # up, then silence
        assert wait_until(lambda: not c.isProgramRunning(), 3.0)
        time.sleep(0.5)
        p1 = pose(r)
        time.sleep(0.5)
        assert np.linalg.norm(pose(r)[:3] - p1[:3]) < 2e-4  # at rest
        assert p1[2] - p0[2] < 0.015  # stopped long before 1 s at 30 mm/s
    finally:
        c.disconnect()
        r.disconnect()


@pytest.mark.parametrize("emulator", [["--powered-off"]], indirect=True)
def test_the_dashboard_powers_on_and_releases_the_brakes(emulator: UrSimProcess) -> None:
    d = dashboard_client.DashboardClient(emulator.host)
    d.connect()
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        assert "POWER_OFF" in d.robotmode() and r.getRobotMode() == 3
        assert d.isInRemoteControl()
        d.powerOn()
        assert "IDLE" in d.robotmode()
        d.brakeRelease()
        assert "RUNNING" in d.robotmode()
        assert wait_until(lambda: r.getRobotMode() == 7, 2.0)
        c = rtde_control.RTDEControlInterface(emulator.host)
        assert c.isProgramRunning() and d.running()
        c.stopScript()
        c.disconnect()
    finally:
        r.disconnect()
        d.disconnect()


@pytest.mark.parametrize("emulator", [["--pstop-at", 3]], indirect=True)
def test_a_protective_stop_is_seen_and_blocks_motion(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    d = dashboard_client.DashboardClient(emulator.host)
    d.connect()
    try:
        assert wait_until(r.isProtectiveStopped, 15.0)
        assert r.getSafetyMode() == 3
        assert not c.isProgramRunning()
        p0 = pose(r)
        target = list(p0)
        target[2] += 0.02
        assert not c.moveL(target, 0.05, 0.5)
        time.sleep(0.5)
        assert np.linalg.norm(pose(r)[:3] - p0[:3]) < 2e-4
        with pytest.raises(RuntimeError, match="until 5s after"):
            d.unlockProtectiveStop()  # refused this soon after the stop, as by a UR
        assert r.getSafetyMode() == 3
    finally:
        c.disconnect()
        r.disconnect()
        d.disconnect()
    assert emulator.stats()["protective_stops"][0].endswith("injected fault (--pstop-at)")


@pytest.mark.parametrize("emulator", [["--drop-at", 3]], indirect=True)
def test_a_dropped_connection_is_seen_by_the_client(emulator: UrSimProcess) -> None:
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        assert r.isConnected()
        assert wait_until(lambda: not r.isConnected(), 20.0)
    finally:
        r.disconnect()
    with pytest.raises(OSError):
        socket.create_connection((emulator.host, 30004), timeout=2).close()


def test_two_emulators_on_two_addresses_at_once() -> None:
    a, b = start("--seed", 1), start("--seed", 2)
    try:
        ra = rtde_receive.RTDEReceiveInterface(a.host)
        rb = rtde_receive.RTDEReceiveInterface(b.host)
        za, zb = pose(ra)[2], pose(rb)[2]
        ra.disconnect()
        rb.disconnect()
        # each its own cell: another calibration draw, another real surface under the tip
        assert abs(za - zb) > 1e-6
        assert a.stats()["connections"] == {"rtde": 1, "dashboard": 1}
        assert b.stats()["connections"] == {"rtde": 1, "dashboard": 1}
    finally:
        a.stop()
        b.stop()


def test_pressing_past_the_cells_force_limit_is_a_protective_stop(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        assert c.setTcp([0, 0, TIP, 0, 0, 0])
        assert c.zeroFtSensor()
        assert c.speedL([0, 0, -0.01, 0, 0, 0], 0.5)  # down into the mold, 1 mm below
        fz: list[float] = []
        assert wait_until(
            lambda: fz.append(r.getActualTCPForce()[2]) or r.isProtectiveStopped(), 10.0
        )
        # the convention: pressed onto the mold, the TCP force points up along +z_B
        assert max(fz) > 20.0, max(fz)
        assert not c.isProgramRunning()
        p = pose(r)
        time.sleep(0.3)
        # held: it presses no further (it springs back a little from the squeezed pad, by
        # what the joint servos had deflected under the 150 N: 1-2 mm)
        q = pose(r)
        assert q[2] > p[2] - 1e-4 and np.linalg.norm(q[:3] - p[:3]) < 3e-3, q - p
    finally:
        c.disconnect()
        r.disconnect()
    (stop,) = emulator.stats()["protective_stops"]
    assert "contact force" in stop or "bottomed out" in stop, stop


def test_a_second_client_takes_over_the_running_script(emulator: UrSimProcess) -> None:
    c = rtde_control.RTDEControlInterface(emulator.host)
    assert c.isProgramRunning()
    c.disconnect()  # the script keeps running, as on a UR
    c2 = rtde_control.RTDEControlInterface(emulator.host)
    try:
        assert c2.isProgramRunning()
        assert c2.reuploadScript()
        assert wait_until(c2.isProgramRunning, 2.0)
    finally:
        c2.stopScript()
        c2.disconnect()
    assert emulator.stats()["scripts"]["rtde_control"] >= 3


@pytest.mark.parametrize("emulator", [["--delay-at", 2, "--delay", 1.0]], indirect=True)
def test_delayed_output_leaves_the_client_without_new_state(emulator: UrSimProcess) -> None:
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    try:
        last, since, longest = r.getTimestamp(), time.monotonic(), 0.0
        end = time.monotonic() + 12.0
        while time.monotonic() < end and longest < 0.8:
            time.sleep(0.005)
            ts = r.getTimestamp()
            if ts != last:
                last, since = ts, time.monotonic()
            longest = max(longest, time.monotonic() - since)
        assert longest >= 0.8  # the 1 s hold-back: a 2 ms client misses ~400 periods
        assert wait_until(lambda: r.getTimestamp() > last, 3.0)  # and then data resumes
    finally:
        r.disconnect()
    assert "delay_at" in emulator.stats()["faults_fired"]


@pytest.mark.parametrize("emulator", [["--pstop-at", 1]], indirect=True)
def test_after_a_protective_stop_unlock_and_reupload_resume_control(emulator: UrSimProcess) -> None:
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    d = dashboard_client.DashboardClient(emulator.host)
    d.connect()
    try:
        assert wait_until(r.isProtectiveStopped, 10.0)
        t_stop = r.getTimestamp()
        assert wait_until(lambda: r.getTimestamp() - t_stop > 5.2, 15.0)  # controller time
        d.unlockProtectiveStop()
        assert wait_until(lambda: r.getSafetyMode() == 1, 2.0)
        c = rtde_control.RTDEControlInterface(emulator.host)
        try:
            assert c.isProgramRunning()
            p0 = pose(r)
            target = list(p0)
            target[2] += 0.01
            assert c.moveL(target, 0.05, 0.5)
            assert abs(pose(r)[2] - target[2]) < 1e-3
        finally:
            c.stopScript()
            c.disconnect()
    finally:
        r.disconnect()
        d.disconnect()


@pytest.mark.parametrize("emulator", [["--estop-at", 2]], indirect=True)
def test_an_emergency_stop_is_seen_and_restart_safety_recovers(emulator: UrSimProcess) -> None:
    r = rtde_receive.RTDEReceiveInterface(emulator.host)
    d = dashboard_client.DashboardClient(emulator.host)
    d.connect()
    try:
        assert wait_until(r.isEmergencyStopped, 10.0)
        assert r.getSafetyMode() == 7 and r.getRobotMode() == 3
        assert "ROBOT_EMERGENCY_STOP" in d.safetystatus()
        d.restartSafety()  # stands for releasing the button
        d.powerOn()
        d.brakeRelease()
        assert wait_until(lambda: r.getSafetyMode() == 1 and r.getRobotMode() == 7, 2.0)
        c = rtde_control.RTDEControlInterface(emulator.host)
        assert c.isProgramRunning()
        c.stopScript()
        c.disconnect()
    finally:
        r.disconnect()
        d.disconnect()
