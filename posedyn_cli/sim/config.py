"""Pipeline tables of the simulated cell and operator: ``[cell]``, ``[operator]``,
``[stroke]`` and ``[demo2]``.

Each dataclass is read with :func:`posedyn_cli.config.section`, so a missing or unknown key
is a ConfigError naming the file and the dotted key. Units are SI (m, s, N, rad, kg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from posedyn_cli.interfaces.robot import ToolGeometry
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import CONTROL_PERIOD

Six = tuple[float, float, float, float, float, float]

#: The UR5e's payload, kg (UR5e datasheet).
UR5E_PAYLOAD = 5.0
#: The UR5e's built-in force/torque sensor range: force N, torque N·m (UR5e datasheet).
UR5E_SENSOR_FORCE = 50.0
UR5E_SENSOR_TORQUE = 10.0

_TOOL_OFFSET = Range(
    0, 0.5, "m", "a hand-held tool stack on the flange, well inside the UR5e's 0.85 m reach"
)
_SETTLE = Range(0, 60, "s", "a landing settles in seconds; a minute is the most a demo waits")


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

    timestep: Annotated[
        float, Range(1e-4, 1e-2, "s", "what MuJoCo integrates stably for this arm and tool")
    ]
    control_period: Annotated[float, CONTROL_PERIOD]
    kp: Annotated[
        Six,
        Range(0, 1e6, "N·m/rad", "a stiff joint servo; UR5e joints hold 150 N·m", min_open=True),
    ]
    kv: Annotated[
        Six, Range(0, 1e5, "N·m·s/rad", "joint servo damping (MuJoCo integrates it implicitly)")
    ]
    noise_force: Annotated[
        float, Range(0, UR5E_SENSOR_FORCE, "N", "below the UR5e sensor's 50 N range")
    ]
    noise_torque: Annotated[
        float, Range(0, UR5E_SENSOR_TORQUE, "N·m", "below the UR5e sensor's 10 N·m range")
    ]
    friction: Annotated[
        float, Range(0, 2, "1", "dry sliding friction of a tool on a mold lies below ~1.5")
    ]
    solref: tuple[
        Annotated[
            float,
            Range(0, 1, "s", "MuJoCo contact time constant; a second is no contact", min_open=True),
        ],
        Annotated[float, Range(0, 10, "1", "MuJoCo contact damping ratio", min_open=True)],
    ]
    solimp: tuple[
        Annotated[float, Range(0, 1, "1", "MuJoCo impedance d0", min_open=True, max_open=True)],
        Annotated[float, Range(0, 1, "1", "MuJoCo impedance dwidth", min_open=True, max_open=True)],
        Annotated[
            float, Range(0, 0.1, "m", "the contact's soft onset, a tip's size", min_open=True)
        ],
    ]
    hfield_cell: Annotated[
        float,
        Range(
            1e-3,
            0.05,
            "m",
            "1 mm samples a 1.7 m square (the UR5e's reach both ways) to 2.9 M heights",
        ),
    ]
    tip_radius: Annotated[float, Range(1e-3, 0.05, "m", "a rounded tool tip, 1 mm to 5 cm")]
    inner_sensor: Annotated[float, _TOOL_OFFSET]
    handle: Annotated[float, _TOOL_OFFSET]
    outer_sensor: Annotated[float, _TOOL_OFFSET]
    tip: Annotated[float, _TOOL_OFFSET]
    handle_mass: Annotated[
        float, Range(0.01, UR5E_PAYLOAD, "kg", "10 g up to the UR5e's 5 kg payload")
    ]
    tool_mass: Annotated[
        float, Range(0.01, UR5E_PAYLOAD, "kg", "10 g up to the UR5e's 5 kg payload")
    ]
    pad_stiffness: Annotated[
        float,
        Range(1, 1e6, "N/m", "a soft pad to a near-rigid tool (init-pipeline's is 5e4 N/m)"),
    ]
    pad_damping: Annotated[float, Range(0, 1e4, "N·s/m", "the pad's damper")]
    pad_travel: Annotated[
        float, Range(0, 0.05, "m", "a compliant pad's stroke, up to 5 cm", min_open=True)
    ]
    pad_mass: Annotated[float, Range(1e-3, UR5E_PAYLOAD, "kg", "1 g up to the UR5e's 5 kg payload")]
    max_contact_force: Annotated[
        float,
        Range(
            0,
            180,
            "N",
            "the cell's 150 N·m shoulder and elbow press 176 N at the UR5e's 0.85 m reach",
            min_open=True,
        ),
    ]
    ik_damping: Annotated[
        float, Range(0, 1, "m", "DLS damping; 1 m swamps a 0.85 m arm's Jacobian", min_open=True)
    ]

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
        if self.handle_mass + self.tool_mass + self.pad_mass > UR5E_PAYLOAD:
            raise ValueError(
                "handle_mass + tool_mass + pad_mass must be at most the UR5e's 5 kg payload"
            )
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

    stiffness: Annotated[
        float,
        Range(
            0, 1e4, "N/m", "a human arm: 0.2-1 kN/m relaxed, a few kN/m braced (Mussa-Ivaldi 1985)"
        ),
    ]
    damping: Annotated[
        float, Range(0, 500, "N·s/m", "a human arm's viscosity is 5-30 N·s/m (Tsuji 1995)")
    ]
    rot_stiffness: Annotated[float, Range(0, 200, "N·m/rad", "a hand's wrist stiffness")]
    rot_damping: Annotated[float, Range(0, 50, "N·m·s/rad", "a hand's wrist damping")]
    axial_damping: Annotated[float, Range(0, 500, "N·s/m", "as the translational damping")]
    max_force: Annotated[float, Range(0, 200, "N", "a hand's push or pull on a handle")]
    tremor_amplitude: Annotated[
        float, Range(0, 0.01, "m", "physiological tremor is well below 1 mm; 1 cm is pathological")
    ]
    tremor_frequency: Annotated[float, Range(0, 30, "Hz", "physiological tremor lies at 8-12 Hz")]
    speed_variation: Annotated[
        float, Range(0, 0.5, "1", "a relative RMS: the stroke must keep moving", max_open=True)
    ]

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
    turn_acceleration : float
        The hand's largest sideways acceleration in a turn, m/s²: it slows to
        ``sqrt(turn_acceleration · radius)`` in a turn of that radius, braking and
        speeding up again at the same rate, as a person does at the reversals of a
        back-and-forth stroke. 0 (default): the hand keeps its speed through turns.
    """

    waypoints: list[
        Annotated[
            tuple[float, float],
            Range(-1.7, 1.7, "m", "within twice the UR5e's 0.85 m reach of the mold origin"),
        ]
    ]
    speed: Annotated[
        float,
        Range(
            1e-3, 1, "m/s", "up to the UR5e's 1 m/s TCP speed; below 1 mm/s a stroke runs for hours"
        ),
    ]
    press_force: Annotated[
        float, Range(0, UR5E_SENSOR_FORCE, "N", "the UR5e sensor's 50 N range", min_open=True)
    ]
    settle_time: Annotated[float, _SETTLE]
    start_height: Annotated[float, Range(0, 0.1, "m", "start near the surface: a fall tunnels")]
    edge_margin: Annotated[float, Range(0, 0.5, "m", "a margin inside a mold within reach")]
    turn_acceleration: Annotated[
        float, Range(0, 10, "m/s^2", "a hand's acceleration, about 1 g at most; 0: off")
    ] = 0.0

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

    force_knots: list[
        tuple[
            Annotated[float, Range(0, 1, "1", "a fraction of the reference's duration")],
            Annotated[
                float,
                Range(0, UR5E_SENSOR_FORCE, "N", "the UR5e sensor's 50 N range", min_open=True),
            ],
        ]
    ]
    jitter: Annotated[
        float, Range(0, UR5E_SENSOR_FORCE, "N", "an RMS below the UR5e sensor's 50 N range")
    ]
    jitter_frequency: Annotated[
        float, Range(0, 50, "Hz", "a hand's force varies below ~10 Hz", min_open=True)
    ]
    settle_time: Annotated[float, _SETTLE]
    start_gap: Annotated[float, Range(0, 0.1, "m", "start near the reference: a fall tunnels")]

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
