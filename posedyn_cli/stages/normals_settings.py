"""The settings of the normals stage and their defaults (imports nothing heavy, for ``--help``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from posedyn_cli.ranges import Range

#: The values of ``[normals] heading`` (:class:`NormalsSettings`).
HEADINGS = ("motion", "fixed")


@dataclass(frozen=True)
class NormalsSettings:
    """Settings of the normals stage (pipeline table ``[normals]``, all optional).

    Attributes
    ----------
    max_distance : float
        Largest accepted distance from a demo sample to the mold surface, m. Farther
        samples are an error (they almost always mean wrong units or frame).
    min_speed : float
        Tangential speed below which a sample keeps the last good direction, m/s.
    smoothing : float
        Length of the centred time window of the local quadratic fit that gives the
        direction of motion, s (0: only the neighbouring samples).
    heading : {"motion", "fixed"}
        Where the tool's y axis points on the tangent plane. ``"motion"`` (default): along
        the direction of motion at each sample, so the tool turns with a curved stroke
        (a layup roller following the path). ``"fixed"``: along the demo's first direction
        of motion, carried to each sample's tangent plane, so the tool keeps its heading
        when the motion reverses (back-and-forth wiping, a zig-zag or a raster, where
        following the motion would turn the tool by 180 degrees at every reversal).
    """

    max_distance: Annotated[
        float, Range(0, 0.1, "m", "a sample 10 cm off the mold is not on it", min_open=True)
    ] = 0.01
    min_speed: Annotated[float, Range(0, 1, "m/s", "the UR5e's TCP speed is at most 1 m/s")] = 0.002
    smoothing: Annotated[
        float, Range(0, 60, "s", "a window of seconds over a stroke, not minutes; 0: neighbours")
    ] = 0.15
    heading: str = "motion"

    def __post_init__(self) -> None:
        for name in ("max_distance", "min_speed", "smoothing"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.max_distance <= 0:
            raise ValueError(f"max_distance must be > 0, got {self.max_distance!r}")
        if self.heading not in HEADINGS:
            raise ValueError(f"heading must be one of {', '.join(HEADINGS)}, got {self.heading!r}")
