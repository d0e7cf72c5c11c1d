"""Pipeline tables of the simulated cell and operator: ``[cell]``, ``[operator]``,
``[stroke]`` and ``[demo2]``.

Each dataclass is read with :func:`posedyn_cli.config.section`, so a missing or unknown key
is a ConfigError naming the file and the dotted key. Units are SI (m, s, N, rad, kg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from posedyn_cli.interfaces.robot import ToolGeometry

Six = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class CellConfig:
    """The MuJoCo cell (``[cell]``).

    Attributes
    ----------
    timestep : float
        Physics step, s.
    control_period : float
        Period of :meth:`Cell.command` (the controllers' rate and the demo sample rate), s;
        a whole multiple of ``timestep``.
    kp, kv : 6 floats
        Joint servo stiffness (N·m/rad) and damping (N·m·s/rad), shoulder to wrist 3.
    noise_force, noise_torque : float
        Standard deviation of the Gaussian noise added to every sensor reading, N and N·m.
    friction : float
        Sliding friction coefficient tool tip / mold.
    solref : 2 floats
        MuJoCo contact ``solref`` (time constant s, damping ratio) of the tip contact.
    solimp : 3 floats
        MuJoCo contact ``solimp`` (d0, dwidth, width m) of the tip contact: a wide, soft
        onset keeps the tip pad from bouncing off the mold.
    hfield_cell : float
        Grid spacing of the sampled mold height field, m (must be below ``tip_radius``).
    tip_radius : float
        Radius of the tool's rounded tip, m.
    inner_sensor, handle, outer_sensor, tip : float
        Offsets along the flange z axis of S_in, the handle centre C0, S_out and the tip
        {E}, m (see :class:`~posedyn_cli.interfaces.robot.ToolGeometry`).
    handle_mass, tool_mass : float
        Mass of the handle (between the sensors) and of the tool below S_out, kg.
    pad_stiffness, pad_damping : float
        The compliant tip pad: spring (N/m) and damper (N·s/m) along the tool axis.
    pad_travel : float
        Largest pad deflection, m; reaching it is a SimulationError.
    pad_mass : float
        Mass of the pad and tip sphere, kg (part of the tool below S_out).
    max_contact_force : float
        A tip contact force above this ends the run with a SimulationError, N.
    ik_damping : float
        Damping λ of the damped-least-squares IK (``JᵀJ + λ²I``), m.
    """

    timestep: float
    control_period: float
    kp: Six
    kv: Six
    noise_force: float
    noise_torque: float
    friction: float
    solref: tuple[float, float]
    solimp: tuple[float, float, float]
    hfield_cell: float
    tip_radius: float
    inner_sensor: float
    handle: float
    outer_sensor: float
    tip: float
    handle_mass: float
    tool_mass: float
    pad_stiffness: float
    pad_damping: float
    pad_travel: float
    pad_mass: float
    max_contact_force: float
    ik_damping: float

    def __post_init__(self) -> None:
        if not (0 < self.timestep <= self.control_period < math.inf):
            raise ValueError("need 0 < timestep <= control_period")
        ratio = self.control_period / self.timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError("control_period must be a whole multiple of timestep")
        if not (min(self.kp) > 0 and min(self.kv) >= 0):
            raise ValueError("kp must be > 0 and kv >= 0")
        if not (self.noise_force >= 0 and self.noise_torque >= 0 and self.friction >= 0):
            raise ValueError("noise_force, noise_torque and friction must be >= 0")
        if not (0 < self.solimp[0] <= self.solimp[1] < 1 and self.solimp[2] > 0):
            raise ValueError("solimp needs 0 < d0 <= dwidth < 1 and width > 0")
        if not 0 < self.hfield_cell < self.tip_radius:
            raise ValueError("hfield_cell must be > 0 and smaller than tip_radius")
        if not 0 <= self.inner_sensor < self.handle < self.outer_sensor < self.tip:
            raise ValueError("need 0 <= inner_sensor < handle < outer_sensor < tip")
        if self.tip - self.outer_sensor <= 2 * self.tip_radius + self.pad_travel:
            raise ValueError("tip - outer_sensor must exceed the tip diameter plus pad_travel")
        if not (
            min(self.pad_stiffness, self.pad_travel, self.pad_mass) > 0 and self.pad_damping >= 0
        ):
            raise ValueError("pad_stiffness, pad_travel, pad_mass must be > 0, pad_damping >= 0")
        if not (
            self.handle_mass > 0 and self.tool_mass > 0 and 0 < self.max_contact_force < math.inf
        ):
            raise ValueError("handle_mass, tool_mass and max_contact_force must be finite and > 0")
        if not 0 < self.ik_damping < math.inf:
            # the damped least squares solves (J Jᵀ + λ² I) by Cholesky: λ = 0 fails at a
            # singular arm pose
            raise ValueError("ik_damping must be finite and > 0")

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period / self.timestep))

    @property
    def tool(self) -> ToolGeometry:
        """The tool stack offsets."""
        return ToolGeometry(self.inner_sensor, self.handle, self.outer_sensor, self.tip)


@dataclass(frozen=True)
class OperatorConfig:
    """The simulated hand (``[operator]``): a spring-damper on the handle.

    Attributes
    ----------
    stiffness, damping : float
        Translational grip stiffness (N/m) and damping (N·s/m) in the directions the hand
        positions (the tangent plane in demo 1).
    rot_stiffness, rot_damping : float
        Rotational grip stiffness (N·m/rad) and damping (N·m·s/rad).
    axial_damping : float
        Damping along the pressing direction (N·s/m), where the hand controls force.
    max_force : float
        Largest force the hand applies, N (a hand saturates).
    tremor_amplitude : float
        RMS of the hand tremor added to its target position, m.
    tremor_frequency : float
        Centre frequency of the tremor, Hz.
    speed_variation : float
        Relative RMS variation of the stroke speed (0.15 = ±15 %), slow.
    """

    stiffness: float
    damping: float
    rot_stiffness: float
    rot_damping: float
    axial_damping: float
    max_force: float
    tremor_amplitude: float
    tremor_frequency: float
    speed_variation: float

    def __post_init__(self) -> None:
        vals = (
            self.stiffness,
            self.damping,
            self.rot_stiffness,
            self.rot_damping,
            self.axial_damping,
            self.max_force,
            self.tremor_amplitude,
            self.tremor_frequency,
            self.speed_variation,
        )
        if not all(0 <= v < math.inf for v in vals):
            raise ValueError("all operator values must be finite and >= 0")
        if not self.speed_variation < 0.5:
            raise ValueError("speed_variation must be below 0.5")


@dataclass(frozen=True)
class StrokeConfig:
    """Demonstration 1: the layup stroke (``[stroke]``).

    Attributes
    ----------
    waypoints : list of [x, y]
        Way-points of the tool tip in the mold frame {M}'s xy plane, m; joined by straight
        segments with rounded corners.
    speed : float
        Mean tool speed along the stroke, m/s.
    press_force : float
        The light press along −z_B while stroking, N.
    settle_time : float
        Time at the first way-point to land and settle before moving, s (not recorded).
    start_height : float
        Height of the tip above the surface at the start, m (start near it: a fall tunnels).
    edge_margin : float
        Smallest allowed distance of the stroke from the mold's edge, m.
    """

    waypoints: list[tuple[float, float]]
    speed: float
    press_force: float
    settle_time: float
    start_height: float
    edge_margin: float

    def __post_init__(self) -> None:
        if len(self.waypoints) < 2:
            raise ValueError("waypoints needs at least 2 points")
        if not (self.speed > 0 and self.press_force > 0):
            raise ValueError("speed and press_force must be > 0")
        if not (self.settle_time >= 0 and self.start_height >= 0 and self.edge_margin >= 0):
            raise ValueError("settle_time, start_height and edge_margin must be >= 0")


@dataclass(frozen=True)
class Demo2Config:
    """Demonstration 2: the operator's pressing-force profile (``[demo2]``).

    Attributes
    ----------
    force_knots : list of [s, N]
        Pressing force along the tool axis at fractions ``s`` in [0, 1] of the reference's
        duration; interpolated smoothly (monotone cubic).
    jitter : float
        RMS of the slow random jitter added to the push, N.
    jitter_frequency : float
        Bandwidth of the jitter, Hz.
    settle_time : float
        Time at the first reference pose to ramp the push up and settle, s (not recorded).
    start_gap : float
        Start this far above the reference along the tool axis, m.
    """

    force_knots: list[tuple[float, float]]
    jitter: float
    jitter_frequency: float
    settle_time: float
    start_gap: float

    def __post_init__(self) -> None:
        if len(self.force_knots) < 2:
            raise ValueError("force_knots needs at least 2 points")
        s = [k[0] for k in self.force_knots]
        if s[0] != 0.0 or s[-1] != 1.0 or any(b <= a for a, b in zip(s, s[1:], strict=False)):
            raise ValueError("force_knots fractions must rise strictly from 0 to 1")
        if not min(k[1] for k in self.force_knots) > 0:
            raise ValueError("force_knots forces must be > 0")
        if not (self.jitter >= 0 and self.jitter_frequency > 0 and self.settle_time >= 0):
            raise ValueError("jitter, settle_time >= 0 and jitter_frequency > 0 needed")
        if not self.start_gap >= 0:
            raise ValueError("start_gap must be >= 0")
