"""The RTDE wire protocol and the controller's state codes, as a UR e-series speaks them.

Every protocol fact the emulator relies on lives here, with its source:

* **Package layout, package types, data types, the variable names and their types**:
  Universal Robots, *Real-Time Data Exchange (RTDE) Guide* (protocol version 2, the one
  ur_rtde requests). A package is ``uint16 size`` (header included), ``uint8 type``, then
  the payload, all big-endian.
* **Robot modes, safety modes, runtime states, the status bit words**: the same guide's
  tables of ``robot_mode``, ``safety_mode``, ``runtime_state``, ``robot_status_bits``
  and ``safety_status_bits``.
* **The dashboard server's mode names**: UR's *Dashboard Server e-Series* manual.

What ur_rtde's control script adds on top (its command ids, the handshake on the
registers) is in :mod:`posedyn_cli.ursim.control_script`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

#: The header of every package: size (including these 3 bytes) and type.
HEADER = struct.Struct(">HB")

#: The protocol version served (ur_rtde 1.6 requests version 2).
PROTOCOL_VERSION = 2

#: The controller version reported by RTDE_GET_URCONTROL_VERSION (major, minor, bugfix,
#: build): an e-series controller (major 5), which makes ur_rtde stream at 500 Hz.
CONTROLLER_VERSION = (5, 15, 0, 116627)

#: The controller period of the e-series, s (500 Hz).
CONTROLLER_PERIOD = 0.002

#: Highest output frequency an e-series serves, Hz.
MAX_FREQUENCY = 500.0


class Package(IntEnum):
    """RTDE package types (the ASCII letters of the guide)."""

    REQUEST_PROTOCOL_VERSION = 86  # 'V'
    GET_URCONTROL_VERSION = 118  # 'v'
    TEXT_MESSAGE = 77  # 'M'
    DATA_PACKAGE = 85  # 'U'
    CONTROL_PACKAGE_SETUP_OUTPUTS = 79  # 'O'
    CONTROL_PACKAGE_SETUP_INPUTS = 73  # 'I'
    CONTROL_PACKAGE_START = 83  # 'S'
    CONTROL_PACKAGE_PAUSE = 80  # 'P'


#: The guide's data types and their big-endian struct codes.
TYPE_FORMATS = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

#: Number of integer, double and bit registers (e-series: 48 int, 48 double, bits 0..127).
N_REGISTERS = 48
N_BITS = 128


def _output_types() -> dict[str, str]:
    t = {
        "timestamp": "DOUBLE",
        "target_q": "VECTOR6D",
        "target_qd": "VECTOR6D",
        "target_qdd": "VECTOR6D",
        "target_current": "VECTOR6D",
        "target_moment": "VECTOR6D",
        "actual_q": "VECTOR6D",
        "actual_qd": "VECTOR6D",
        "actual_current": "VECTOR6D",
        "actual_current_window": "VECTOR6D",
        "joint_control_output": "VECTOR6D",
        "actual_TCP_pose": "VECTOR6D",
        "actual_TCP_speed": "VECTOR6D",
        "actual_TCP_force": "VECTOR6D",
        "target_TCP_pose": "VECTOR6D",
        "target_TCP_speed": "VECTOR6D",
        "actual_digital_input_bits": "UINT64",
        "joint_temperatures": "VECTOR6D",
        "actual_execution_time": "DOUBLE",
        "robot_mode": "INT32",
        "joint_mode": "VECTOR6INT32",
        "safety_mode": "INT32",
        "safety_status": "INT32",
        "actual_tool_accelerometer": "VECTOR3D",
        "speed_scaling": "DOUBLE",
        "target_speed_fraction": "DOUBLE",
        "actual_momentum": "DOUBLE",
        "actual_main_voltage": "DOUBLE",
        "actual_robot_voltage": "DOUBLE",
        "actual_robot_current": "DOUBLE",
        "actual_joint_voltage": "VECTOR6D",
        "actual_digital_output_bits": "UINT64",
        "runtime_state": "UINT32",
        "elbow_position": "VECTOR3D",
        "elbow_velocity": "VECTOR3D",
        "robot_status_bits": "UINT32",
        "safety_status_bits": "UINT32",
        "analog_io_types": "UINT32",
        "standard_analog_input0": "DOUBLE",
        "standard_analog_input1": "DOUBLE",
        "standard_analog_output0": "DOUBLE",
        "standard_analog_output1": "DOUBLE",
        "io_current": "DOUBLE",
        "euromap67_input_bits": "UINT32",
        "euromap67_output_bits": "UINT32",
        "euromap67_24V_voltage": "DOUBLE",
        "euromap67_24V_current": "DOUBLE",
        "tool_mode": "UINT32",
        "tool_analog_input_types": "UINT32",
        "tool_analog_input0": "DOUBLE",
        "tool_analog_input1": "DOUBLE",
        "tool_output_voltage": "INT32",
        "tool_output_current": "DOUBLE",
        "tool_temperature": "DOUBLE",
        "tcp_force_scalar": "DOUBLE",
        "output_bit_registers0_to_31": "UINT32",
        "output_bit_registers32_to_63": "UINT32",
        "input_bit_registers0_to_31": "UINT32",
        "input_bit_registers32_to_63": "UINT32",
        "tool_output_mode": "UINT8",
        "tool_digital_output0_mode": "UINT8",
        "tool_digital_output1_mode": "UINT8",
        "payload": "DOUBLE",
        "payload_cog": "VECTOR3D",
        "payload_inertia": "VECTOR6D",
        "script_control_line": "UINT32",
        "ft_raw_wrench": "VECTOR6D",
        "joint_position_deviation_ratio": "DOUBLE",
        "collision_detection_ratio": "DOUBLE",
        "time_scale_source": "UINT32",
        "tcp_offset": "VECTOR6D",
    }
    for i in range(N_REGISTERS):
        for kind in ("output", "input"):
            t[f"{kind}_int_register_{i}"] = "INT32"
            t[f"{kind}_double_register_{i}"] = "DOUBLE"
    for i in range(64, N_BITS):
        t[f"output_bit_register_{i}"] = "BOOL"
        t[f"input_bit_register_{i}"] = "BOOL"
    return t


def _input_types() -> dict[str, str]:
    t = {
        "speed_slider_mask": "UINT32",
        "speed_slider_fraction": "DOUBLE",
        "standard_digital_output_mask": "UINT8",
        "standard_digital_output": "UINT8",
        "configurable_digital_output_mask": "UINT8",
        "configurable_digital_output": "UINT8",
        "tool_digital_output_mask": "UINT8",
        "tool_digital_output": "UINT8",
        "standard_analog_output_mask": "UINT8",
        "standard_analog_output_type": "UINT8",
        "standard_analog_output_0": "DOUBLE",
        "standard_analog_output_1": "DOUBLE",
        "input_bit_registers0_to_31": "UINT32",
        "input_bit_registers32_to_63": "UINT32",
        "external_force_torque": "VECTOR6D",
    }
    for i in range(N_REGISTERS):
        t[f"input_int_register_{i}"] = "INT32"
        t[f"input_double_register_{i}"] = "DOUBLE"
    for i in range(64, N_BITS):
        t[f"input_bit_register_{i}"] = "BOOL"
    return t


#: Every output variable served, by name: its RTDE type.
OUTPUT_TYPES = _output_types()
#: Every input variable accepted, by name: its RTDE type.
INPUT_TYPES = _input_types()


class RobotMode(IntEnum):
    """``robot_mode`` (and the dashboard's ``robotmode`` names)."""

    NO_CONTROLLER = -1
    DISCONNECTED = 0
    CONFIRM_SAFETY = 1
    BOOTING = 2
    POWER_OFF = 3
    POWER_ON = 4
    IDLE = 5
    BACKDRIVE = 6
    RUNNING = 7
    UPDATING_FIRMWARE = 8


class SafetyMode(IntEnum):
    """``safety_mode`` / ``safety_status`` (and the dashboard's names)."""

    NORMAL = 1
    REDUCED = 2
    PROTECTIVE_STOP = 3
    RECOVERY = 4
    SAFEGUARD_STOP = 5
    SYSTEM_EMERGENCY_STOP = 6
    ROBOT_EMERGENCY_STOP = 7
    VIOLATION = 8
    FAULT = 9


class RuntimeState(IntEnum):
    """``runtime_state``: the program's state."""

    STOPPING = 0
    STOPPED = 1
    PLAYING = 2
    PAUSING = 3
    PAUSED = 4
    RESUMING = 5


# robot_status_bits
ROBOT_STATUS_POWER_ON = 1 << 0
ROBOT_STATUS_PROGRAM_RUNNING = 1 << 1
# safety_status_bits
SAFETY_NORMAL = 1 << 0
SAFETY_REDUCED = 1 << 1
SAFETY_PROTECTIVE_STOPPED = 1 << 2
SAFETY_RECOVERY = 1 << 3
SAFETY_SAFEGUARD_STOPPED = 1 << 4
SAFETY_SYSTEM_EMERGENCY_STOPPED = 1 << 5
SAFETY_ROBOT_EMERGENCY_STOPPED = 1 << 6
SAFETY_EMERGENCY_STOPPED = 1 << 7
SAFETY_VIOLATION = 1 << 8
SAFETY_FAULT = 1 << 9
SAFETY_STOPPED_DUE_TO_SAFETY = 1 << 10

#: ``joint_mode`` of a joint that is running, and of one that is powered off.
JOINT_RUNNING = 253
JOINT_POWER_OFF = 239


def safety_status_bits(mode: SafetyMode) -> int:
    """The ``safety_status_bits`` word of a safety mode."""
    if mode == SafetyMode.NORMAL:
        return SAFETY_NORMAL
    if mode == SafetyMode.REDUCED:
        return SAFETY_REDUCED
    if mode == SafetyMode.PROTECTIVE_STOP:
        return SAFETY_PROTECTIVE_STOPPED | SAFETY_STOPPED_DUE_TO_SAFETY
    if mode == SafetyMode.SAFEGUARD_STOP:
        return SAFETY_SAFEGUARD_STOPPED | SAFETY_STOPPED_DUE_TO_SAFETY
    if mode in (SafetyMode.SYSTEM_EMERGENCY_STOP, SafetyMode.ROBOT_EMERGENCY_STOP):
        bit = (
            SAFETY_SYSTEM_EMERGENCY_STOPPED
            if mode == SafetyMode.SYSTEM_EMERGENCY_STOP
            else SAFETY_ROBOT_EMERGENCY_STOPPED
        )
        return bit | SAFETY_EMERGENCY_STOPPED | SAFETY_STOPPED_DUE_TO_SAFETY
    if mode == SafetyMode.VIOLATION:
        return SAFETY_VIOLATION | SAFETY_STOPPED_DUE_TO_SAFETY
    if mode == SafetyMode.FAULT:
        return SAFETY_FAULT | SAFETY_STOPPED_DUE_TO_SAFETY
    return SAFETY_RECOVERY


# ---------------------------------------------------------------------------- the codec
def package(kind: int, payload: bytes = b"") -> bytes:
    """One package: the header and ``payload``."""
    return HEADER.pack(HEADER.size + len(payload), int(kind)) + payload


def text_message(message: str, source: str = "ursim", level: int = 1) -> bytes:
    """An RTDE_TEXT_MESSAGE (protocol 2: message, source, warning level)."""
    m = message.encode()[:255]
    s = source.encode()[:255]
    return package(Package.TEXT_MESSAGE, bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level]))


