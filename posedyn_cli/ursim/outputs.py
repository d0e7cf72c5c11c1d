"""The value of every RTDE output variable, read from the arm and the controller state.

One getter per variable of :data:`posedyn_cli.ursim.protocol.OUTPUT_TYPES`, evaluated
when a data package is packed. What the cell does not model is served as a constant and
named here: currents (0 A), temperatures (25 °C), voltages (48 V), the tool I/O (off),
accelerations (0), ``speed_scaling`` and ``target_speed_fraction`` (1, or the speed
slider), ``actual_execution_time`` (the emulator's last step time, ms).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from posedyn_cli.ursim.protocol import (
    JOINT_POWER_OFF,
    JOINT_RUNNING,
    N_BITS,
    N_REGISTERS,
    OUTPUT_TYPES,
    RobotMode,
)

if TYPE_CHECKING:
    from posedyn_cli.ursim.server import UrSim

Getter = Callable[[], object]

_ZERO6 = [0.0] * 6
_ZERO3 = [0.0] * 3


def _word(bits: list[bool], first: int) -> int:
    return sum(1 << i for i in range(32) if bits[first + i])


def output_getters(sim: UrSim) -> dict[str, Getter]:
    """Name → getter of every output variable."""
    arm, st = sim.arm, sim.state
    cell = arm.cell
    d = cell.data
    regs = st.registers

    def q() -> list[float]:
        return [float(x) for x in d.qpos[:6]]

    def qd() -> list[float]:
        return [float(x) for x in d.qvel[:6]]

    def joint_mode() -> list[int]:
        on = st.robot_mode in (RobotMode.RUNNING, RobotMode.IDLE, RobotMode.POWER_ON)
        return [JOINT_RUNNING if on else JOINT_POWER_OFF] * 6

    def accelerometer() -> list[float]:
        _, r = arm.flange()
        return [float(x) for x in r.T @ np.array([0.0, 0.0, 9.81])]

    def elbow() -> list[float]:
        i = cell.model.body("link3").id
        return [float(x) for x in d.xpos[i]]

    def target_speed() -> list[float]:
        return [float(x) for x in arm.v_ref]

    g: dict[str, Getter] = {
        "timestamp": lambda: sim.now,
        "target_q": lambda: [float(x) for x in d.ctrl[:6]],
        "target_qd": qd,
        "target_qdd": lambda: _ZERO6,
        "target_current": lambda: _ZERO6,
        "target_moment": lambda: [float(x) for x in d.actuator_force[:6]],
        "actual_q": q,
        "actual_qd": qd,
        "actual_current": lambda: _ZERO6,
        "actual_current_window": lambda: _ZERO6,
        "joint_control_output": lambda: [float(x) for x in d.actuator_force[:6]],
        "actual_TCP_pose": arm.tcp_pose,
        "actual_TCP_speed": lambda: [float(x) for x in arm.v_meas],
        "actual_TCP_force": arm.tcp_force,
        "target_TCP_pose": arm.target_pose,
        "target_TCP_speed": target_speed,
        "actual_digital_input_bits": lambda: 0,
        "joint_temperatures": lambda: [25.0] * 6,
        "actual_execution_time": lambda: 1e3 * sim.stats.step_max,
        "robot_mode": lambda: int(st.robot_mode),
        "joint_mode": joint_mode,
        "safety_mode": lambda: int(st.safety_mode),
        "safety_status": lambda: int(st.safety_mode),
        "actual_tool_accelerometer": accelerometer,
        "speed_scaling": lambda: st.speed_slider,
        "target_speed_fraction": lambda: st.speed_slider,
        "actual_momentum": lambda: 0.0,
        "actual_main_voltage": lambda: 48.0,
        "actual_robot_voltage": lambda: 48.0,
        "actual_robot_current": lambda: 0.0,
        "actual_joint_voltage": lambda: [48.0] * 6,
        "actual_digital_output_bits": lambda: st.digital_out,
        "runtime_state": lambda: int(st.runtime_state),
        "elbow_position": elbow,
        "elbow_velocity": lambda: _ZERO3,
        "robot_status_bits": lambda: st.robot_status_bits,
        "safety_status_bits": lambda: st.safety_status_bits,
        "analog_io_types": lambda: 0,
        "standard_analog_input0": lambda: 0.0,
        "standard_analog_input1": lambda: 0.0,
        "standard_analog_output0": lambda: 0.0,
        "standard_analog_output1": lambda: 0.0,
        "io_current": lambda: 0.0,
        "euromap67_input_bits": lambda: 0,
        "euromap67_output_bits": lambda: 0,
        "euromap67_24V_voltage": lambda: 0.0,
        "euromap67_24V_current": lambda: 0.0,
        "tool_mode": lambda: 0,
        "tool_analog_input_types": lambda: 0,
        "tool_analog_input0": lambda: 0.0,
        "tool_analog_input1": lambda: 0.0,
        "tool_output_voltage": lambda: 0,
        "tool_output_current": lambda: 0.0,
        "tool_temperature": lambda: 25.0,
        "tcp_force_scalar": lambda: float(np.linalg.norm(arm.tcp_force()[:3])),
        "output_bit_registers0_to_31": lambda: _word(regs.out_bit, 0),
        "output_bit_registers32_to_63": lambda: _word(regs.out_bit, 32),
        "input_bit_registers0_to_31": lambda: _word(regs.in_bit, 0),
        "input_bit_registers32_to_63": lambda: _word(regs.in_bit, 32),
        "tool_output_mode": lambda: 0,
        "tool_digital_output0_mode": lambda: 0,
        "tool_digital_output1_mode": lambda: 0,
        "payload": lambda: st.payload,
        "payload_cog": lambda: list(st.payload_cog),
        "payload_inertia": lambda: _ZERO6,
        "script_control_line": lambda: 0,
        "ft_raw_wrench": lambda: [float(x) for x in arm.raw_wrench()],
        "joint_position_deviation_ratio": lambda: 0.0,
        "collision_detection_ratio": lambda: 0.0,
        "time_scale_source": lambda: 0,
        "tcp_offset": lambda: [float(x) for x in arm.tcp],
    }
    for i in range(N_REGISTERS):
        g[f"output_int_register_{i}"] = lambda i=i: regs.out_int[i]  # type: ignore[misc]
        g[f"output_double_register_{i}"] = lambda i=i: regs.out_double[i]  # type: ignore[misc]
        g[f"input_int_register_{i}"] = lambda i=i: regs.in_int[i]  # type: ignore[misc]
        g[f"input_double_register_{i}"] = lambda i=i: regs.in_double[i]  # type: ignore[misc]
    for i in range(64, N_BITS):
        g[f"output_bit_register_{i}"] = lambda i=i: regs.out_bit[i]  # type: ignore[misc]
        g[f"input_bit_register_{i}"] = lambda i=i: regs.in_bit[i]  # type: ignore[misc]
    missing = set(OUTPUT_TYPES) - set(g)
    assert not missing, missing
    return g
