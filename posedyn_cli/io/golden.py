"""The golden-metrics file (``datasets/golden/metrics.toml``) that ``compare --golden`` checks.

Format (values in the report units of ``compare``: mm, deg, N, %, s)::

    [meta]
    schema = "golden-metrics/1"
    pipeline_sha256 = "…"          # of the runs it was made from (informational)
    spread_factor = 3.0            # tolerance = max(spread_factor × std, floors)

    [[rows]]
    planner = "ds"
    scenario = "nominal"
    runs = 10                      # runs it was made from (informational)

    [rows.metrics]
    force_rmse_n = { expected = 0.41, tolerance = 0.08 }

A check passes when ``|measured mean − expected| ≤ tolerance``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from posedyn_cli.errors import DataError
from posedyn_cli.io.atomic import atomic_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

GOLDEN_SCHEMA = "golden-metrics/1"


@dataclass(frozen=True)
class Expectation:
    """Expected value of one metric and the allowed deviation (report units)."""

    expected: float
    tolerance: float


@dataclass(frozen=True)
class GoldenRow:
    """The expectations of one planner × scenario row."""

    planner: str
    scenario: str
    metrics: dict[str, Expectation]
    runs: int | None = None


@dataclass(frozen=True)
class GoldenFile:
    """A parsed golden-metrics file."""

    path: Path
    rows: tuple[GoldenRow, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def row(self, planner: str, scenario: str) -> GoldenRow | None:
        """The row of ``planner`` × ``scenario``, if the file has one."""
        for r in self.rows:
            if r.planner == planner and r.scenario == scenario:
                return r
        return None


def _number(value: Any, where: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(f"{where} must be a number, got {value!r}", path)
    return float(value)


def read_golden(path: str | Path, known_metrics: Iterable[str]) -> GoldenFile:
    """Read and check a golden-metrics file.

    Parameters
    ----------
    path : path-like
        The TOML file.
    known_metrics : iterable of str
        Metric keys the caller can check; any other key is an error.

    Raises
    ------
    DataError
        If the file is missing, not TOML, or a key or value is wrong (named in the message).
    """
    path = Path(path)
    known = set(known_metrics)
    if not path.is_file():
        raise DataError("no such golden-metrics file", path)
    try:
        doc = tomllib.loads(path.read_text())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise DataError(f"not valid TOML ({exc})", path) from None
    meta = doc.get("meta", {})
    if not isinstance(meta, dict) or meta.get("schema") != GOLDEN_SCHEMA:
        raise DataError(f"meta.schema must be {GOLDEN_SCHEMA!r}", path)
    unknown = sorted(set(doc) - {"meta", "rows"})
    if unknown:
        raise DataError(f"unknown table [{unknown[0]}] (expected [meta] and [[rows]])", path)
    raw_rows = doc.get("rows", [])
    if not isinstance(raw_rows, list):
        raise DataError("rows must be an array of tables ([[rows]])", path)
    rows: list[GoldenRow] = []
    seen: set[tuple[str, str]] = set()
    for i, r in enumerate(raw_rows):
        where = f"rows[{i}]"
        if not isinstance(r, dict):
            raise DataError(f"{where} must be a table", path)
        bad = sorted(set(r) - {"planner", "scenario", "runs", "metrics"})
        if bad:
            raise DataError(f"unknown key {where}.{bad[0]}", path)
        for k in ("planner", "scenario"):
            if not isinstance(r.get(k), str):
                raise DataError(f"{where}.{k} must be a string", path)
        key = (r["planner"], r["scenario"])
        if key in seen:
            raise DataError(f"{where}: row {key[0]}/{key[1]} appears twice", path)
        seen.add(key)
        metrics_raw = r.get("metrics", {})
        if not isinstance(metrics_raw, dict):
            raise DataError(f"{where}.metrics must be a table", path)
        metrics: dict[str, Expectation] = {}
        for name, spec in metrics_raw.items():
            mwhere = f"{where}.metrics.{name}"
            if name not in known:
                raise DataError(f"unknown metric {mwhere} (known: {', '.join(sorted(known))})",
                                path)
            if not isinstance(spec, dict) or set(spec) != {"expected", "tolerance"}:
                raise DataError(f"{mwhere} must be {{ expected = …, tolerance = … }}", path)
            tol = _number(spec["tolerance"], f"{mwhere}.tolerance", path)
            if not tol >= 0:
                raise DataError(f"{mwhere}.tolerance must be >= 0, got {tol}", path)
            metrics[name] = Expectation(_number(spec["expected"], f"{mwhere}.expected", path),
                                        tol)
        runs = r.get("runs")
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int)):
            raise DataError(f"{where}.runs must be an integer", path)
        rows.append(GoldenRow(planner=r["planner"], scenario=r["scenario"], metrics=metrics,
                              runs=runs))
    return GoldenFile(path=path, rows=tuple(rows), meta=dict(meta))


def _fmt(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return "0.0" if v == 0 else repr(v)
    return repr(float(f"{v:.4g}"))


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_golden(path: str | Path, rows: Sequence[GoldenRow], meta: dict[str, Any],
                 header: Sequence[str] = ()) -> Path:
    """Write a golden-metrics file atomically (values rounded to 4 significant digits).

    Parameters
    ----------
    path : path-like
        The TOML file.
    rows : sequence of GoldenRow
        The expectations.
    meta : dict
        Scalar entries of ``[meta]`` (``schema`` is set here).
    header : sequence of str
        Comment lines written at the top.
    """
    lines = [f"# {h}" if h else "#" for h in header]
    lines += ["", "[meta]", f"schema = {_toml_str(GOLDEN_SCHEMA)}"]
    for k, v in meta.items():
        if k == "schema":
            continue
        if isinstance(v, str):
            lines.append(f"{k} = {_toml_str(v)}")
        elif isinstance(v, bool):
            lines.append(f"{k} = {'true' if v else 'false'}")
        elif isinstance(v, int | float):
            lines.append(f"{k} = {v!r}")
        else:
            raise ValueError(f"meta value {k!r} must be a string, bool or number")
    for r in rows:
        lines += ["", "[[rows]]", f"planner = {_toml_str(r.planner)}",
                  f"scenario = {_toml_str(r.scenario)}"]
        if r.runs is not None:
            lines.append(f"runs = {int(r.runs)}")
        lines += ["", "[rows.metrics]"]
        for name, e in r.metrics.items():
            lines.append(f"{name} = {{ expected = {_fmt(e.expected)}, "
                         f"tolerance = {_fmt(e.tolerance)} }}")
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path
