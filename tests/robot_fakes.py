"""A kinematic stand-in for ur_rtde's control and receive interfaces, for the robot tests.

The TCP takes each streamed pose exactly at the end of the period (``waitPeriod``); a
surface ``z = surface(x, y)`` in {B} pushes the tool back along +z_B with a spring, which the
fake reports as ``actual_TCP_force`` (the external wrench on the tool, {B} axes, about the
TCP). ``on_motion(n)`` is called with the count of every motion command, so a test can
stop the robot, drop the link or interrupt the run at a chosen period.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from posedyn_cli.geometry.quaternion import quat_from_rotvec, rotvec_from_quat
from posedyn_cli.robot.client import UrLink

MOTION = ("servoL", "speedL", "moveL", "servoJ", "speedJ", "moveJ")


class FakeArm:
    def __init__(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        period: float = 0.02,
        surface: Callable[[float, float], float] | None = None,
        stiffness: float = 2500.0,
    ) -> None:
        self.p = np.asarray(position, float).copy()
        self.q = np.asarray(quaternion, float) / np.linalg.norm(quaternion)
        self.p_prev = self.p.copy()
        self.period = period
        self.surface = surface
        self.stiffness = stiffness
        self.t = 100.0
        self.calls: Counter[str] = Counter()
        self.connected = True
        self.protective = False
        self.estop = False
        self.program_running = True
        self.bias = np.zeros(6)
        self.target: tuple[np.ndarray, np.ndarray] | None = None
        self.on_motion: Callable[[int], None] | None = None
        self.tcp: list[float] | None = None
        self.watchdog: float | None = None
        self.freeze_time = False
        self.control = FakeControl(self)
        self.receive = FakeReceive(self)

    def link(self, host: str = "127.0.0.9") -> UrLink:
        return UrLink(host, self.control, self.receive)

    def motions(self) -> int:
        return sum(self.calls[m] for m in MOTION)

    def raw_force(self) -> np.ndarray:
        w = np.zeros(6)
        if self.surface is not None:
            depth = self.surface(float(self.p[0]), float(self.p[1])) - float(self.p[2])
            if depth > 0:
                w[2] = self.stiffness * depth
        return w

    def step(self) -> None:
        if not self.freeze_time:
            self.t += self.period
        self.p_prev = self.p.copy()
        if self.target is not None:
            self.p, self.q = self.target


class FakeControl:
    def __init__(self, arm: FakeArm) -> None:
        self.arm = arm

    def _count(self, name: str) -> None:
        self.arm.calls[name] += 1
        if not self.arm.connected:
            raise RuntimeError("RTDE control: connection lost")

    def isConnected(self) -> bool:
        self.arm.calls["isConnected"] += 1
        return self.arm.connected

    def isProgramRunning(self) -> bool:
        return self.arm.program_running

    def setTcp(self, tcp: list[float]) -> bool:
        self._count("setTcp")
        self.arm.tcp = list(tcp)
        return True

    def getTCPOffset(self) -> list[float]:  # noqa: N802
        return list(self.arm.tcp or [0.0] * 6)

    def setPayload(self, mass: float, cog: list[float]) -> bool:
        self._count("setPayload")
        return True

    def zeroFtSensor(self) -> bool:
        self._count("zeroFtSensor")
        self.arm.bias = self.arm.raw_force()
        return True

    def setWatchdog(self, frequency: float) -> bool:
        self._count("setWatchdog")
        self.arm.watchdog = frequency
        return True

    def kickWatchdog(self) -> bool:
        self._count("kickWatchdog")
        return True

    def initPeriod(self) -> float:
        self.arm.calls["initPeriod"] += 1
        return self.arm.t

    def waitPeriod(self, mark: float) -> None:
        self.arm.calls["waitPeriod"] += 1
        self.arm.step()

    def _motion(self, name: str) -> None:
        self._count(name)
        if self.arm.on_motion is not None:
            self.arm.on_motion(self.arm.motions())

    def servoL(self, pose, speed, acc, time, lookahead, gain) -> bool:  # noqa: N802
        self._motion("servoL")
        p = np.asarray(pose[:3], float)
        q = quat_from_rotvec(np.asarray(pose[3:], float))
        self.arm.target = (p, q / np.linalg.norm(q))
        return True

    def speedL(self, twist, acc, time) -> bool:  # noqa: N802
        self._motion("speedL")
        v = np.asarray(twist, float)
        p = self.arm.p + v[:3] * self.arm.period
        q = quat_from_rotvec(v[3:] * self.arm.period)
        from posedyn_cli.geometry.quaternion import quat_mul

        self.arm.target = (p, quat_mul(q, self.arm.q))
        return True

    def servoStop(self, a: float = 10.0) -> bool:  # noqa: N802
        self.arm.calls["servoStop"] += 1
        self.arm.target = None
        return True

    def speedStop(self, a: float = 10.0) -> bool:  # noqa: N802
        self.arm.calls["speedStop"] += 1
        self.arm.target = None
        return True

    def stopL(self, a: float = 10.0) -> None:  # noqa: N802
        self.arm.calls["stopL"] += 1

    def stopScript(self) -> None:  # noqa: N802
        self.arm.calls["stopScript"] += 1

    def disconnect(self) -> None:
        self.arm.calls["disconnect"] += 1


class FakeReceive:
    def __init__(self, arm: FakeArm) -> None:
        self.arm = arm

    def isConnected(self) -> bool:  # noqa: N802
        return self.arm.connected

    def isEmergencyStopped(self) -> bool:  # noqa: N802
        return self.arm.estop

    def isProtectiveStopped(self) -> bool:  # noqa: N802
        return self.arm.protective

    def getTimestamp(self) -> float:  # noqa: N802
        return self.arm.t

    def getActualTCPPose(self) -> list[float]:  # noqa: N802
        return [*self.arm.p.tolist(), *rotvec_from_quat(self.arm.q).tolist()]

    def getActualTCPForce(self) -> list[float]:  # noqa: N802
        return (self.arm.raw_force() - self.arm.bias).tolist()

    def getActualTCPSpeed(self) -> list[float]:  # noqa: N802
        v = (self.arm.p - self.arm.p_prev) / self.arm.period
        return [*v.tolist(), 0.0, 0.0, 0.0]

    def getActualQ(self) -> list[float]:  # noqa: N802
        return [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]

    def disconnect(self) -> None:
        self.arm.calls["receive.disconnect"] += 1
