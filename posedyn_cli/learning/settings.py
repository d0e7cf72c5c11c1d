"""The settings of the learners and their defaults, in one place.

This module imports nothing heavy (no numpy), so the command line can show the defaults in
``--help`` without loading the learners. Every other layer (the ``fit``/``plan`` stages,
the click options, the learners' constructors) takes its default from here; the click
options default to ``None`` and leave the value to these dataclasses.

Every number of the settings declares its physical range here, once
(:class:`~posedyn_cli.ranges.Range` in the field's ``Annotated`` type, or a ``*_RANGE``
constant beside the setting): the dataclasses check it when built, the ``fit`` command's
options take their bounds from it, and a model file's header is checked against it when the
model is read back (:func:`check_header`), so the three cannot drift apart. The limits of
what a model file may hold (K maps, DMP weights, demo samples, the DMP's time scale) are
declared here too, beside the setting that bounds what ``fit`` can write.

The measurements behind the values are in ``docs/decisions.md``.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

from posedyn_cli.ranges import Range, range_of

__all__ = [
    "DEFAULT_MAX_ANGULAR_SPEED",
    "DEFAULT_MAX_LINEAR_SPEED",
    "DEFAULT_RESUME_GATE",
    "DMP_VARIANTS",
    "DONE_ANGLE",
    "GAMMA1_DIVISORS",
    "ORIENTATION_MAPS",
    "DONE_TOLERANCE",
    "DMP_HEADER_RANGES",
    "MAP_COUNT_RANGE",
    "MAX_DEMO_SAMPLES",
    "MIN_DEMO_DURATION",
    "MIN_DEMO_SAMPLES",
    "MAX_DMP_WEIGHTS",
    "MAX_MAPS",
    "PINNING_MAPS",
    "PLAN_RANGES",
    "DSFitTable",
    "DmpSettings",
    "FitSettings",
    "PoseDSSettings",
    "check_header",
    "field_ranges",
]

#: Default linear speed cap of the DS planner, m/s (about twice a layup stroke).
DEFAULT_MAX_LINEAR_SPEED = 0.1
#: Default angular speed cap of the DS planner, rad/s (~29°/s; recovers 45° in ~1.6 s).
DEFAULT_MAX_ANGULAR_SPEED = 0.5
#: A DS rollout is done within this distance of the end point, m (paper §3.1) ...
DONE_TOLERANCE = 0.003
#: ... and within this angle of the end orientation, rad (the paper checks position only;
#: the orientation test keeps a rollout from stopping while the tool is still turning).
DONE_ANGLE = math.radians(1.0)
#: Default resume gate d0, m, of σ = 1/(1 + (d/d0)⁴) (docs/decisions.md, "resume gate").
DEFAULT_RESUME_GATE = 0.004
#: The DMP variants: the paper's seven independent DMPs, or Ude's quaternion DMP.
DMP_VARIANTS = ("joint7", "cartesian")
#: The forms of the orientation maps g1 and g2 (eq. 10): the project's spline of g1 and
#: closed-form g2, or both fitted by the iterative method as the paper prints it (§2.2).
ORIENTATION_MAPS = ("spline", "iterative")
#: The sample count in γ1's latent speed and near-origin radius (eq. 12): the project's N − 1
#: (the latent line's N − 1 spacings), or the paper's N.
GAMMA1_DIVISORS = ("N-1", "N")


#: Most iterative maps of h1 ``fit --maps`` takes (each costs a pass over the demo; the
#: default is 300) ...
MAX_MAPS = 10_000
#: ... plus the maps that pin the start and the end point (``fit_pose_ds``'s ``pin``).
PINNING_MAPS = 2
#: K, the maps a ``model-ds`` file may hold: what ``fit`` can write. A file holding more is
#: refused before it is read (2 M identity maps made a ``plan`` step take 122 ms, not 21 µs).
MAP_COUNT_RANGE = Range(
    0,
    MAX_MAPS + PINNING_MAPS,
    "1",
    f"fit --maps <= {MAX_MAPS:,} plus {PINNING_MAPS} pinning maps",
    integer=True,
)
#: Most DMP basis functions per dimension (the paper's DMP uses 50; the fit's memory grows
#: with their square: 10^5 asked for 74.5 GiB).
MAX_DMP_WEIGHTS = 1000
#: Most demo samples ``fit`` takes, and so the most a model file holds: a 500 Hz recording of
#: 33 min; its model file takes ~176 MB (a 100,000-sample one 17.6 MB, docs/scale.md).
MAX_DEMO_SAMPLES = 1_000_000
#: Fewest demo samples ``fit`` takes (and the importers keep).
MIN_DEMO_SAMPLES = 10
#: Shortest recording the importers keep as a demo, s: a stroke of 30 mm (the shortest,
#: posedyn_cli.learning.recording_kind.MIN_STROKE) at a fast hand's 0.6 m/s.
MIN_DEMO_DURATION = 0.05
#: The demo sample period a model may hold, s: 100 kHz to 1 Hz.
MIN_DT, MAX_DT = 1e-5, 1.0
DT_RANGE = Range(MIN_DT, MAX_DT, "s", "a demo sampled at 100 kHz to 1 Hz")
#: The longest demo ``fit`` takes, s: ``MAX_DEMO_SAMPLES`` samples at the longest period.
DEMO_DURATION_RANGE = Range(
    0.0,
    MAX_DEMO_SAMPLES * MAX_DT,
    "s",
    f"at most {MAX_DEMO_SAMPLES:,} demo samples at most {MAX_DT:g} s apart",
    min_open=True,
)
#: Smoothing parameter of the force spline (weight on the integral of f''^2), s^3: GCV's
#: grid (``smoothing_spline.lam_grid``) ends at a kernel of 2,000 samples, (2000 step)^4 /
#: step, 1.6e13 at the longest period fit takes.
FORCE_LAM_RANGE = Range(
    0.0, 1e14, "s^3", "GCV's grid reaches 1.6e13 (a 2,000-sample kernel 1 s apart)", min_open=True
)


#: The ranges of ``plan``'s options. Positions are in {B}, the robot's base frame.
PLAN_RANGES: dict[str, Range] = {
    "start_position": Range(-1.0, 1.0, "m", "the UR5e reaches 0.85 m from its base, {B}"),
    "push_offset": Range(-0.5, 0.5, "m", "a hand pushes the tool by tens of centimetres"),
    "push_rotation": Range(-math.pi, math.pi, "rad", "a rotation vector of at most a half turn"),
    "push_speed": Range(0.0, 2.0, "m/s", "a human push moves the tool at most ~2 m/s"),
    "push_angular_speed": Range(
        0.0, 2.0 * math.pi, "rad/s", "a human push turns the tool at most one turn a second"
    ),
    "dt": Range(MIN_DT, MAX_DT, "s", "a planning period of 100 kHz to 1 Hz"),
    "max_time": Range(
        0.0, 1e7, "s", "10^7 steps (the rollout cap) at the longest period", min_open=True
    ),
    "max_linear_speed": Range(
        0.0, 1.0, "m/s", "the UR5e's rated tool speed is 1 m/s", min_open=True
    ),
    "max_angular_speed": Range(
        0.0, math.pi, "rad/s", "the UR5e's joints turn at most 180 deg/s", min_open=True
    ),
}

#: a ≥ 1 of the latent DS's ``P = R diag(−1, −a, −a) Rᵀ``.
P_RATIO_RANGE = Range(1.0, 1000.0, "1", "1: isotropic; a cap 50 times the default 20")


@dataclass(frozen=True)
class FitSettings:
    """Settings of the iterative diffeomorphic matching (h1).

    Attributes
    ----------
    n_maps : int
        K, the number of iterative maps (before the pinning maps).
    beta : float
        Step factor in (0, 1]: each map moves the worst sample by ``beta`` times its error.
    rho_fraction : float
        Fraction in (0, 1) of the diffeomorphism bound allowed for ``ρ‖v‖``.
    n_scan : int
        Log-spaced ρ values scanned (over four decades below the bound).
    n_golden : int
        Golden-section iterations after the scan.
    tolerance : float
        Stop early once every sample is matched within this distance, m.
    max_samples : int
        The matching uses at most this many samples, evenly spaced in index and always
        including the first and the last; a longer demo (a 500 Hz recording) is thinned
        to it and its errors are still measured on every sample. The shipped demos
        (hundreds of samples) are matched on every sample.
    """

    n_maps: Annotated[
        int,
        Range(0, MAX_MAPS, "1", "each map costs a pass over the demo; default 300", integer=True),
    ] = 300
    beta: Annotated[float, Range(0.0, 1.0, "1", "a fraction of the error", min_open=True)] = 0.5
    rho_fraction: Annotated[
        float,
        Range(0.0, 1.0, "1", "a fraction of the bound", min_open=True, max_open=True),
    ] = 0.9
    n_scan: Annotated[
        int, Range(3, 1000, "1", "the scan spans four decades; default 10", integer=True)
    ] = 10
    n_golden: Annotated[
        int,
        Range(0, 200, "1", "0.618^200 is far below a double's resolution", integer=True),
    ] = 12
    tolerance: Annotated[
        float, Range(0.0, 1.0, "m", "a matching distance; the cell's reach is ~1 m")
    ] = 1e-5
    max_samples: Annotated[
        int,
        Range(2, MAX_DEMO_SAMPLES, "1", "no demo fit takes has more samples", integer=True),
    ] = 10_000

    def __post_init__(self) -> None:
        _check_ranges(self)


@dataclass(frozen=True)
class PoseDSSettings:
    """Fit settings of the pose DS.

    Attributes
    ----------
    matching : FitSettings
        Settings of the position diffeomorphism h1.
    beta : float
        Orientation gain β < 0, 1/s (error decays as ``e^{βt}``).
    p_ratio : float
        a ≥ 1 in ``P = R diag(−1, −a, −a) Rᵀ`` (docs/maths.md, eq. 11).
    force_lam : float or None
        Smoothing parameter of the force spline (None: by GCV).
    resume_gate : float
        d0 ≥ 0, m, of the resume gate: the along-line progress is scaled by
        ``1 / (1 + (d/d0)⁴)`` of the latent off-line distance d; 0 disables it (the
        paper's DS). Model files written before this setting existed get the default.
    orientation_maps : {"spline", "iterative"}
        ``"spline"``: g1 a cubic spline of the rotation vector over the latent line
        parameter, g2 the closed form ``q_B,1^t``; ``"iterative"``: both fitted as
        compositions of locally weighted rotations by the iterative method, functions of
        the 3-D latent position (paper §2.2, eq. 10;
        :mod:`posedyn_cli.learning.rotation_maps`).
    gamma1_divisor : {"N-1", "N"}
        The count in eq. 12's ``γ1 = ‖x_1‖ / (n Δt ‖x‖)`` and its radius ``‖x_1‖ / n``:
        ``"N-1"`` (one latent spacing per demo period) or ``"N"`` (the paper's).
    start_pin : bool
        Pin h1 at the demo's start point with one extra map (the project's); false leaves
        only the end pin that puts the equilibrium at the origin (the iterative method
        as printed).
    """

    matching: FitSettings = field(default_factory=FitSettings)
    beta: Annotated[
        float,
        Range(-100.0, 0.0, "1/s", "a decay time constant of at least 10 ms", max_open=True),
    ] = -2.0
    p_ratio: Annotated[float, P_RATIO_RANGE] = 20.0
    force_lam: Annotated[float | None, FORCE_LAM_RANGE] = None
    resume_gate: Annotated[
        float, Range(0.0, 1.0, "m", "a distance off the path; the cell's reach is ~1 m")
    ] = DEFAULT_RESUME_GATE
    orientation_maps: str = "spline"
    gamma1_divisor: str = "N-1"
    start_pin: bool = True

    def __post_init__(self) -> None:
        _check_choices(self)
        _check_ranges(self)


def _check_choices(obj: PoseDSSettings | DSFitTable) -> None:
    """Raise ValueError naming the first of the DS's form settings with a bad value."""
    if obj.orientation_maps not in ORIENTATION_MAPS:
        raise ValueError(
            f"orientation_maps {obj.orientation_maps!r}, expected one of "
            + ", ".join(ORIENTATION_MAPS)
        )
    if obj.gamma1_divisor not in GAMMA1_DIVISORS:
        raise ValueError(
            f"gamma1_divisor {obj.gamma1_divisor!r}, expected one of " + ", ".join(GAMMA1_DIVISORS)
        )
    if not isinstance(obj.start_pin, bool):
        raise ValueError(f"start_pin {obj.start_pin!r}, expected true or false")


@dataclass(frozen=True)
class DSFitTable:
    """The pipeline's ``[fit]`` table: the pose DS's form, as ``posedyn fit --pipeline``
    reads it (an option given on the command line wins over its key).

    Each key is one of the switches of docs/paper-mode.md; its default is the project's
    form, so a pipeline without the table fits exactly as ``fit`` without ``--pipeline``.

    Attributes
    ----------
    orientation_maps, gamma1_divisor, start_pin
        As :class:`PoseDSSettings`.
    p_ratio : float
        a in ``P = R diag(−1, −a, −a) Rᵀ``; 1 is ``P = −I``, the P for which eq. 12's γ1
        gives the latent speed it states in every direction (the paper's).
    """

    orientation_maps: str = "spline"
    gamma1_divisor: str = "N-1"
    p_ratio: Annotated[float, P_RATIO_RANGE] = 20.0
    start_pin: bool = True

    def __post_init__(self) -> None:
        _check_choices(self)
        _check_ranges(self)

    def differences(self, settings: PoseDSSettings) -> list[str]:
        """The keys of this table whose value ``settings`` (a fitted DS's) does not hold,
        each as ``"key: model value in the model, table value in [fit]"``."""
        out = []
        for f in dataclasses.fields(self):
            mine, theirs = getattr(self, f.name), getattr(settings, f.name)
            if mine != theirs:
                out.append(f"{f.name}: {theirs!r} in the model, {mine!r} in [fit]")
        return out


@dataclass(frozen=True)
class DmpSettings:
    """Fit settings of the DMP baseline.

    Attributes
    ----------
    variant : {"joint7", "cartesian"}
        Seven independent DMPs on ``(x, y, z, qw, qx, qy, qz)`` (the paper's) or the
        quaternion DMP.
    n_weights : int
        Basis functions per dimension (the paper uses 50).
    force_lam : float or None
        Smoothing parameter of the demo force's spline (None: by GCV), as for the DS.
    """

    variant: str = "joint7"
    n_weights: Annotated[
        int,
        Range(
            2,
            MAX_DMP_WEIGHTS,
            "1",
            "the fit's memory grows with their square; the paper uses 50",
            integer=True,
        ),
    ] = 50
    force_lam: Annotated[float | None, FORCE_LAM_RANGE] = None

    def __post_init__(self) -> None:
        if self.variant not in DMP_VARIANTS:
            raise ValueError(
                f"DMP variant {self.variant!r}, expected one of " + ", ".join(DMP_VARIANTS)
            )
        _check_ranges(self)


#: The numbers of a ``model-dmp`` file's ``dmp`` header and their ranges: what ``fit``
#: writes (``alpha_y`` 25 and ``beta_y`` = alpha_y / 4, movement_primitives' defaults).
DMP_HEADER_RANGES: dict[str, Range] = {
    "alpha_y": Range(0.0, 1000.0, "1/s", "fit writes 25; a cap 40 times that", min_open=True),
    "beta_y": Range(0.0, 1000.0, "1/s", "fit writes alpha_y / 4", min_open=True),
    "execution_time": DEMO_DURATION_RANGE,
    "dt": DT_RANGE,
    "force_lam": FORCE_LAM_RANGE,
}
#: Largest magnitude of a DMP forcing-term weight a model file may hold: the fit's ridge kept
#: them under 7.3e4 on the shipped demos (2 to 1,000 weights, both variants); far larger ones
#: overflow the rollout (weights times 1e300 did).
DMP_WEIGHT_RANGE = Range(-1e9, 1e9, "1", "fit measured at most 7.3e4 on the shipped demos")


_FIELD_RANGES: dict[type, dict[str, Range]] = {}


def field_ranges(cls: type) -> dict[str, Range]:
    """The :class:`Range` of each field of the settings dataclass ``cls`` that declares one.

    Cached, so every caller (the dataclass's own check, the ``fit`` options, the model
    loader) holds the same objects.
    """
    if cls not in _FIELD_RANGES:
        hints = typing.get_type_hints(cls, include_extras=True)
        out = {}
        for f in dataclasses.fields(cls):
            rng = range_of(hints[f.name])
            if rng is not None:
                out[f.name] = rng
        _FIELD_RANGES[cls] = out
    return _FIELD_RANGES[cls]


def _check_ranges(obj: object) -> None:
    """Raise ValueError naming the first field of ``obj`` outside its declared range."""
    for name, rng in field_ranges(type(obj)).items():
        value = getattr(obj, name)
        if value is not None:
            rng.check(value, name)


def check_header(
    values: Mapping[str, Any], ranges: Mapping[str, Range], where: str
) -> dict[str, Any]:
    """Check the numbers a model file's header holds against their declared ranges.

    Parameters
    ----------
    values : mapping
        The header table (e.g. a DS's ``settings``); keys without a range are left alone,
        ``None`` values skipped.
    ranges : mapping of key to Range
        :func:`field_ranges` of the settings class, or :data:`DMP_HEADER_RANGES`.
    where : str
        The table's dotted name in the header, e.g. ``"settings.matching"``.

    Returns
    -------
    dict
        ``values`` as a dict, integers as ``int`` where the range asks for one.

    Raises
    ------
    ValueError
        ``"header <where>.<key> is <value>, expected a number in <range> (<why>)"``; Python's
        json reads ``Infinity`` and ``NaN``, and these are always out of range.
    """
    out = dict(values)
    for key, rng in ranges.items():
        if key not in out or out[key] is None:
            continue
        rng.check(out[key], f"header {where}.{key}")
        if rng.integer:
            out[key] = int(out[key])
    return out
