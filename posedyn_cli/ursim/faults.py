"""Faults injected on a schedule, for tests of a client's safety paths.

Times are controller time, s since the emulator started. Each fault fires once and is
logged (``ursim: fault ...``) and recorded in :attr:`FaultPlan.fired`.

* ``drop_at``: every connection is closed and the listeners too (a pulled cable: the
  client cannot reconnect).
* ``protective_stop_at``: a protective stop (the program stops, the arm holds). A
  contact force over ``[cell].max_contact_force``, a joint limit or an unreachable pose
  raise one too, whenever they happen.
* ``estop_at``: an emergency stop (``ROBOT_EMERGENCY_STOP``: the program stops, the arm
  holds, the robot is powered off); the dashboard's ``restart safety`` stands for
  releasing the button (then power on and brake release).
* ``delay_at`` / ``delay``: from that time on every RTDE data package leaves ``delay`` s
  late (the client's deadlines pass without new state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class FaultPlan:
    """The scheduled faults (None: not scheduled)."""

    drop_at: float | None = None
    protective_stop_at: float | None = None
    estop_at: float | None = None
    delay_at: float | None = None
    delay: float = 0.0
    fired: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("drop_at", "protective_stop_at", "estop_at", "delay_at"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite time >= 0 s")
        if not (math.isfinite(self.delay) and 0 <= self.delay <= 60):
            raise ValueError("delay must be in [0, 60] s")
        if self.delay_at is not None and self.delay <= 0:
            raise ValueError("delay_at needs a delay > 0 s")

    def due(self, name: str, now: float) -> bool:
        """Whether the fault ``name`` fires now (once)."""
        at = getattr(self, name)
        if at is None or name in self.fired or now < at:
            return False
        self.fired[name] = now
        return True

    def output_delay(self, now: float) -> float:
        """The delay of RTDE output now, s."""
        if self.delay_at is None or now < self.delay_at:
            return 0.0
        self.fired.setdefault("delay_at", now)
        return self.delay
