"""The operator's hand during a reproduction: grab the handle, pull, hold, release.

Implements the cell's :class:`~posedyn_cli.sim.cell.HandModel`: the force is applied on
the handle body (``xfrc_applied``), between the two sensors, so S_in sees it and S_out
does not, as on the real platform. The hand is a spring–damper (the ``[operator]`` grip
stiffness and damping, saturated at its ``max_force``) towards a target that starts at the
grip point when the hand grabs, moves smoothly over ``pull`` (given in the tool axes at the
grab: −z lifts the tool off the mold), stays there for ``hold_time`` and then fades out
over ``release_time``. The hand also holds the handle's orientation at the grab.

Nothing here knows the controller: the hand pulls the same way whatever the planner does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from posedyn_cli.control.sensing import rotation_matrix
from posedyn_cli.io.run_dir import Event as RunEvent
from posedyn_cli.sim.config import OperatorConfig
from posedyn_cli.stages.reproduce_config import InteractionSpec


@dataclass
class Grab:
    """One scheduled interaction (times in s of simulation time)."""

    t_grab: float
    pull: np.ndarray
    pull_time: float
    hold_time: float
    release_time: float
    anchor: np.ndarray | None = None
    anchor_quat: np.ndarray | None = None
    direction: np.ndarray | None = None

    @property
    def t_hold(self) -> float:
        """End of the pull, s."""
        return self.t_grab + self.pull_time

    @property
    def t_release(self) -> float:
        """Start of the release, s."""
        return self.t_hold + self.hold_time

    @property
    def t_end(self) -> float:
        """The hand is off the handle from here, s."""
        return self.t_release + self.release_time


def _smoothstep(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative on [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) * (1 - s)


def _rotvec_between(q_target: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vector (world frame) of ``q_target ⊗ q*`` (rad)."""
    w0, x0, y0, z0 = (float(v) for v in q_target)
    bw, bx, by, bz = float(q[0]), -float(q[1]), -float(q[2]), -float(q[3])  # q*
    w = w0 * bw - x0 * bx - y0 * by - z0 * bz
    x = w0 * bx + x0 * bw + y0 * bz - z0 * by
    y = w0 * by - x0 * bz + y0 * bw + z0 * bx
    z = w0 * bz + x0 * by - y0 * bx + z0 * bw
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (angle / s)


@dataclass
class ScheduledHand:
    """A hand that performs a list of grabs (see the module docstring).

    Attributes
    ----------
    grabs : list of Grab
        In time order, not overlapping.
    stiffness, damping : float
        Grip spring (N/m) and damper (N·s/m) on the handle position.
    rot_stiffness, rot_damping : float
        Grip spring (N·m/rad) and damper (N·m·s/rad) on the handle orientation.
    max_force : float
        Saturation of the hand's force, N.
    """

    grabs: list[Grab]
    stiffness: float
    damping: float
    rot_stiffness: float
    rot_damping: float
    max_force: float
    _active: int = field(default=0, init=False)

    @classmethod
    def from_specs(cls, specs: Sequence[InteractionSpec], grab_times: Sequence[float],
                   operator: OperatorConfig) -> ScheduledHand:
        """Build from the scenario's interactions and their grab times (s)."""
        grabs = [Grab(float(t), np.asarray(s.pull, float), s.pull_time, s.hold_time,
                      s.release_time) for s, t in zip(specs, grab_times, strict=True)]
        for a, b in zip(grabs, grabs[1:], strict=False):
            if b.t_grab < a.t_end:
                b.t_grab = a.t_end  # one hand: the next grab waits for the last release
        return cls(grabs, operator.stiffness, operator.damping, operator.rot_stiffness,
                   operator.rot_damping, operator.max_force)

    def wrench(self, t: float, position: np.ndarray, quaternion: np.ndarray,
               linear_velocity: np.ndarray, angular_velocity: np.ndarray) -> np.ndarray:
        """Force and torque ``[f, τ]`` in {B} at the grip point (N, N·m)."""
        while self._active < len(self.grabs) and t >= self.grabs[self._active].t_end:
            self._active += 1
        if self._active >= len(self.grabs):
            return np.zeros(6)
        g = self.grabs[self._active]
        if t < g.t_grab:
            return np.zeros(6)
        if g.anchor is None:
            g.anchor = np.asarray(position, float).copy()
            g.anchor_quat = np.asarray(quaternion, float).copy()
            g.direction = rotation_matrix(g.anchor_quat) @ g.pull
        s, ds = _smoothstep((t - g.t_grab) / g.pull_time)
        target = g.anchor + s * g.direction
        target_v = (ds / g.pull_time) * g.direction
        force = (self.stiffness * (target - position)
                 - self.damping * (np.asarray(linear_velocity, float) - target_v))
        torque = (self.rot_stiffness * _rotvec_between(g.anchor_quat, quaternion)
                  - self.rot_damping * np.asarray(angular_velocity, float))
        norm = float(np.linalg.norm(force))
        if norm > self.max_force:
            force *= self.max_force / norm
        if t >= g.t_release:
            fade = max(0.0, 1.0 - (t - g.t_release) / g.release_time)
            force, torque = force * fade, torque * fade
        return np.concatenate([force, torque])

    def events(self, duration_limit: float) -> list[RunEvent]:
        """The hand's actions as ``events.parquet`` rows (kind ``operator``) up to a time."""
        out = []
        for i, g in enumerate(self.grabs, start=1):
            for t, what in ((g.t_grab, "grabs the handle"), (g.t_hold, "holds still"),
                            (g.t_release, "lets go"), (g.t_end, "hand off")):
                if t <= duration_limit:
                    detail = f"pull {np.round(g.pull, 4).tolist()} m in tool axes"
                    out.append(RunEvent(t, "operator", -1, -1, f"interaction {i}: {what}",
                                        detail))
        return out
