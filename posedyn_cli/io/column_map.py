"""The column map of ``import-table``: which columns of a plain table hold what, in what units.

A small TOML file (docs/import-table.md has the reference and examples for a Franka and a
KUKA)::

    robot = "Franka Emika Panda"          # optional, for the demo's metadata

    [columns]
    t = "time"                            # the time stamps
    position = ["x", "y", "z"]            # the TCP in {B}
    quaternion = ["qw", "qx", "qy", "qz"] # or rotvec = [...], euler_zyx = [...], or
                                          # matrix = [16 names] (a 4x4, column-major)
    force = ["fx", "fy", "fz"]            # optional (then --no-force)
    torque = ["tx", "ty", "tz"]           # optional (zero without)

    [units]                               # all optional, the defaults shown
    time = "s"                            # s, ms, us, ns
    length = "m"                          # m, mm
    angle = "rad"                         # rad, deg (rotvec, euler_zyx)
    force = "N"                           # N
    torque = "N*m"                        # N*m, N*mm

    [wrench]                              # optional, the defaults shown
    frame = "B"                           # B (base axes), E (the TCP's axes), sensor
    acts_on = "tool"                      # tool (the external wrench on the tool, as UR,
                                          # Franka), surface (the tool's on the surface)
    sensor = [0, 0, 0, 0, 0, 0]           # frame = "sensor": its pose in the TCP frame,
                                          # x, y, z (length unit), rx, ry, rz (angle unit)

Every mistake (an unknown table or key, a wrong type, a list of the wrong length, an unknown
unit, no or two orientations) is a :class:`~posedyn_cli.errors.ConfigError` (exit 2) naming
the map file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from posedyn_cli.config import read_toml
from posedyn_cli.errors import ConfigError

#: The orientation keys of ``[columns]`` and how many columns each takes.
ORIENTATIONS = {"quaternion": 4, "rotvec": 3, "euler_zyx": 3, "matrix": 16}
#: Each unit's factor to posedyn's (s, m, rad, N, N·m).
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": 3.141592653589793 / 180.0}
FORCE_UNITS = {"N": 1.0}
TORQUE_UNITS = {"N*m": 1.0, "N*mm": 1e-3}
WRENCH_FRAMES = ("B", "E", "sensor")
ACTS_ON = ("tool", "surface")

_TABLES: dict[str, tuple[str, ...]] = {
    "columns": ("t", "position", "force", "torque", *ORIENTATIONS),
    "units": ("time", "length", "angle", "force", "torque"),
    "wrench": ("frame", "acts_on", "sensor"),
}
_UNITS = {
    "time": TIME_UNITS,
    "length": LENGTH_UNITS,
    "angle": ANGLE_UNITS,
    "force": FORCE_UNITS,
    "torque": TORQUE_UNITS,
}
_DEFAULT_UNITS = {"time": "s", "length": "m", "angle": "rad", "force": "N", "torque": "N*m"}


@dataclass(frozen=True)
class ColumnMap:
    """A parsed column map (see the module docstring).

    Attributes
    ----------
    path : Path
        The map file.
    t : str
        The time column.
    position : tuple of str or None
        The TCP position's columns (None with ``matrix``, which holds it).
    orientation : str
        One of :data:`ORIENTATIONS`.
    rotation : tuple of str
        The orientation's columns, in the order the key documents.
    force, torque : tuple of str or None
        The wrench's columns.
    units : dict
        Unit name per quantity (time, length, angle, force, torque).
    frame, acts_on : str
        The wrench's frame and what it acts on.
    sensor : tuple of 6 floats
        The sensor frame in the TCP frame, in the map's length and angle units.
    robot : str or None
        The robot's name, for the metadata.
    """

    path: Path
    t: str
    position: tuple[str, ...] | None
    orientation: str
    rotation: tuple[str, ...]
    force: tuple[str, ...] | None
    torque: tuple[str, ...] | None
    units: dict[str, str]
    frame: str
    acts_on: str
    sensor: tuple[float, ...]
    robot: str | None

    def factor(self, quantity: str) -> float:
        """The factor taking the map's unit of ``quantity`` to posedyn's (s, m, rad, N, N·m)."""
        return _UNITS[quantity][self.units[quantity]]

    def as_meta(self) -> dict[str, Any]:
        """The map as the demo's metadata records it."""
        return {
            "file": str(self.path),
            "t": self.t,
            "position": self.position,
            self.orientation: self.rotation,
            "force": self.force,
            "torque": self.torque,
            "units": self.units,
            "wrench_frame": self.frame,
            "wrench_acts_on": self.acts_on,
            "sensor": self.sensor if self.frame == "sensor" else None,
        }


