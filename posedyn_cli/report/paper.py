"""The paper's published figures (§3.2, real UR5e), read from :mod:`.paper_figures`.

The figures are data (:data:`posedyn_cli.report.paper_figures.FIGURES`); this module turns
each entry into a :class:`PaperFigure`, with the unit of ours as the factor from its SI
value, and checks that every entry has exactly the keys it needs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from posedyn_cli.report import paper_figures

__all__ = ["PAPER_FIGURES", "UNIT_SCALES", "PaperFigure", "load_paper_figures"]

#: Factor from the SI value of a ``metrics.json`` key to each report unit of ours.
UNIT_SCALES: dict[str, float] = {
    "mm": 1e3,
    "deg": 180.0 / math.pi,
    "N": 1.0,
    "s": 1.0,
    "%": 100.0,
    "": 1.0,
}


@dataclass(frozen=True)
class PaperFigure:
    """One figure the paper prints (§3.2, real UR5e) and the metric of ours beside it.

    Attributes
    ----------
    planner, scenario : str
        The row of ours it belongs to.
    figure : str
        What the paper measured, in words.
    paper : str
        The paper's value, as printed.
    paper_window : str
        Over which samples the paper took it, in its words.
    samples : str
        The samples of ours that make that window (empty: no metric of ours).
    source : str
        Our ``metrics.json`` key taken over them (empty: nothing of ours to show).
    scale : float
        From SI to the report unit.
    digits : int
        Decimals of ours.
    apart : str
        Why the figure cannot be compared with ours (empty: it can); such a figure is
        listed apart, ours beside it for information.
    versus : str
        Another planner: ours is the count of repeats, paired by seed, whose ``source`` is
        below that planner's in the same scenario (empty: the mean ± sd of ``source``).
    where : str
        A second ``metrics.json`` key, a share of the demo path (0 … 1), shown as where
        ours lies (empty: none).
    """

    planner: str
    scenario: str
    figure: str
    paper: str
    paper_window: str
    samples: str
    source: str
    scale: float
    digits: int
    apart: str = ""
    versus: str = ""
    where: str = ""


#: The keys every figure entry has.
_KEYS = frozenset(
    {
        "planner",
        "scenario",
        "figure",
        "paper",
        "paper_window",
        "samples",
        "source",
        "unit",
        "digits",
    }
)
#: The keys an entry may have (text, empty when absent).
_OPTIONAL = frozenset({"apart", "versus", "where"})


def _text(entry: Mapping[str, str | int], key: str, i: int) -> str:
    value = entry.get(key, "")
    if not isinstance(value, str):
        raise ValueError(f"paper figure {i}: {key} must be a string, got {value!r}")
    return value


def load_paper_figures(
    entries: Iterable[Mapping[str, str | int]] = paper_figures.FIGURES,
) -> tuple[PaperFigure, ...]:
    """Read figure entries into :class:`PaperFigure` records, in their order.

    Parameters
    ----------
    entries : iterable of mapping
        Each with the text keys of :class:`PaperFigure` (``apart``, ``versus`` and
        ``where`` optional), ``unit`` (a key of :data:`UNIT_SCALES`) and ``digits`` (an
        int >= 0); by default the paper's
        (:data:`posedyn_cli.report.paper_figures.FIGURES`).

    Returns
    -------
    tuple of PaperFigure

    Raises
    ------
    ValueError
        If an entry lacks a key or has another, a text key is not a string, the unit is
        unknown, ``digits`` is not an int >= 0, a compared figure has no ``source`` or no
        ``samples``, or an entry with ``versus`` or ``where`` is listed apart (naming the
        entry's index).
    """
    out: list[PaperFigure] = []
    for i, e in enumerate(entries):
        keys = set(e)
        if not keys >= _KEYS or not keys <= _KEYS | _OPTIONAL:
            wrong = sorted((_KEYS - keys) | (keys - _KEYS - _OPTIONAL))
            raise ValueError(f"paper figure {i}: missing or unknown keys {wrong}")
        unit, digits = _text(e, "unit", i), e["digits"]
        if unit not in UNIT_SCALES:
            raise ValueError(f"paper figure {i}: unit {unit!r} is not one of {list(UNIT_SCALES)}")
        if isinstance(digits, bool) or not isinstance(digits, int) or digits < 0:
            raise ValueError(f"paper figure {i}: digits must be an int >= 0, got {digits!r}")
        f = PaperFigure(
            planner=_text(e, "planner", i),
            scenario=_text(e, "scenario", i),
            figure=_text(e, "figure", i),
            paper=_text(e, "paper", i),
            paper_window=_text(e, "paper_window", i),
            samples=_text(e, "samples", i),
            source=_text(e, "source", i),
            scale=UNIT_SCALES[unit],
            digits=digits,
            apart=_text(e, "apart", i),
            versus=_text(e, "versus", i),
            where=_text(e, "where", i),
        )
        if not f.apart and not (f.source and f.samples):
            raise ValueError(
                f"paper figure {i}: a compared figure needs its source and samples "
                "(or apart: why it cannot be compared)"
            )
        if f.apart and (f.versus or f.where):
            raise ValueError(f"paper figure {i}: a figure listed apart has no versus or where")
        out.append(f)
    return tuple(out)


#: Every figure of the paper's reproduction experiments (§3.2), in its order.
PAPER_FIGURES: tuple[PaperFigure, ...] = load_paper_figures()
