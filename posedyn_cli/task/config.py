"""The pipeline tables of ``reproduce``: ``[reproduce]``, ``[control.admittance_c]``,
``[control.interaction]``, ``[supervisor]`` and ``[scenarios.<name>]``.

Units are SI (m, s, N). Every table is read with :func:`posedyn_cli.config.section`, so a
missing, unknown or mistyped key is a ConfigError naming the file and the dotted key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Annotated

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.control.admittance import DAMPING6, MASS6, AdmittanceParams
from posedyn_cli.control.force_admittance import AdmittanceCParams
from posedyn_cli.control.supervisor import SupervisorParams
from posedyn_cli.errors import ConfigError
from posedyn_cli.learning.settings import DEFAULT_MAX_ANGULAR_SPEED, DEFAULT_MAX_LINEAR_SPEED
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import CONTROL_PERIOD

#: The planner-input policies of ``[reproduce] planner_input`` (:class:`ReproduceConfig`).
PLANNER_INPUTS = ("measured", "force-compensated", "force-controlled")

Six = tuple[float, float, float, float, float, float]
Three = tuple[float, float, float]

_SCALE = Range(0, 1, "1", "a relative spread below 100 %", max_open=True)
_LINEAR_SPEED = Range(0, 1, "m/s", "the UR5e's TCP speed is at most 1 m/s", min_open=True)
_ANGULAR_SPEED = Range(
    0, math.pi, "rad/s", "the UR5e's joints turn at most 180 deg/s", min_open=True
)
_SETTLE = Range(0, 60, "s", "an arm comes to rest in seconds")


@dataclass(frozen=True)
class VariationConfig:
    """Seeded variations of ``--repeats`` (``[reproduce.variations]``).

    Attributes
    ----------
    noise_scale : float
        Sensor-noise σ drawn uniformly in ``[1 − s, 1 + s]`` × the ``[cell]`` value.
    friction_scale : float
        Friction coefficient drawn in ``[1 − s, 1 + s]`` × the ``[cell]`` value.
    timing_jitter : float
        Each interaction's grab time shifted uniformly by ``± timing_jitter`` s.
    pull_scale : float
        Each interaction's hand displacement scaled in ``[1 − s, 1 + s]``.
    """

    noise_scale: Annotated[float, _SCALE] = 0.3
    friction_scale: Annotated[float, _SCALE] = 0.1
    timing_jitter: Annotated[float, Range(0, 10, "s", "a grab a few seconds early or late")] = 0.5
    pull_scale: Annotated[float, _SCALE] = 0.15

    def __post_init__(self) -> None:
        for name in ("noise_scale", "friction_scale", "pull_scale"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1)")
        if not self.timing_jitter >= 0:
            raise ValueError("timing_jitter must be >= 0")


@dataclass(frozen=True)
class ReproduceConfig:
    """The ``[reproduce]`` table.

    Attributes
    ----------
    control_period : float or None
        The older place of the run's control period, s: a pipeline has one,
        ``[cell].control_period`` (no key here, the default); a value here is accepted only
        when it is the same (:func:`posedyn_cli.task.setup.run_period`).
        ``--control-period`` runs at another.
    max_linear_speed, max_angular_speed : float
        Caps on the commanded twist of both motion controllers, m/s and rad/s.
    planner_max_linear_speed, planner_max_angular_speed : float
        Speed caps passed to the DS planner, m/s and rad/s.
    planner_max_rate : float
        Bound on the DS's feedback rate passed to the planner, 1/s (0: none; see
        ``PoseDSPlanner``'s ``max_rate``).
    normal_axis : {"shared", "force"}
        The older spelling of ``planner_input = "force-controlled"``: ``"force"`` is that
        policy (and is refused beside ``planner_input = "force-compensated"``).
    planner_approach_speed : float
        With ``planner_input = "force-controlled"``: cap on the planner's speed towards
        the surface outside execution, m/s (inf: none).
    command_base : {"commanded", "measured"}
        Pose each command increment is added to: the previous command (default) or the
        measured pose as eqs. 15/18 print it (see :mod:`posedyn_cli.control.episode`).
    rebase_distance : float
        With ``"commanded"``: re-base on the measured pose beyond this drift, m.
    planner_speed_caps : bool
        Hand ``planner_max_*_speed`` to the DS, the DMP and the offline playback (not in
        the paper; ``false``: the planners are not capped).
    controller_speed_caps : bool
        Cap the commanded twist at ``max_*_speed`` and admittance C's correction at
        ``[control.admittance_c] max_speed`` (not in the paper; ``false``: no caps).
    resume_gate : float or None
        The DS's resume gate d0, m, overriding the model's (0: off, the paper's DS); no key:
        the model's own (``fit --resume-gate``).
    offline_playback : {"reference", "feed-forward", "printed"}
        The offline baseline (:mod:`posedyn_cli.learning.playback`): the demo as a
        time-indexed reference with pose feedback on the measured pose (the project's
        form), its velocities alone, or (``"printed"``, the paper's offline experiment) the
        reference of a classic admittance loop: the demo pose plus the admittance
        corrections is commanded, without eq. 15 and without a feedback gain.
    offline_feedback_gain : float
        Gain of the reference playback's pose feedback, 1/s.
    force_lookup : {"planner", "nearest"}
        Where eq. 13 looks the demo force up for the DS and the DMP: at the planner's own
        demo index (``"planner"``: the DS's latent line parameter, the DMP's phase) or at
        the demo sample nearest the current position (``"nearest"``, as eq. 13 prints
        it; :mod:`posedyn_cli.learning.nearest_force`). The offline playback matches the
        demo one to one by time either way (§2.3).
    planner_input : {"measured", "force-compensated", "force-controlled"}
        The one policy for the tool axis z_E in contact, i.e. which pose the planner is
        stepped from and who moves the tool along z_E: ``"measured"`` (default) — the
        measured pose, and planner + admittance C share the axis as eq. 14 prints it;
        ``"force-compensated"`` — the measured pose less the force controller's
        correction along the tool axis (for a demo recorded with another tool than the
        cell's; :func:`posedyn_cli.control.episode.planner_pose`); ``"force-controlled"``
        — admittance C alone moves the tool along z_E and the planner runs on a virtual
        position there (hybrid force/position selection,
        :class:`posedyn_cli.control.motion.NormalAxis`).
    duration_factor, duration_margin : float
        A run ends as incomplete (its time limit) when not done within
        ``duration_factor`` × the demo duration + the scenario's interaction time +
        ``duration_margin`` s.
    variations : VariationConfig
        What ``--repeats`` varies.
    """

    control_period: Annotated[float | None, CONTROL_PERIOD] = None
    max_linear_speed: Annotated[float, _LINEAR_SPEED] = 0.25
    max_angular_speed: Annotated[float, _ANGULAR_SPEED] = 1.0
    planner_max_linear_speed: Annotated[float, _LINEAR_SPEED] = DEFAULT_MAX_LINEAR_SPEED
    planner_max_angular_speed: Annotated[float, _ANGULAR_SPEED] = DEFAULT_MAX_ANGULAR_SPEED
    planner_max_rate: Annotated[
        float, Range(0, 1e4, "1/s", "0: none; far above the 500 Hz of a UR e-series")
    ] = 0.0
    normal_axis: str = "shared"
    # no key: no cap (inf); a written cap is the UR5e's
    planner_approach_speed: Annotated[float, _LINEAR_SPEED] = math.inf
    command_base: str = "commanded"
    rebase_distance: Annotated[
        float, Range(0, 0.1, "m", "a drift of mm; 10 cm is a lost arm", min_open=True)
    ] = 0.005
    planner_speed_caps: bool = True
    controller_speed_caps: bool = True
    resume_gate: Annotated[float | None, Range(0, 0.1, "m", "the DS's gate d0 is mm (0: off)")] = (
        None
    )
    offline_playback: str = "reference"
    offline_feedback_gain: Annotated[
        float, Range(0, 1e3, "1/s", "a pose feedback well above a 500 Hz loop's rate oscillates")
    ] = 5.0
    planner_input: str = "measured"
    force_lookup: str = "planner"
    duration_factor: Annotated[
        float, Range(0, 100, "1", "a run may take up to 100 times the demo", min_open=True)
    ] = 3.0
    duration_margin: Annotated[float, Range(0, 3600, "s", "an hour on top of the demo")] = 20.0
    variations: VariationConfig = field(default_factory=VariationConfig)

    def __post_init__(self) -> None:
        if self.control_period is not None and not self.control_period > 0:
            raise ValueError("control_period must be > 0")
        for name in (
            "max_linear_speed",
            "max_angular_speed",
            "planner_max_linear_speed",
            "planner_max_angular_speed",
            "duration_factor",
        ):
            # a cap of inf would silently turn the speed limit off
            if not 0 < getattr(self, name) < math.inf:
                raise ValueError(f"{name} must be a finite number > 0")
        if not (0 <= self.planner_max_rate < math.inf):
            raise ValueError("planner_max_rate must be a finite number >= 0")
        if self.normal_axis not in ("shared", "force"):
            raise ValueError("normal_axis must be 'shared' or 'force'")
        if not self.planner_approach_speed > 0:
            raise ValueError("planner_approach_speed must be > 0")
        if self.command_base not in ("commanded", "measured"):
            raise ValueError("command_base must be 'commanded' or 'measured'")
        if not self.rebase_distance > 0:
            raise ValueError("rebase_distance must be > 0")
        if self.resume_gate is not None and not 0 <= self.resume_gate < math.inf:
            raise ValueError("resume_gate must be a finite number >= 0 (m; 0 = off)")
        if self.offline_playback not in ("reference", "feed-forward", "printed"):
            raise ValueError("offline_playback must be 'reference', 'feed-forward' or 'printed'")
        if not 0 <= self.offline_feedback_gain < math.inf:
            raise ValueError("offline_feedback_gain must be a finite number >= 0")
        if self.force_lookup not in ("planner", "nearest"):
            raise ValueError("force_lookup must be 'planner' or 'nearest'")
        if self.planner_input not in PLANNER_INPUTS:
            raise ValueError(
                "planner_input must be one of " + ", ".join(f"'{p}'" for p in PLANNER_INPUTS)
            )
        if self.normal_axis == "force":
            if self.planner_input == "force-compensated":
                raise ValueError(
                    "planner_input = 'force-compensated' and normal_axis = 'force' both "
                    "shift the planner's input along the tool axis (the supervisor would "
                    "read one pose, the planner another): give one policy, planner_input "
                    "= 'force-compensated' or planner_input = 'force-controlled' (which "
                    "normal_axis = 'force' spells in older pipelines)"
                )
            object.__setattr__(self, "planner_input", "force-controlled")
        elif self.planner_input == "force-controlled":
            object.__setattr__(self, "normal_axis", "force")
        if not self.duration_margin >= 0:
            raise ValueError("duration_margin must be >= 0")

    @property
    def episode_input(self) -> str:
        """The control loop's ``planner_input`` (:func:`posedyn_cli.control.episode.run_episode`):
        ``"force-compensated"`` or ``"measured"`` (the force-controlled policy steps the
        planner from its virtual position, which the contact motion gives)."""
        return "force-compensated" if self.planner_input == "force-compensated" else "measured"


@dataclass(frozen=True)
class InteractionParams:
    """The ``[control.interaction]`` table: admittance A during subtask 3 (eq. 18).

    Attributes
    ----------
    mass : 6 floats
        kg, kg·m² (paper diag(0.8, 0.8, 0.8, 0.1, 0.1, 0.1)).
    damping : 6 floats
        N·s/m, N·m·s/rad (paper 0.4 on every axis).
    dmp_mass, dmp_damping : 6 floats or None
        Admittance A of the DMP runs, if it differs (paper §3.2, the DMP interaction
        experiment: M = diag(0.4, 0.4, 0.4, 0.04, 0.04, 0.04), B = 0.4); no key: the same
        as ``mass``/``damping``.
    deadband_force, deadband_torque : float
        Dead band on the operator's wrench before admittance A, N and N·m (0: none; see
        ``InteractionMotion.deadband``).
    """

    mass: Annotated[Six, MASS6] = (0.8, 0.8, 0.8, 0.1, 0.1, 0.1)
    damping: Annotated[Six, DAMPING6] = (0.4, 0.4, 0.4, 0.4, 0.4, 0.4)
    dmp_mass: Annotated[Six | None, MASS6] = None
    dmp_damping: Annotated[Six | None, DAMPING6] = None
    deadband_force: Annotated[
        float, Range(0, 50, "N", "within the UR5e sensor's 50 N range; 0: none")
    ] = 0.0
    deadband_torque: Annotated[
        float, Range(0, 10, "N·m", "within the UR5e sensor's 10 N·m range; 0: none")
    ] = 0.0

    def __post_init__(self) -> None:
        AdmittanceParams(self.mass, self.damping)
        self.admittance_for(own_gains=True)
        if not (0 <= self.deadband_force < math.inf and 0 <= self.deadband_torque < math.inf):
            raise ValueError("deadband_force and deadband_torque must be finite and >= 0")

    @property
    def admittance(self) -> AdmittanceParams:
        """As controller-A parameters."""
        return AdmittanceParams(self.mass, self.damping)

    def admittance_for(self, own_gains: bool) -> AdmittanceParams:
        """Controller-A parameters of a planner's runs: ``dmp_mass``/``dmp_damping`` (where
        given) for a planner with its own interaction gains
        (:attr:`~posedyn_cli.planners.method.PlannerMethod.own_interaction_gains`, the
        DMP's), ``mass``/``damping`` otherwise."""
        if not own_gains:
            return self.admittance
        return AdmittanceParams(
            self.mass if self.dmp_mass is None else self.dmp_mass,
            self.damping if self.dmp_damping is None else self.dmp_damping,
        )


@dataclass(frozen=True)
class InteractionSpec:
    """One operator interaction of a scenario: grab, pull, hold, release.

    Attributes
    ----------
    at : float
        When the hand grabs the handle after the run's start: a fraction of the demo
        duration, or seconds when the scenario's ``grab_times`` is ``"s"``.
    pull : 3 floats
        Where the hand takes the handle, m: a displacement from the grip point at the grab,
        in the tool axes at that moment (−z is off the mold, y along the motion).
    pull_time : float
        Time to move the hand over ``pull`` (smooth start and stop), s.
    hold_time : float
        Time the hand then holds still before it lets go, s.
    """

    at: Annotated[
        float,
        Range(
            0,
            100,
            "1 or s",
            "a fraction of the demo's duration (a run is at most 100 x it); "
            "seconds with the scenario's grab_times = 's'",
        ),
    ]
    pull: Annotated[Three, Range(-0.85, 0.85, "m", "a hand's pull within the UR5e's 0.85 m reach")]
    pull_time: Annotated[
        float, Range(0, 60, "s", "a hand's pull takes about a second", min_open=True)
    ] = 1.0
    hold_time: Annotated[
        float, Range(0, 600, "s", "seconds, or fractions of the demo's duration")
    ] = 3.0

    def __post_init__(self) -> None:
        if not self.at >= 0:
            raise ValueError("at must be >= 0")
        if not (self.pull_time > 0 and self.hold_time >= 0):
            raise ValueError("pull_time must be > 0 and hold_time >= 0")

    @property
    def duration(self) -> float:
        """Total time the hand is on the handle, s."""
        return self.pull_time + self.hold_time


@dataclass(frozen=True)
class ScenarioConfig:
    """A ``[scenarios.<name>]`` table.

    Attributes
    ----------
    start_offset : float
        Start this far back from the demo's first pose along the tool axis (−z_E), m;
        0 (with no ``start_shift``/``start_rotation``) starts in contact at the demo start
        (subtask 2), anything else in free space (subtask 1).
    start_shift : 3 floats
        A further shift of the start in the tool axes of the demo's first pose, m (x, y
        lateral; as in the paper's free-space start, Fig. 7).
    start_rotation : 3 floats
        A rotation of the start orientation, rotation vector in the tool axes, rad.
    settle_time : float
        Time the arm holds the start pose before the run starts (not recorded), s: a
        real arm would be at rest there, in contact or not.
    interactions : list of InteractionSpec
        The operator's interactions (``[[scenarios.<name>.interactions]]``), in time order.
    hold_times : {"s", "demo"}
        Unit of every interaction's ``hold_time``: seconds, or fractions of the demo's
        duration (holds scaled to the demo as the paper's, §3.2); ``pull_time`` is always
        in seconds (a hand's pull does not get faster on a shorter demo).
    grab_times : {"demo", "s"}
        Unit of every interaction's ``at``: fractions of the demo's duration (the
        default), or seconds after the run's start (the paper's t1, t4 of Figs. 14–17,
        for a demo of the paper's duration).
    description : str
        One line for reports.
    """

    start_offset: Annotated[
        float, Range(0, 0.5, "m", "a start within the UR5e's reach of the demo's first pose")
    ] = 0.0
    start_shift: Annotated[
        Three, Range(-0.5, 0.5, "m", "a start within the UR5e's reach of the demo's first pose")
    ] = (0.0, 0.0, 0.0)
    start_rotation: Annotated[
        Three, Range(-math.pi, math.pi, "rad", "a turn of at most pi about each axis")
    ] = (0.0, 0.0, 0.0)
    settle_time: Annotated[float, _SETTLE] = 0.5
    interactions: list[InteractionSpec] = field(default_factory=list)
    hold_times: str = "s"
    grab_times: str = "demo"
    description: str = ""

    @property
    def in_contact(self) -> bool:
        """Whether the run starts at the demo's first pose (in contact if the demo was;
        the subtask the run starts in is chosen from the measured force,
        :func:`posedyn_cli.control.supervisor.initial_subtask`)."""
        return self.start_offset == 0 and not any(self.start_shift) and not any(self.start_rotation)

    def interactions_for(self, duration: float) -> list[InteractionSpec]:
        """The interactions for a demo duration (s): ``hold_time`` in seconds, ``at`` a
        fraction of ``duration`` (a grab given in seconds becomes ``at / duration``)."""
        specs = list(self.interactions)
        if self.grab_times == "s":
            specs = [replace(i, at=i.at / duration) for i in specs]
        if self.hold_times == "s":
            return specs
        return [InteractionSpec(i.at, i.pull, i.pull_time, i.hold_time * duration) for i in specs]

    def __post_init__(self) -> None:
        if not self.start_offset >= 0:
            raise ValueError("start_offset must be >= 0")
        if self.hold_times not in ("s", "demo"):
            raise ValueError("hold_times must be 's' or 'demo'")
        if self.grab_times not in ("s", "demo"):
            raise ValueError("grab_times must be 's' or 'demo'")
        if not all(math.isfinite(v) for v in (*self.start_shift, *self.start_rotation)):
            raise ValueError("start_shift and start_rotation must be finite")
        if not self.settle_time >= 0:
            raise ValueError("settle_time must be >= 0")
        ats = [i.at for i in self.interactions]
        if any(b <= a for a, b in zip(ats, ats[1:], strict=False)):
            raise ValueError("interactions must be in increasing order of 'at'")


@dataclass(frozen=True)
class ReproduceSettings:
    """Everything ``reproduce`` reads from the pipeline file besides the cell."""

    reproduce: ReproduceConfig
    admittance_c: AdmittanceCParams
    interaction: InteractionParams
    supervisor: SupervisorParams
    scenario: ScenarioConfig
    scenario_name: str


def scenario_names(pipeline: PipelineFile) -> list[str]:
    """Names of the ``[scenarios.*]`` tables."""
    table = pipeline.data.get("scenarios", {})
    return sorted(table) if isinstance(table, dict) else []


def load_reproduce_settings(pipeline: PipelineFile, scenario: str) -> ReproduceSettings:
    """Read the reproduce tables and one scenario.

    Raises
    ------
    ConfigError
        A table or key is missing or invalid, or there is no such scenario.
    """
    names = scenario_names(pipeline)
    if scenario not in names:
        known = ", ".join(names) if names else "none"
        raise ConfigError(f"no scenario [scenarios.{scenario}] (defined: {known})", pipeline.path)
    return ReproduceSettings(
        reproduce=section(pipeline, "reproduce", ReproduceConfig),
        admittance_c=section(pipeline, "control.admittance_c", AdmittanceCParams),
        interaction=section(pipeline, "control.interaction", InteractionParams),
        supervisor=section(pipeline, "supervisor", SupervisorParams),
        scenario=section(pipeline, f"scenarios.{scenario}", ScenarioConfig),
        scenario_name=scenario,
    )