def _names(value: object, key: str, n: int, path: Path) -> tuple[str, ...]:
    if isinstance(value, str) and n == 1:
        return (value,)
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(v, str) and v for v in value)
    ):
        want = "a column name" if n == 1 else f"a list of {n} column names"
        raise ConfigError(f"key {key}: {value!r}, expected {want}", path)
    return tuple(value)


def read_column_map(path: str | Path) -> ColumnMap:
    """Read and check a column map file.

    Raises
    ------
    ConfigError
        Naming the file and the key of the first mistake.
    """
    path = Path(path)
    data = read_toml(path, "column map")
    for name, value in data.items():
        if name == "robot":
            if not isinstance(value, str):
                raise ConfigError(f"key robot: {value!r}, expected a string", path)
        elif name not in _TABLES:
            raise ConfigError(
                f"unknown key {name!r}, expected robot, [{'], ['.join(_TABLES)}]", path
            )
        elif not isinstance(value, dict):
            raise ConfigError(f"key {name}: expected a table [{name}]", path)
        else:
            for key in value:
                if key not in _TABLES[name]:
                    raise ConfigError(
                        f"unknown key {name}.{key}, expected one of {', '.join(_TABLES[name])}",
                        path,
                    )
    cols = data.get("columns")
    if not isinstance(cols, dict):
        raise ConfigError("no [columns] table (t, position, an orientation, force)", path)
    if "t" not in cols:
        raise ConfigError("key columns.t missing: the time column", path)
    t = _names(cols["t"], "columns.t", 1, path)[0]
    given = [k for k in ORIENTATIONS if k in cols]
    if len(given) != 1:
        raise ConfigError(
            f"keys columns.{'/'.join(ORIENTATIONS)}: {len(given)} given "
            f"({', '.join(given) or 'none'}), expected exactly one orientation",
            path,
        )
    orientation = given[0]
    rotation = _names(cols[orientation], f"columns.{orientation}", ORIENTATIONS[orientation], path)
    position = None
    if orientation == "matrix":
        if "position" in cols:
            raise ConfigError(
                "key columns.position: the matrix holds the position (its 13th-15th "
                "entries), give one or the other",
                path,
            )
    elif "position" not in cols:
        raise ConfigError("key columns.position missing: the TCP's x, y, z columns", path)
    else:
        position = _names(cols["position"], "columns.position", 3, path)
    force = _names(cols["force"], "columns.force", 3, path) if "force" in cols else None
    torque = _names(cols["torque"], "columns.torque", 3, path) if "torque" in cols else None
    if torque is not None and force is None:
        raise ConfigError("key columns.torque: given without columns.force", path)
    units = dict(_DEFAULT_UNITS)
    for key, value in data.get("units", {}).items():
        if value not in _UNITS[key]:
            raise ConfigError(
                f"key units.{key}: {value!r}, expected one of {', '.join(_UNITS[key])}", path
            )
        units[key] = value
    wrench = data.get("wrench", {})
    frame = wrench.get("frame", "B")
    if frame not in WRENCH_FRAMES:
        raise ConfigError(
            f"key wrench.frame: {frame!r}, expected one of {', '.join(WRENCH_FRAMES)}", path
        )
    acts_on = wrench.get("acts_on", "tool")
    if acts_on not in ACTS_ON:
        raise ConfigError(
            f"key wrench.acts_on: {acts_on!r}, expected one of {', '.join(ACTS_ON)}", path
        )
    sensor = wrench.get("sensor", [0.0] * 6)
    if (
        not isinstance(sensor, list)
        or len(sensor) != 6
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in sensor)
        or not all(abs(float(v)) < float("inf") for v in sensor)
    ):
        raise ConfigError(
            f"key wrench.sensor: {sensor!r}, expected 6 finite numbers x, y, z, rx, ry, rz", path
        )
    if "sensor" in wrench and frame != "sensor":
        raise ConfigError(f'key wrench.sensor: given with frame = "{frame}", not "sensor"', path)
    robot = data.get("robot")
    return ColumnMap(
        path=path,
        t=t,
        position=position,
        orientation=orientation,
        rotation=rotation,
        force=force,
        torque=torque,
        units=units,
        frame=frame,
        acts_on=acts_on,
        sensor=tuple(float(v) for v in sensor),
        robot=robot if isinstance(robot, str) else None,
    )
