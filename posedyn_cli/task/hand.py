"""The operator's script during a reproduction: grab the handle, pull, hold, release.

The hand itself is the cell's simulated operator, :class:`posedyn_cli.sim.operator.Grip`
(a spring–damper on the handle with the ``[operator]`` stiffness, damping and force
limit), applied on the handle body between the two sensors, so S_in sees it and S_out
does not, as on the real platform. This module only scripts it: at each grab the hand
closes on the handle where it is, moves its target smoothly (minimum jerk) over ``pull``
— given in the tool axes at the grab, so −z lifts the tool off the mold and y runs along
the motion — holds it there for ``hold_time`` and opens (the wrench drops to zero). It
keeps the orientation it found.

Nothing here knows the controller: the hand pulls the same way whatever the planner does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from posedyn_cli.geometry.quaternion import rotation_matrix
from posedyn_cli.interfaces.events import Event as RunEvent
from posedyn_cli.sim.config import OperatorConfig
from posedyn_cli.sim.operator import RELEASED, Grip, HandTarget
from posedyn_cli.task.config import InteractionSpec


@dataclass
class Grab:
    """One scheduled interaction (times in s of simulation time)."""

    t_grab: float
    pull: np.ndarray
    pull_time: float
    hold_time: float
    anchor: np.ndarray | None = None
    anchor_quat: np.ndarray | None = None
    direction: np.ndarray | None = None
    #: The hand holds where it grabbed this long before it pulls, and as long again after
    #: the hold before it opens (a human's reaction time; 0 for the scripted hand), s.
    reaction_time: float = 0.0

    @property
    def t_hold(self) -> float:
        """End of the pull, s."""
        return self.t_grab + self.reaction_time + self.pull_time

    @property
    def t_release(self) -> float:
        """The hand opens here, s."""
        return self.t_hold + self.hold_time + self.reaction_time


def _min_jerk(s: float) -> float:
    """Minimum-jerk profile on [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


class InteractionScript:
    """A :class:`~posedyn_cli.sim.operator.HandScript` of several grabs (one hand).

    Parameters
    ----------
    grabs : list of Grab
        In time order; a grab that would start before the previous release waits for it.
    """

    def __init__(self, grabs: list[Grab]) -> None:
        for a, b in zip(grabs, grabs[1:], strict=False):
            b.t_grab = max(b.t_grab, a.t_release)
        self.grabs = grabs
        self._k = 0

    @classmethod
    def from_specs(
        cls,
        specs: Sequence[InteractionSpec],
        grab_times: Sequence[float],
        reaction_time: float = 0.0,
    ) -> InteractionScript:
        """Build from the scenario's interactions and their grab times (s)."""
        return cls(
            [
                Grab(
                    float(t),
                    np.asarray(s.pull, float),
                    s.pull_time,
                    s.hold_time,
                    reaction_time=reaction_time,
                )
                for s, t in zip(specs, grab_times, strict=True)
            ]
        )

    def target(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> HandTarget:
        """Where the hand wants the grip point at time ``t`` (disengaged between grabs)."""
        while self._k < len(self.grabs) and t > self.grabs[self._k].t_release:
            self._k += 1
        if self._k >= len(self.grabs) or t < self.grabs[self._k].t_grab:
            return RELEASED
        g = self.grabs[self._k]
        if g.anchor is None or g.anchor_quat is None or g.direction is None:
            g.anchor = np.array(position, float)
            g.anchor_quat = np.array(quaternion, float)
            g.direction = rotation_matrix(g.anchor_quat) @ g.pull
        s = _min_jerk((t - g.t_grab - g.reaction_time) / g.pull_time)
        return HandTarget(True, g.anchor + s * g.direction, g.anchor_quat)

    def events(self, until: float) -> list[RunEvent]:
        """The hand's actions as ``events.parquet`` rows (kind ``operator``) up to a time."""
        out = []
        for i, g in enumerate(self.grabs, start=1):
            detail = f"pull {np.round(g.pull, 4).tolist()} m in tool axes"
            for t, what in (
                (g.t_grab, "grabs the handle"),
                (g.t_hold, "holds still"),
                (g.t_release, "lets go"),
            ):
                if t <= until:
                    out.append(RunEvent(t, "operator", -1, -1, f"interaction {i}: {what}", detail))
        return out


def make_hand(
    specs: Sequence[InteractionSpec],
    grab_times: Sequence[float],
    operator: OperatorConfig,
    reaction_time: float = 0.0,
) -> tuple[Grip, InteractionScript]:
    """The cell's hand (:class:`Grip`) driven by the scenario's interactions."""
    script = InteractionScript.from_specs(specs, grab_times, reaction_time)
    return Grip(operator, script), script
