"""Physical ranges of posedyn's numbers: one declaration beside each key, checked at load.

A :class:`Range` holds a number's unit, its bounds and the reason for them. A pipeline key
declares its range in its dataclass field's type, ``Annotated[float, Range(...)]``
(:func:`posedyn_cli.config.section` checks it, and refuses a value outside by the dotted key
with the range); a command-line option declares it with
:func:`posedyn_cli.commands.options.ranged`; a model file's header value is checked with
:meth:`Range.check` by the codec that reads it. The same object prints the range in the
error message and in the generated table of ``docs/ranges.md``.

A range on a tuple or list type applies to each of its elements.

Conventions: bounds are in the key's own unit (SI: m, s, N, N·m, rad, kg); ``min_open`` /
``max_open`` exclude the bound itself. Every bound is finite, so NaN and ±inf are always
out of range.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Range:
    """The closed (or half-open) interval a number must lie in.

    Attributes
    ----------
    min, max : float
        The bounds (finite).
    unit : str
        Unit of the number, e.g. ``"N"``, ``"m"``, ``"s"``, ``"1"`` for a pure number.
    why : str
        One short phrase: where the bounds come from (the UR5e's payload, the sensor's
        range, what MuJoCo can integrate, …).
    min_open, max_open : bool
        Exclude the bound itself.
    integer : bool
        The number must be an integer.
    """

    min: float
    max: float
    unit: str
    why: str
    min_open: bool = False
    max_open: bool = False
    integer: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min) and math.isfinite(self.max) and self.min <= self.max):
            raise ValueError(f"a Range needs finite bounds with min <= max: {self}")

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the range (NaN and ±inf never do)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        x = float(value)
        if not math.isfinite(x):
            return False
        if self.integer and not float(x).is_integer():
            return False
        low_ok = x > self.min if self.min_open else x >= self.min
        high_ok = x < self.max if self.max_open else x <= self.max
        return low_ok and high_ok

    def describe(self) -> str:
        """The interval with its unit, e.g. ``"(0, 500] N"``."""
        left = "(" if self.min_open else "["
        right = ")" if self.max_open else "]"
        unit = "" if self.unit in ("", "1") else f" {self.unit}"
        return f"{left}{_num(self.min)}, {_num(self.max)}{right}{unit}"

    def problem(self, value: Any) -> str | None:
        """None when ``value`` is in range, else the one-line reason (range and why)."""
        if self.contains(value):
            return None
        return f"is {value!r}, expected {self.expected()}"

    def expected(self) -> str:
        """What a value must be, e.g. ``"a number in (0, 5] kg (the UR5e's payload)"``."""
        what = "an integer" if self.integer else "a number"
        return f"{what} in {self.describe()} ({self.why})"

    def check(self, value: Any, name: str) -> float:
        """``value`` as a float when in range.

        Raises
        ------
        ValueError
            ``"<name> is <value>, expected a number in <range> (<why>)"``.
        """
        msg = self.problem(value)
        if msg is not None:
            raise ValueError(f"{name} {msg}")
        return float(value)


def _num(x: float) -> str:
    if x == int(x) and abs(x) < 1e7:
        return str(int(x))
    return f"{x:g}"


def range_of(tp: Any) -> Range | None:
    """The :class:`Range` an ``Annotated`` type carries (None when it carries none)."""
    if typing.get_origin(tp) is typing.Annotated:
        for extra in typing.get_args(tp)[1:]:
            if isinstance(extra, Range):
                return extra
    return None
