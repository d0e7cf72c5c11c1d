"""The registry of the pipeline's tables: which dataclass reads which table.

One place that knows every table a stage reads (:data:`TABLES`), so that a pipeline can be
checked whole when it is loaded (:func:`check_pipeline`, :func:`load_checked_pipeline`:
a typo'd key in a table the running stage does not read is still refused), and so that
the range table of ``docs/ranges.md`` lists every number (:func:`numeric_keys`).

:mod:`posedyn_cli.config` knows the table names only (``KNOWN_TABLES``); this module may
import the stages', the cell's and the controllers' dataclasses.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from posedyn_cli.config import PipelineFile, load_pipeline, section
from posedyn_cli.control.admittance import Admittance1DParams, AdmittanceParams
from posedyn_cli.control.force_admittance import AdmittanceCParams
from posedyn_cli.control.supervisor import SupervisorParams
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.learning.settings import DSFitTable
from posedyn_cli.metrics import MetricSettings
from posedyn_cli.ranges import Range, range_of
from posedyn_cli.sim.config import CellConfig, Demo2Config, OperatorConfig, StrokeConfig
from posedyn_cli.sim.realism_config import RealismConfig
from posedyn_cli.stages.normals_settings import NormalsSettings
from posedyn_cli.task.config import (
    InteractionParams,
    ReproduceConfig,
    ScenarioConfig,
    scenario_names,
)

#: Stands for any scenario name in a dotted key (``scenarios.<name>.settle_time``).
SCENARIO = "<name>"


@dataclass(frozen=True)
class PipelineTable:
    """A pipeline table and the dataclass that reads it.

    Attributes
    ----------
    dotted : str
        The table's dotted name, e.g. ``"control.admittance_c"``; ``"scenarios.<name>"``
        for each scenario table.
    cls : type
        The frozen dataclass :func:`posedyn_cli.config.section` reads it into.
    """

    dotted: str
    cls: type


#: Every table a stage reads, in the order of a pipeline file.
TABLES: tuple[PipelineTable, ...] = (
    PipelineTable("mold", MoldConfig),
    PipelineTable("normals", NormalsSettings),
    PipelineTable("cell", CellConfig),
    PipelineTable("operator", OperatorConfig),
    PipelineTable("stroke", StrokeConfig),
    PipelineTable("demo2", Demo2Config),
    PipelineTable("control.admittance_a", AdmittanceParams),
    PipelineTable("control.admittance_b", Admittance1DParams),
    PipelineTable("control.admittance_c", AdmittanceCParams),
    PipelineTable("control.interaction", InteractionParams),
    PipelineTable("reproduce", ReproduceConfig),
    PipelineTable("supervisor", SupervisorParams),
    PipelineTable(f"scenarios.{SCENARIO}", ScenarioConfig),
    PipelineTable("metrics", MetricSettings),
    PipelineTable("realism", RealismConfig),
    PipelineTable("fit", DSFitTable),
)


def _present(pipeline: PipelineFile, dotted: str) -> bool:
    node: Any = pipeline.data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def check_pipeline(pipeline: PipelineFile) -> None:
    """Read every registered table the file holds (each scenario too), checking every key.

    A table the file does not hold is left to the stage that needs it (which reports it
    missing); each present one is built, so an unknown key, a mistyped value or a number
    out of its range is refused whichever stage loads the file.

    Raises
    ------
    ConfigError
        The first bad key, by its dotted name.
    """
    for table in TABLES:
        if table.cls is ScenarioConfig:
            for name in scenario_names(pipeline):
                section(pipeline, f"scenarios.{name}", ScenarioConfig)
        elif _present(pipeline, table.dotted):
            section(pipeline, table.dotted, table.cls)


def load_checked_pipeline(path: str | Path) -> PipelineFile:
    """:func:`posedyn_cli.config.load_pipeline` and :func:`check_pipeline` in one.

    Raises
    ------
    ConfigError
        A missing or unreadable file, invalid TOML, an unknown table or a bad key.
    """
    pipeline = load_pipeline(path)
    check_pipeline(pipeline)
    return pipeline


@dataclass(frozen=True)
class NumericKey:
    """A number (or an array of numbers) of a pipeline table.

    Attributes
    ----------
    dotted : str
        Dotted key; ``[i]`` marks any index of an array, ``[0]``, ``[1]`` … an element of a
        fixed-length array whose elements differ (e.g. ``cell.solref[0]``).
    range : Range or None
        Its declared range (None: undeclared, which the tests refuse).
    default : object
        The field's default (``dataclasses.MISSING`` when the key is required); for an
        element of an array, the field's whole default.
    integer : bool
        The key takes integers.
    """

    dotted: str
    range: Range | None
    default: Any
    integer: bool


def _leaves(tp: Any, suffix: str, rng: Range | None) -> list[tuple[str, Range | None, bool]]:
    """``(key, range, integer)`` of every number in a field's type, its key ``suffix``."""
    own = range_of(tp)
    if typing.get_origin(tp) is typing.Annotated:
        return _leaves(typing.get_args(tp)[0], suffix, own or rng)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        out: list[tuple[str, Range | None, bool]] = []
        for a in args:
            if a is not type(None):
                out += [leaf for leaf in _leaves(a, suffix, rng) if leaf not in out]
        return out
    if origin in (list, tuple):
        if origin is tuple and args and args[-1] is not Ellipsis and len(set(args)) > 1:
            return [leaf for i, a in enumerate(args) for leaf in _leaves(a, f"{suffix}[{i}]", rng)]
        index = "ijk"[min(suffix.count("["), 2)]
        return _leaves(args[0] if args else Any, f"{suffix}[{index}]", rng)
    if tp is float or tp is int:
        return [(suffix, rng, tp is int)]
    return []


def _sub_table(tp: Any) -> tuple[type, str] | None:
    """The dataclass of a nested table (``[a.b]``, or ``[[a.b]]`` with suffix ``[i]``)."""
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return tp, ""
    if typing.get_origin(tp) is list:
        (item,) = typing.get_args(tp)
        if isinstance(item, type) and dataclasses.is_dataclass(item):
            return item, "[i]"
    return None


def _table_keys(dotted: str, cls: type) -> list[NumericKey]:
    keys = []
    hints = typing.get_type_hints(cls, include_extras=True)
    for f in dataclasses.fields(cls):
        sub = _sub_table(hints[f.name])
        if sub is not None:
            keys += _table_keys(f"{dotted}.{f.name}{sub[1]}", sub[0])
            continue
        default: Any = f.default
        if f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        for key, rng, integer in _leaves(hints[f.name], f"{dotted}.{f.name}", None):
            keys.append(NumericKey(key, rng, default, integer))
    return keys


def numeric_keys() -> list[NumericKey]:
    """Every number of every registered table (nested tables and arrays of tables too)."""
    return [key for table in TABLES for key in _table_keys(table.dotted, table.cls)]
