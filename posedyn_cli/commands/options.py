"""Click parameter types shared by the commands: finite floats and bounded counts.

Click's ``float`` accepts ``nan`` and ``inf`` (``float("nan")`` parses), and
``click.FloatRange`` lets NaN through because every comparison with it is false. Every
float option of posedyn uses :class:`FiniteFloat` instead, so NaN and ±inf are usage
errors (exit 2) naming the option, like any value out of its range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any, TypedDict, TypeVar

import click

from posedyn_cli.errors import ConfigError
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import parse_components, parse_pose

FC = TypeVar("FC", bound=Callable[..., Any])

#: Largest seed the commands accept (numpy and MuJoCo take any 32-bit unsigned value).
MAX_SEED = 2**32 - 1


class FiniteFloat(click.ParamType):
    """A finite float, optionally within ``[lo, hi]`` (each end open or closed).

    Parameters
    ----------
    lo, hi : float, optional
        Bounds; ``None`` leaves that side unbounded (the value is still finite).
    lo_open, hi_open : bool
        Exclude the bound itself.
    unit : str
        Unit named in the error message (e.g. ``"s"``).
    """

    name = "float"

    def __init__(
        self,
        lo: float | None = None,
        hi: float | None = None,
        *,
        lo_open: bool = False,
        hi_open: bool = False,
        unit: str = "",
    ) -> None:
        self.lo, self.hi = lo, hi
        self.lo_open, self.hi_open = lo_open, hi_open
        self.unit = unit

    def _range(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            right = ")" if self.hi_open else "]"
            return f"a finite number in {left}{self.lo:g}, {self.hi:g}{right}{u}"
        if self.lo is not None:
            return f"a finite number {'>' if self.lo_open else '>='} {self.lo:g}{u}"
        if self.hi is not None:
            return f"a finite number {'<' if self.hi_open else '<='} {self.hi:g}{u}"
        return "a finite number"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> float:
        """Parse and check the value (``self.fail`` → exit 2 naming the option)."""
        if isinstance(value, float) and math.isfinite(value):
            x = value
        else:
            try:
                x = float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                self.fail(f"{value!r} is not a number; expected {self._range()}", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not finite; expected {self._range()}", param, ctx)
        low_bad = self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo)
        high_bad = self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi)
        if low_bad or high_bad:
            self.fail(f"{value!r} is out of range; expected {self._range()}", param, ctx)
        return x

    def __repr__(self) -> str:
        return f"FiniteFloat({self._range()})"


class RangedFloat(FiniteFloat):
    """A finite float within a declared :class:`~posedyn_cli.ranges.Range` (exit 2 outside).

    The range is kept as ``self.range`` so that the table of ``docs/ranges.md`` lists it.
    """

    def __init__(self, rng: Range) -> None:
        super().__init__(
            rng.min, rng.max, lo_open=rng.min_open, hi_open=rng.max_open, unit=rng.unit
        )
        self.range = rng

    def _range(self) -> str:
        return f"a finite number in {self.range.describe()} ({self.range.why})"


def ranged(rng: Range) -> RangedFloat:
    """The click type of a float option with the physical range ``rng``."""
    return RangedFloat(rng)


class RangedList(click.ParamType):
    """A comma list of numbers (``x,y,z``), each within its component's :class:`Range`.

    Parameters
    ----------
    names, ranges : sequence
        Name and range of each component, in order.
    lengths : collection of int
        The numbers of components accepted (e.g. ``(3, 6)``).

    The value is a tuple of floats; a wrong count, a non-number or a component out of its
    range is a usage error (exit 2) naming the option, the component and its range.
    """

    name = "list"

    def __init__(
        self, names: Sequence[str], ranges: Sequence[Range], lengths: Collection[int]
    ) -> None:
        self.names, self.ranges, self.lengths = tuple(names), tuple(ranges), tuple(lengths)

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[float, ...]:
        """Parse and check every component (``self.fail`` → exit 2 naming the option)."""
        if isinstance(value, tuple):
            return value
        try:
            return tuple(parse_components(str(value), self.names, self.ranges, self.lengths))
        except ValueError as exc:
            self.fail(str(exc), param, ctx)

    def __repr__(self) -> str:
        return f"RangedList({','.join(self.names)})"


def ranged_list(
    names: Sequence[str], ranges: Sequence[Range], lengths: Collection[int]
) -> RangedList:
    """The click type of a comma-list option whose components have physical ranges."""
    return RangedList(names, ranges, lengths)


class MoldPoseText(click.ParamType):
    """``FILE|x,y,z[,rx,ry,rz]``: a ``mold-pose/1`` file or a pose in {B} (m, rad).

    The value is the text as given (the stage reads it again); it is checked here so that
    a bad pose is a usage error before any work starts: the file must be a ``mold-pose/1``
    file, the numbers (the file's or the list's) within
    :data:`~posedyn_cli.workspace.POSE_RANGES`.
    """

    name = "pose"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> str:
        """Check the pose (``self.fail`` → exit 2 naming the option)."""
        text = str(value)
        if not Path(text).is_file():
            try:
                parse_pose(text)
            except ValueError as exc:
                self.fail(f"mold pose: {exc}", param, ctx)
            return text
        from posedyn_cli.stages.register import read_mold_pose  # numpy, trimesh: not for --help

        try:
            read_mold_pose(text)
        except ConfigError as exc:
            self.fail(str(exc), param, ctx)
        return text


#: ``--mold-pose``: a ``mold-pose/1`` file or ``x,y,z[,rx,ry,rz]``.
MOLD_POSE = MoldPoseText()


def positive(hi: float | None = None, unit: str = "") -> FiniteFloat:
    """A finite float > 0 (and <= ``hi``)."""
    return FiniteFloat(0.0, hi, lo_open=True, unit=unit)


def non_negative(hi: float | None = None, unit: str = "") -> FiniteFloat:
    """A finite float >= 0 (and <= ``hi``)."""
    return FiniteFloat(0.0, hi, unit=unit)


#: ``--seed``: a non-negative integer (a negative seed is refused by numpy's generators).
SEED = click.IntRange(0, MAX_SEED)


def check_repeat_seeds(seed: int, repeats: int) -> None:
    """Usage error when the seeds of ``repeats`` repeats (``seed + k``) pass ``MAX_SEED``."""
    if seed + repeats - 1 > MAX_SEED:
        raise click.BadParameter(
            f"repeat seeds run to {seed + repeats - 1}, above {MAX_SEED}", param_hint="'--seed'"
        )


class DeferredOption(TypedDict):
    """The keyword arguments :func:`deferred` gives to ``click.option``."""

    default: None
    show_default: bool
    help: str


def deferred(help: str, default: object) -> DeferredOption:
    """Keyword arguments of a click option whose default (None) defers to a dataclass.

    The option's value stays ``None`` when it is not given, so the settings dataclass
    (the one place that holds the default) fills it in; the help text still shows that
    default, as ``[default: …]`` like click's own.
    """
    return {"default": None, "show_default": False, "help": f"{help}  [default: {default}]"}


#: The recording kinds ``--accept`` takes: those of
#: :data:`posedyn_cli.learning.recording_kind.KINDS` but the stroke, which goes on anyway
#: (listed here so that a command's ``--help`` imports no numpy; a test keeps them equal).
ACCEPTABLE = ("press", "free", "payload")


def accept_option(what: str) -> Callable[[FC], FC]:
    """The ``--accept KIND`` option of a stage that goes on only with a stroke.

    Parameters
    ----------
    what : str
        Where the acceptance is recorded, for the help text.
    """
    return click.option(
        "--accept",
        type=click.Choice(ACCEPTABLE),
        default=None,
        metavar="KIND",
        help="Go on with a recording of this kind (press, free, payload) instead of "
        f"refusing it; {what} records it. Only a stroke along a surface goes on by default.",
    )


class PlannerChoice(click.ParamType):
    """A planner name of the registry (:mod:`posedyn_cli.planners`), read when the option is
    parsed, so a planner registered by a library user is a choice too."""

    name = "planner"

    def __init__(self, fitting: bool = False) -> None:
        self.fitting = fitting

    def _names(self) -> tuple[str, ...]:
        from posedyn_cli import planners

        return planners.fitting_names() if self.fitting else planners.names()

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        """``[ds|dmp|offline]``, as click shows a Choice."""
        return "[" + "|".join(self._names()) + "]"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> str:
        """The name, or a usage error listing the registered ones."""
        names = self._names()
        if value not in names:
            self.fail(f"{value!r} is not one of {', '.join(map(repr, names))}.", param, ctx)
        return str(value)
