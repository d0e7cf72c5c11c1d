"""Eq. 13's desired force at the nearest demonstration position (the paper's lookup).

Eq. 13 reads ``f_d = α S_f F_demo^i`` with ``F_demo^i`` "the teaching force at the nearest
demonstration position from the current point" (§2.3). The planners look the force up by
their own demo index instead: the pose DS by the latent line parameter of the measured
pose, the DMP by its phase. :class:`NearestDemoForce` wraps a planner so that its
:meth:`~NearestDemoForce.desired_force` is the demo force at the sample whose position is
nearest (Euclidean, in {B}) the position the planner was last stepped from; the step
itself, and so the progress the supervisor reads (``demo_index``), is the planner's own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from posedyn_cli.interfaces.planner import Planner, PlannerStep

__all__ = ["FORCE_LOOKUPS", "NearestDemoForce", "nearest_sample"]

#: The desired-force lookups of eq. 13: the planner's own demo index, or the demo sample
#: nearest the current position (the paper's).
FORCE_LOOKUPS = ("planner", "nearest")


def nearest_sample(positions: np.ndarray, point: np.ndarray) -> int:
    """Index of the row of ``positions`` (N, 3) nearest ``point`` (3,); the first on a tie."""
    d = positions - np.asarray(point, dtype=np.float64)
    return int(np.argmin(np.einsum("ij,ij->i", d, d)))


class NearestDemoForce:
    """``inner`` with eq. 13's force looked up at the nearest demo position.

    Parameters
    ----------
    inner : Planner
        The planner (its ``desired_force`` takes a demo sample index).
    positions : ndarray, shape (N, 3)
        The demo's positions in {B}, m, indexed as ``inner``'s force profile.
    """

    def __init__(self, inner: Planner, positions: np.ndarray) -> None:
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] == 0:
            raise ValueError("positions must have shape (N, 3), N > 0")
        self.inner = inner
        self.name = inner.name
        self._positions = pos
        self._index = 0

    @property
    def model(self) -> Any:
        """The wrapped planner's model (None if it has none)."""
        return getattr(self.inner, "model", None)

    @property
    def last_index(self) -> int:
        """The demo sample nearest the position of the last step (0 before any)."""
        return self._index

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Reset the wrapped planner; the lookup starts at the sample nearest ``position``."""
        self.inner.reset(position, quaternion)
        self._index = nearest_sample(self._positions, position)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """The wrapped planner's step; remembers the demo sample nearest ``position``."""
        self._index = nearest_sample(self._positions, position)
        return self.inner.step(position, quaternion, dt)

    @property
    def has_force(self) -> bool:
        """Whether the wrapped planner holds a demonstrated force."""
        return self.inner.has_force

    def desired_force(self, demo_index: float) -> float:
        """The demo force at the sample nearest the last step's position, N.

        ``demo_index`` (the planner's own progress) is not used: that is the point.
        """
        return self.inner.desired_force(float(self._index))
