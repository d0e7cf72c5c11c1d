"""The ``[realism]`` tables: what makes the simulated cell behave like a real UR5e cell.

A pipeline without a ``[realism]`` table runs the ideal cell (:class:`~posedyn_cli.sim.cell.Cell`)
unchanged. With one, :func:`posedyn_cli.sim.setup.cell_for_run` builds a
:class:`~posedyn_cli.sim.real_cell.RealisticCell` from these sub-tables:

* ``[realism.servo]`` — the UR's ``servoJ``/``servoL`` command model (:mod:`posedyn_cli.sim.servo`);
* ``[realism.sensor_in]``, ``[realism.sensor_out]`` — force/torque sensor models for S_in
  and S_out (:mod:`posedyn_cli.sim.ft_sensor`);
* ``[realism.calibration]`` — mold-pose, TCP and surface errors
  (:mod:`posedyn_cli.sim.calibration`);
* ``[realism.operator]`` — the human-like hand's reaction time and the pull directions
  drawn per repeat (applied by ``reproduce``'s hand script).

Units are SI (m, s, N, N·m, rad) unless a key says otherwise (``_deg``, ``_hz``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

from posedyn_cli.ranges import Range

Three = tuple[float, float, float]

_FORCE_NOISE = Range(0, 50, "N", "below the UR5e built-in sensor's 50 N range")
_TORQUE_NOISE = Range(0, 10, "N·m", "below the UR5e built-in sensor's 10 N·m range")
_FORCE_DRIFT = Range(0, 50, "N/√s", "an offset walk of at most the 50 N range per √s")
_TORQUE_DRIFT = Range(0, 10, "N·m/√s", "an offset walk of at most the 10 N·m range per √s")
_SENSOR_RANGE = Range(
    0,
    1e6,
    "N",
    "1e6: an ideal sensor that does not saturate; real ones: 50 N (UR5e) to a few kN",
    min_open=True,
)
_TORQUE_RANGE = Range(
    0,
    1e6,
    "N·m",
    "1e6: an ideal sensor that does not saturate; real ones: 5 N·m (ATI Mini45) up",
    min_open=True,
)
_CALIBRATION = Range(0, 0.02, "m", "a registration or TCP error of at most 2 cm (one sigma)")


def _finite_nonneg(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if not 0 <= v < math.inf:
            raise ValueError(f"{name} must be a finite number >= 0")


@dataclass(frozen=True)
class ServoConfig:
    """The UR command model (``[realism.servo]``).

    Attributes
    ----------
    mode : {"servoj", "servol", "ideal"}
        ``servoj``: the commanded tool pose is turned into joint targets by the cell's IK
        and each is sent as ``servoJ``; ``servol``: the pose itself is the target and
        the filter runs in Cartesian space (IK every controller period); ``ideal``: the
        cell's own ramped joint targets (no UR model; latency still applies).
    lookahead_time : float
        ``servoJ``/``servoL`` ``lookahead_time``, s (ur_rtde: range 0.03 … 0.2).
    gain : float
        ``servoJ``/``servoL`` ``gain`` (ur_rtde: range 100 … 2000).
    servo_period : float
        Period of the UR controller, s (e-series 0.002); a whole multiple of the
        physics step.
    latency_periods : int
        Transport latency of RTDE in servo periods (a command takes effect this many
        periods after it was sent).
    compute_delay : float
        Time between reading the state and sending the command computed from it, s (the
        planner's compute time; the paper's took 0.019 s of its 0.02 s period).
    joint_integral_time : float
        Integral time ``T_i`` of the joint position servos, s (0: none, the cell's PD
        servos alone). The cell's joints are PD position servos, which a steady load
        deflects (the tip's contact force bends the arm off its set-point by ``τ / k_p``);
        a UR's joint position control holds its repeatability of ±0.03 mm under payload
        (UR5e datasheet), i.e. it integrates that error away. With ``T_i > 0`` each servo's
        set-point gets ``(1/T_i) ∫ (q_ref − q) dt``: a PID whose integral gain is
        ``k_p / T_i`` (modes ``servoj`` and ``servol``; ``ideal`` keeps the PD servos).
    """

    mode: str = "servoj"
    lookahead_time: Annotated[float, Range(0.03, 0.2, "s", "ur_rtde's servoJ range")] = 0.1
    gain: Annotated[float, Range(100, 2000, "1", "ur_rtde's servoJ range")] = 300.0
    servo_period: Annotated[float, Range(1e-4, 0.1, "s", "UR e-series 0.002 s, CB3 0.008 s")] = (
        0.002
    )
    latency_periods: Annotated[
        int,
        Range(0, 1000, "1", "RTDE: one or two periods; 1000 to study long delays", integer=True),
    ] = 1
    compute_delay: Annotated[
        float, Range(0, 1, "s", "a planner step's compute time (the paper's: 0.019 s)")
    ] = 0.0
    joint_integral_time: Annotated[
        float,
        Range(0, 100, "s", "0: PD servos; a PID's T_i is a few times its T_d = kv/kp (0.025 s)"),
    ] = 0.0

    def __post_init__(self) -> None:
        if self.mode not in ("servoj", "servol", "ideal"):
            raise ValueError("mode must be 'servoj', 'servol' or 'ideal'")
        if not 0.03 <= self.lookahead_time <= 0.2:
            raise ValueError("lookahead_time must be in [0.03, 0.2] s (ur_rtde's range)")
        if not 100 <= self.gain <= 2000:
            raise ValueError("gain must be in [100, 2000] (ur_rtde's range)")
        if not 0 < self.servo_period < math.inf:
            raise ValueError("servo_period must be a finite number > 0")
        if not 0 <= self.latency_periods <= 1000:
            raise ValueError("latency_periods must be in [0, 1000]")
        if not 0 <= self.compute_delay <= 1.0:
            raise ValueError("compute_delay must be in [0, 1] s")
        if not 0 <= self.joint_integral_time <= 100.0:
            raise ValueError("joint_integral_time must be in [0, 100] s")


@dataclass(frozen=True)
class SensorConfig:
    """A six-axis force/torque sensor (``[realism.sensor_in]`` / ``[realism.sensor_out]``).

    Attributes
    ----------
    name : str
        A label for reports (e.g. ``"UR5e built-in"``).
    force_noise, torque_noise : float
        Standard deviation of the reading's noise, N and N·m (of the output the user
        reads, i.e. after the sensor's own filter).
    force_bias, torque_bias : float
        The sensor's offset at switch-on is drawn uniformly in ``±bias`` per axis, N and
        N·m; :meth:`~posedyn_cli.sim.ft_sensor.FtSensor.zero` removes it.
    force_drift, torque_drift : float
        Random-walk intensity of the offset, N/√s and N·m/√s: after ``T`` s without
        zeroing the offset has moved by ``drift · √T`` (one standard deviation per axis).
    cutoff_hz : float
        Cut-off of the sensor's first-order low-pass, Hz (0: no filter).
    force_range, torque_range : float
        Readings saturate at ``±range`` per axis, N and N·m.
    """

    name: str = "ideal"
    force_noise: Annotated[float, _FORCE_NOISE] = 0.0
    torque_noise: Annotated[float, _TORQUE_NOISE] = 0.0
    force_bias: Annotated[float, _FORCE_NOISE] = 0.0
    torque_bias: Annotated[float, _TORQUE_NOISE] = 0.0
    force_drift: Annotated[float, _FORCE_DRIFT] = 0.0
    torque_drift: Annotated[float, _TORQUE_DRIFT] = 0.0
    cutoff_hz: Annotated[
        float, Range(0, 1e4, "Hz", "0: no filter; F/T sensors sample at up to ~7 kHz")
    ] = 0.0
    force_range: Annotated[float, _SENSOR_RANGE] = 1e6
    torque_range: Annotated[float, _TORQUE_RANGE] = 1e6

    def __post_init__(self) -> None:
        _finite_nonneg(
            self,
            (
                "force_noise",
                "torque_noise",
                "force_bias",
                "torque_bias",
                "force_drift",
                "torque_drift",
                "cutoff_hz",
            ),
        )
        if not (0 < self.force_range < math.inf and 0 < self.torque_range < math.inf):
            raise ValueError("force_range and torque_range must be finite and > 0")


@dataclass(frozen=True)
class CalibrationConfig:
    """Calibration errors of the cell (``[realism.calibration]``), drawn from the run's seed.

    Every value is one standard deviation per axis of a zero-mean Gaussian, except the
    surface deviation, an RMS height.

    Attributes
    ----------
    mold_position : float
        Error of the mold's registered position, m (per axis of {B}).
    mold_rotation_deg : float
        Error of its registered orientation, degrees (per axis, about the mold's centre).
    tcp_position : float
        Error of the calibrated TCP, m (per axis of the flange frame): the real tip is
        there, the robot believes it at the nominal offset.
    surface_rms : float
        RMS height of the smooth deviation of the real surface from the STL, m.
    surface_wavelength : float
        Shortest wavelength of that deviation, m (a sum of random plane waves with
        wavelengths between this and four times it).
    """

    mold_position: Annotated[float, _CALIBRATION] = 0.0
    mold_rotation_deg: Annotated[
        float, Range(0, 5, "deg", "a registration error of at most 5 degrees (one sigma)")
    ] = 0.0
    tcp_position: Annotated[float, _CALIBRATION] = 0.0
    surface_rms: Annotated[float, Range(0, 0.01, "m", "a laid-up mold within 1 cm of its CAD")] = (
        0.0
    )
    surface_wavelength: Annotated[
        float, Range(0.01, 10, "m", "1 cm up to far beyond the mold (a tilt)")
    ] = 0.1

    def __post_init__(self) -> None:
        _finite_nonneg(self, ("mold_position", "mold_rotation_deg", "tcp_position", "surface_rms"))
        if not (self.mold_position <= 0.02 and self.tcp_position <= 0.02):
            raise ValueError("mold_position and tcp_position must be <= 0.02 m")
        if not self.mold_rotation_deg <= 5.0:
            raise ValueError("mold_rotation_deg must be <= 5")
        if not self.surface_rms <= 0.01:
            raise ValueError("surface_rms must be <= 0.01 m")
        if not 0.01 <= self.surface_wavelength < math.inf:
            raise ValueError("surface_wavelength must be a finite number >= 0.01 m")


@dataclass(frozen=True)
class HumanConfig:
    """The human-like operator during reproductions (``[realism.operator]``).

    The arm's impedance is the ``[operator]`` table's stiffness and damping; this table
    adds what a spring-damper lacks.

    Attributes
    ----------
    reaction_time : float
        Time between closing the hand on the handle and starting the pull, and between
        the end of the hold and opening the hand, s: the hand holds where it grabbed
        meanwhile (the tool moves on under it).
    directions_deg : list of float
        Azimuths (degrees, in the tool's xy plane; 180 = straight back along −y, 0 = ahead
        along +y, ±90 = sideways) from which each interaction's pull direction is drawn
        per repeat; the pull's lift (−z) and its tangential length are kept. Empty: pull
        as the scenario says.
    touch_off_speed : float
        Before a run that starts "in contact" (``start_offset = 0``) at the demo's first
        pose, the operator jogs the tool along its axis at this speed (m/s) until S_out
        reads the supervisor's ``contact_force`` (a guarded move), and the run starts
        from there: on a mold that moved since the demo was recorded, the demo's first
        pose is above or inside the real surface. 0: start at the first pose as it is.
    """

    reaction_time: Annotated[float, Range(0, 2, "s", "human reaction times are 0.15-0.25 s")] = 0.0
    directions_deg: list[
        Annotated[float, Range(-360, 360, "deg", "an azimuth, one turn either way")]
    ] = field(default_factory=list)
    touch_off_speed: Annotated[
        float, Range(0, 0.05, "m/s", "a guarded jog onto the mold; 0: none")
    ] = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.reaction_time <= 2.0:
            raise ValueError("reaction_time must be in [0, 2] s")
        if not 0 <= self.touch_off_speed <= 0.05:
            raise ValueError("touch_off_speed must be in [0, 0.05] m/s")
        if not all(-360 <= d <= 360 for d in self.directions_deg):
            raise ValueError("directions_deg must be in [-360, 360]")


@dataclass(frozen=True)
class RealismConfig:
    """The ``[realism]`` table and its sub-tables (see the module docstring).

    Attributes
    ----------
    vary_calibration : bool
        Draw the calibration errors from each run's seed (true: every repeat is another
        set-up of the cell) or from ``calibration_seed`` (false: one set-up for all).
    calibration_seed : int
        The seed of the calibration draw when ``vary_calibration`` is false.
    demo_cell : {"realistic", "ideal"}
        The cell ``demo-record`` records the demonstrations in: this realistic one
        (default) or the ideal cell of the ``[cell]`` table (the reproductions still run
        in the realistic one).
    """

    servo: ServoConfig = field(default_factory=ServoConfig)
    sensor_in: SensorConfig = field(default_factory=SensorConfig)
    sensor_out: SensorConfig = field(default_factory=SensorConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    operator: HumanConfig = field(default_factory=HumanConfig)
    vary_calibration: bool = True
    calibration_seed: Annotated[int, Range(0, 2**63 - 1, "1", "a numpy seed", integer=True)] = 0
    demo_cell: str = "realistic"

    def __post_init__(self) -> None:
        if self.demo_cell not in ("realistic", "ideal"):
            raise ValueError("demo_cell must be 'realistic' or 'ideal'")
        if not 0 <= self.calibration_seed < 2**63:
            raise ValueError("calibration_seed must be in [0, 2^63)")
