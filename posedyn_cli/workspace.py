"""The UR5e cell's workspace as ranges: poses in {B}, tool offsets, forces, times.

The ranges of the numbers that the commands take as comma lists (``--mold-pose``,
``--mold-position``, ``--guess``, ``--tool-offset``) and that a ``mold-pose/1`` file holds,
and :func:`parse_components`, which reads such a list and checks every component. The
click option types of :mod:`posedyn_cli.commands.options` use the same objects, so the
message of a refused value is the same whichever way it came in.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

from posedyn_cli.ranges import Range

#: A coordinate of a point in the robot base frame {B} (a mold's origin, a guess).
POSITION = Range(-2.0, 2.0, "m", "a point near the UR5e, whose reach is 0.85 m")
#: A component of a rotation vector (rad): a rotation of at most half a turn.
ROTATION = Range(-math.pi, math.pi, "rad", "a rotation vector of at most half a turn")
#: A yaw angle in degrees (``register --guess``).
YAW_DEG = Range(-360.0, 360.0, "deg", "one turn either way")
#: A component of a tool tip's offset from the TCP.
TOOL_OFFSET = Range(-0.5, 0.5, "m", "a tool on the UR5e's flange: its tip within 0.5 m")
#: The UR5e's built-in force/torque sensor range, N (UR5e datasheet).
UR_SENSOR_FORCE = 50.0
#: A force threshold or limit read by the flange sensor.
FORCE = Range(
    0.0,
    500.0,
    "N",
    "a flange F/T sensor's range (the UR5e's own reads 50 N)",
    min_open=True,
)
#: A control period.
CONTROL_PERIOD = Range(1e-4, 0.1, "s", "a robot controller's period: 10 kHz to 10 Hz")
#: A time in a recording (s from its first sample).
RECORDING_TIME = Range(0.0, 86_400.0, "s", "a recording of at most a day")

#: A sampling rate (``import-rtde --rate``).
SAMPLE_RATE = Range(
    0.0, 10_000.0, "Hz", "up to a 1e-4 s period (a UR streams RTDE at 500 Hz)", min_open=True
)
#: The impact time trimmed after a touch-down (``import-rtde --contact-settle``).
CONTACT_SETTLE = Range(0.0, 60.0, "s", "an impact rings down in seconds")
#: Names and ranges of the components of a tool offset ``x,y,z[,rx,ry,rz]`` (m, rad).
TOOL_OFFSET_NAMES = ("x", "y", "z", "rx", "ry", "rz")
TOOL_OFFSET_RANGES = (TOOL_OFFSET,) * 3 + (ROTATION,) * 3

#: Names of the components of a pose ``x,y,z,rx,ry,rz``.
POSE_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: Ranges of the components of a pose in {B} (m, rad).
POSE_RANGES = (POSITION,) * 3 + (ROTATION,) * 3

_WORDS = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six"}


def parse_components(
    text: str,
    names: Sequence[str],
    ranges: Sequence[Range],
    lengths: Collection[int],
) -> list[float]:
    """The numbers of a comma list, each checked against its component's range.

    Parameters
    ----------
    text : str
        E.g. ``"0.5,0,0.01"``; spaces are ignored.
    names, ranges : sequence
        Name and range of each component, in order (at least ``max(lengths)`` long).
    lengths : collection of int
        The numbers of components accepted (e.g. ``(3, 6)``).

    Returns
    -------
    list of float

    Raises
    ------
    ValueError
        One line: the wrong count, or the first component that is not a number or is out
        of its range (its name, value, range and why).
    """
    parts = text.replace(" ", "").split(",")
    if len(parts) not in lengths:
        counts = " or ".join(_WORDS.get(n, str(n)) for n in sorted(lengths))
        raise ValueError(
            f"expected {counts} numbers {','.join(names[: max(lengths)])}, got {text!r}"
        )
    values = []
    for name, rng, part in zip(names, ranges, parts, strict=False):
        try:
            x = float(part)
        except ValueError:
            raise ValueError(f"{name} is {part!r}, not a number") from None
        values.append(rng.check(x, name))
    return values


def check_rotation_vector(rotation: Sequence[float]) -> None:
    """Refuse a rotation vector longer than pi rad (the same rotation has a shorter one).

    Raises
    ------
    ValueError
        ``"rotation vector [...] is 4 rad long, expected at most pi"``.
    """
    norm = math.sqrt(sum(float(v) * float(v) for v in rotation))
    if not norm <= math.pi:
        raise ValueError(
            f"rotation vector {[float(v) for v in rotation]} is {norm:.6g} rad long, "
            "expected at most pi (half a turn)"
        )


def parse_pose(text: str) -> tuple[list[float], list[float]]:
    """``(position, rotation vector)`` of ``x,y,z[,rx,ry,rz]`` (m, rad), every number checked.

    Raises
    ------
    ValueError
        One line, as :func:`parse_components` and :func:`check_rotation_vector`.
    """
    vals = parse_components(text, POSE_NAMES, POSE_RANGES, (3, 6))
    rot = (vals + [0.0, 0.0, 0.0])[3:6]
    check_rotation_vector(rot)
    return vals[:3], rot
