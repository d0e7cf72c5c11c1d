"""The limits a command and a reading are checked against before anything is sent.

Every period, before ``servoL`` is called (:meth:`UrRobot.command
<posedyn_cli.robot.ur_robot.UrRobot.command>`), and on every reading:

* **workspace**: the commanded tip position lies in the box ``[lo, hi]`` of {B} (by default
  the demo's positions and the run's start poses, grown by ``--workspace-margin``);
* **speed of a command**: ``servoL`` drives the arm towards its target with a time
  constant of about its look-ahead time ``t_la``, so a target ``d`` away from the measured
  tip asks for a speed of about ``d / t_la``. A command is refused when it lies farther from
  the measured pose than ``max_linear_speed × (t_la + period)`` (m) or
  ``max_angular_speed × (t_la + period)`` (rad): no single command can ask for more than
  the pipeline's speed caps (``[reproduce] max_linear_speed``, ``max_angular_speed``);
* **measured speed**: the arm's own TCP speed (``actual_TCP_speed``) above
  ``speed_margin ×`` the caps ends the run (something other than posedyn moves it);
* **force**: a force on either sensor above ``max_force`` (``[supervisor]
  max_contact_force``, the UR5e sensor's 50 N) ends the run, in every phase (the supervisor
  checks the contact force only while the task runs).

A breach is a named reason (a string); :class:`~posedyn_cli.robot.ur_robot.UrRobot` turns it
into a stop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from posedyn_cli.geometry.quaternion import angular_distance

__all__ = ["SafetyLimits", "workspace_box"]


@dataclass(frozen=True)
class SafetyLimits:
    """What a command and a reading must stay within (see the module docstring).

    Attributes
    ----------
    max_linear_speed, max_angular_speed : float
        m/s and rad/s.
    max_force : float
        N, on S_in or S_out.
    lo, hi : tuple of float
        The workspace box of the tip in {B}, m.
    lead_time : float
        ``t_la + period``, s: how far ahead of the arm a command may lie, in time.
    speed_margin : float
        Factor over the caps of the measured TCP speed that ends the run.
    """

    max_linear_speed: float
    max_angular_speed: float
    max_force: float
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    lead_time: float
    speed_margin: float = 1.5

    def __post_init__(self) -> None:
        for name in ("max_linear_speed", "max_angular_speed", "max_force", "lead_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not all(a < b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ValueError(f"the workspace box is empty: lo {self.lo}, hi {self.hi}")

    def check_command(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        measured_position: np.ndarray,
        measured_quaternion: np.ndarray,
    ) -> str | None:
        """The reason a command may not be sent, or None."""
        p = np.asarray(position, dtype=np.float64)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(quaternion))):
            return "non-finite command"
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        if np.any(p < lo) or np.any(p > hi):
            k = int(np.argmax((p < lo) | (p > hi)))
            return (
                f"command outside the workspace: {'xyz'[k]} = {p[k]:.4f} m, box "
                f"{lo[k]:.4f}..{hi[k]:.4f} m"
            )
        lead = float(np.linalg.norm(p - np.asarray(measured_position, dtype=np.float64)))
        lead_max = self.max_linear_speed * self.lead_time
        if lead > lead_max:
            return (
                f"command {1000 * lead:.1f} mm ahead of the arm, above {1000 * lead_max:.1f} mm "
                f"(max_linear_speed {self.max_linear_speed:g} m/s x {self.lead_time:g} s)"
            )
        turn = float(angular_distance(np.asarray(quaternion), np.asarray(measured_quaternion)))
        turn_max = self.max_angular_speed * self.lead_time
        if turn > turn_max:
            return (
                f"command {math.degrees(turn):.2f} deg turned from the arm, above "
                f"{math.degrees(turn_max):.2f} deg (max_angular_speed "
                f"{self.max_angular_speed:g} rad/s x {self.lead_time:g} s)"
            )
        return None

    def check_reading(
        self, tcp_speed: Sequence[float], inner_force: np.ndarray, outer_force: np.ndarray
    ) -> str | None:
        """The reason a reading ends the run, or None."""
        v = np.asarray(tcp_speed, dtype=np.float64)
        lin, ang = float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))
        if lin > self.speed_margin * self.max_linear_speed:
            return (
                f"measured TCP speed {lin:.3f} m/s above {self.speed_margin:g} x "
                f"max_linear_speed {self.max_linear_speed:g} m/s"
            )
        if ang > self.speed_margin * self.max_angular_speed:
            return (
                f"measured TCP angular speed {ang:.3f} rad/s above {self.speed_margin:g} x "
                f"max_angular_speed {self.max_angular_speed:g} rad/s"
            )
        for name, f in (("S_in", inner_force), ("S_out", outer_force)):
            mag = float(np.linalg.norm(np.asarray(f, dtype=np.float64)[:3]))
            if not math.isfinite(mag):
                return f"non-finite {name} reading"
            if mag > self.max_force:
                return f"{name} force {mag:.1f} N above max_force {self.max_force:g} N"
        return None


def workspace_box(
    points: np.ndarray, margin: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The bounding box of ``points`` (N, 3) grown by ``margin`` m on every side."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    return (
        (float(lo[0]), float(lo[1]), float(lo[2])),
        (float(hi[0]), float(hi[1]), float(hi[2])),
    )
