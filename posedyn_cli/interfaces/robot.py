"""The one small interface between the controllers and a robot (simulated or real).

Frames (paper Fig. 2): {B} base = world, {J} flange, {E} tool tip, {F} the outer sensor
S_out; the inner sensor S_in sits at the flange. The tool stack is rigid and shifted along
the flange z axis, so {J}, S_in, {F} and {E} share one orientation.

Wrench sign convention
----------------------
A sensor reading is the *external* wrench acting on everything below that sensor (the
operator's hand, the mold), expressed in the sensor's own frame about its origin, with the
weight of the parts below it already compensated. So a hand pulling the tool along +x_B
gives a reading whose force points along +x_B, and a tool pressed onto the mold along its
+z axis reads a force along −z_E. The *contact force* ``F_e`` of the paper (the action of
the tool on the mold) is the negative of the outer reading moved to {E}: pressing gives
``F_e,z > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class ToolGeometry:
    """Fixed offsets of the tool stack along the flange z axis, m (all in {J}).

    Attributes
    ----------
    inner_sensor : float
        Origin of S_in above the flange.
    handle : float
        Centre of the handle C0, where the operator grips.
    outer_sensor : float
        Origin of S_out ({F}).
    tip : float
        Tool tip {E}.
    """

    inner_sensor: float
    handle: float
    outer_sensor: float
    tip: float

    def offset(self, name: str) -> np.ndarray:
        """Offset vector in {J} of one of the named points."""
        return np.array([0.0, 0.0, float(getattr(self, name))])


@dataclass(frozen=True)
class RobotState:
    """One reading of the robot.

    Attributes
    ----------
    t : float
        Robot time, s.
    position : ndarray, shape (3,)
        Tool-tip {E} position in {B}, m.
    quaternion : ndarray, shape (4,)
        Tool orientation in {B}, unit ``(w, x, y, z)``.
    wrench_inner : ndarray, shape (6,)
        S_in reading ``[f, τ]`` in S_in's frame about its origin, gravity-compensated
        (operator + contact), N and N·m.
    wrench_outer : ndarray, shape (6,)
        S_out reading in {F} about its origin, gravity-compensated (contact only).
    """

    t: float
    position: np.ndarray
    quaternion: np.ndarray
    wrench_inner: np.ndarray
    wrench_outer: np.ndarray


class Robot(Protocol):
    """What a controller needs of a robot: read its state, command a tool-tip pose."""

    tool: ToolGeometry
    control_period: float

    def read(self) -> RobotState:
        """Return the latest state."""
        ...

    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Command the tool-tip pose in {B} for the next control period and wait it out.

        A simulated robot advances its physics by one control period; a real one blocks
        until the next cycle of its command interface.
        """
        ...


@runtime_checkable
class SimulatedRobot(Protocol):
    """A robot the task can set up itself (the MuJoCo cell): put it at a pose and time,
    set its sensor noise and friction, give it the operator's hand."""

    tool: ToolGeometry
    control_period: float

    def read(self) -> RobotState:
        """The current state."""
        ...

    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Command a tool-tip pose and advance one control period."""
        ...

    def reset(self, position: np.ndarray, quaternion: np.ndarray, time: float = 0.0) -> None:
        """Put the arm at a tool-tip pose at rest, the clock at ``time`` s."""
        ...

    def set_noise(self, force: float, torque: float, seed: int | None = None) -> None:
        """Sensor noise (N, N·m RMS), seeded."""
        ...

    def set_friction(self, mu: float) -> None:
        """The tip/mold friction coefficient."""
        ...

    def set_hand(self, hand: Any) -> None:
        """The operator's hand (None: no hand)."""
        ...

    @property
    def hand_wrench(self) -> np.ndarray:
        """The wrench the hand applied in the last period ({B}, at the handle)."""
        ...
