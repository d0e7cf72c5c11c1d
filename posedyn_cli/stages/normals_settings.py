"""The settings of the normals stage and their defaults (imports nothing heavy, for ``--help``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from posedyn_cli.ranges import Range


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
    """

    max_distance: Annotated[
        float, Range(0, 0.1, "m", "a sample 10 cm off the mold is not on it", min_open=True)
    ] = 0.01
    min_speed: Annotated[float, Range(0, 1, "m/s", "the UR5e's TCP speed is at most 1 m/s")] = 0.002
    smoothing: Annotated[
        float, Range(0, 60, "s", "a window of seconds over a stroke, not minutes; 0: neighbours")
    ] = 0.15

    def __post_init__(self) -> None:
        for name in ("max_distance", "min_speed", "smoothing"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.max_distance <= 0:
            raise ValueError(f"max_distance must be > 0, got {self.max_distance!r}")