class PackageReader:
    """Splits a TCP byte stream into ``(type, payload)`` packages."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """Add received bytes; return the packages now complete (a bad size raises
        ``ValueError``: the stream cannot be resynchronised)."""
        self._buf += data
        out = []
        while len(self._buf) >= HEADER.size:
            size, kind = HEADER.unpack_from(self._buf)
            if size < HEADER.size:
                raise ValueError(f"RTDE package of size {size} (below the header's 3 bytes)")
            if len(self._buf) < size:
                break
            out.append((kind, bytes(self._buf[HEADER.size : size])))
            del self._buf[:size]
        return out


@dataclass(frozen=True)
class Recipe:
    """A recipe of variable names, their types and the struct that packs one package's
    values (after the recipe id byte)."""

    id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    codec: struct.Struct | None

    @classmethod
    def of(cls, recipe_id: int, names: list[str], table: dict[str, str]) -> Recipe:
        """The recipe of ``names`` (``NOT_FOUND`` for a name not in ``table``; then it
        has no codec, as a controller refuses such a recipe)."""
        types = tuple(table.get(n, "NOT_FOUND") for n in names)
        ok = all(t != "NOT_FOUND" for t in types)
        fmt = ">" + "".join(TYPE_FORMATS[t] for t in types) if ok else None
        return cls(recipe_id, tuple(names), types, struct.Struct(fmt) if fmt else None)

    def pack(self, values: list[object]) -> bytes:
        """A DATA_PACKAGE of this recipe; ``values`` one per name (vectors as sequences)."""
        assert self.codec is not None
        flat: list[object] = []
        for t, v in zip(self.types, values, strict=True):
            if t.startswith("VECTOR"):
                flat.extend(v)  # type: ignore[arg-type]
            else:
                flat.append(v)
        return package(Package.DATA_PACKAGE, bytes([self.id]) + self.codec.pack(*flat))

    def unpack(self, payload: bytes) -> dict[str, object]:
        """The values of a DATA_PACKAGE's payload after its recipe id byte, by name."""
        assert self.codec is not None
        flat = list(self.codec.unpack(payload))
        out: dict[str, object] = {}
        for n, t in zip(self.names, self.types, strict=True):
            k = int(TYPE_FORMATS[t][0]) if t.startswith("VECTOR") else 1
            out[n] = flat[:k] if k > 1 else flat[0]
            del flat[:k]
        return out


def parse_names(payload: bytes) -> list[str]:
    """The comma-separated variable names of a setup package (ur_rtde ends the list with
    a comma)."""
    return [n.strip() for n in payload.decode("ascii", "replace").split(",") if n.strip()]
