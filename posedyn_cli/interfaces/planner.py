"""The step interface every planner offers (DS, DMP, offline playback).

A planner is reset at a pose, then stepped once per control period with the *measured*
pose. A time-invariant planner (the DS) uses the measured pose and ignores time; a
time-driven one (DMP, playback) advances its phase by ``dt`` whatever the pose does —
that difference is what the comparison shows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: Most planner steps one rollout (``plan``) or one run (``reproduce``) may take: 10^7
#: periods are 55 h at 50 Hz, and the per-step rows of that many take gigabytes; a tiny
#: ``dt`` or a huge time limit beyond it is refused before the loop starts.
MAX_STEPS = 10_000_000


def steps_for(duration: float, dt: float) -> int:
    """Planner steps of a rollout over ``duration`` s at period ``dt``.

    The largest int64 when either is not finite or ``dt`` is not positive, so that a
    comparison with :data:`MAX_STEPS` refuses it.
    """
    if not (np.isfinite(duration) and np.isfinite(dt) and dt > 0.0):
        return np.iinfo(np.int64).max
    return int(np.ceil(duration / dt)) + 1


@dataclass(frozen=True)
class PlannerStep:
    """The output of one planner step, all in {B}.

    Attributes
    ----------
    linear_velocity : ndarray, shape (3,)
        Desired tool-tip velocity, m/s.
    angular_velocity : ndarray, shape (3,)
        Desired angular velocity (world frame), rad/s.
    position : ndarray, shape (3,)
        Desired pose one period ahead: position, m.
    quaternion : ndarray, shape (4,)
        Desired pose one period ahead: orientation, unit ``(w, x, y, z)``.
    demo_index : float
        Progress expressed as a (fractional) demo sample index, 0 … N−1; it selects the
        desired force of eq. 13.
    done : bool
        Whether the planner considers the goal reached.
    stroke : int or None
        The stroke being run, 0 … S − 1, for a planner of many strokes
        (:class:`posedyn_cli.learning.stroke_ds.StrokePlanner`); None for one stroke.
    """

    linear_velocity: np.ndarray
    angular_velocity: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    demo_index: float
    done: bool
    stroke: int | None = None


class Planner(Protocol):
    """One consistent step API across DS, DMP and offline playback."""

    name: str

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Start a new rollout from the given pose (time-driven planners restart their phase)."""
        ...

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """Advance one period of ``dt`` seconds from the measured pose."""
        ...

    @property
    def has_force(self) -> bool:
        """Whether the planner holds a demonstrated force (eq. 13 needs one)."""
        ...

    def desired_force(self, demo_index: float) -> float:
        """Demonstrated normal force (N, smoothed) at the demo sample nearest ``demo_index``."""
        ...


@runtime_checkable
class ReferencePlanner(Protocol):
    """A planner that can be the reference trajectory of a classic admittance loop.

    With :attr:`commands_reference` true the control loop does not add the step's
    velocity to the measured pose (eq. 15): it starts its command at
    :meth:`reference_start` and adds every step's velocity to its own previous command,
    so the command is the reference plus what the admittance controllers added — the
    architecture the paper contrasts its DS with ("compared with the traditional
    admittance controller architecture", §2.3), and the paper's offline experiment.
    """

    @property
    def commands_reference(self) -> bool:
        """Whether the loop commands the reference (above) rather than eq. 15."""
        ...

    def reference_start(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference's first pose: position (m) and unit quaternion ``(w, x, y, z)``."""
        ...
