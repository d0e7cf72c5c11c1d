"""The golden-metrics file (``datasets/golden/metrics.toml``) that ``compare --golden`` checks.

Format (values in the report units of ``compare``: mm, deg, N, %, s)::

    [meta]
    schema = "golden-metrics/2"
    pipeline_sha256 = "…"          # of the runs it was made from; a mismatch fails the check
    k = 4.0                        # tolerance factor (see Expectation.tolerance)
    environment = { mujoco = "4.1.0", … }   # of the runs it was made from; a check in
                                   # another environment names what differs

    [[rows]]
    planner = "dmp"
    scenario = "interaction"
    runs = 10                      # runs the row was made from
    abort_reasons = ["contact force # N over the sensor range (# N)"]   # if any aborted

    [rows.metrics]
    force_rmse_n = { mean = 0.455, sd = 0.047, n = 10, floor = 0.001 }

A metric passes when ``|measured mean − mean| ≤ Expectation.tolerance(n_measured, k)``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from posedyn_cli.errors import DataError
from posedyn_cli.io.atomic import atomic_path

GOLDEN_SCHEMA = "golden-metrics/2"
_NUMBER = re.compile(r"(?<![A-Za-z_])[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
#: Default tolerance factor: the check allows ``k`` standard deviations of the difference
#: of two means. With normal errors a single check fails by chance with probability 6e-5.
DEFAULT_K = 4.0


@dataclass(frozen=True)
class Expectation:
    """What one metric of one row is expected to be (report units).

    Attributes
    ----------
    mean : float
        Mean over the ``n`` runs the file was made from.
    sd : float
        Sample standard deviation of single runs about that mean (0 for one run).
    n : int
        Number of runs behind ``mean`` and ``sd``.
    floor : float
        Smallest tolerance: the metric's numerical resolution. It matters only where the
        seed spread is (nearly) zero, i.e. for a metric that does not vary with the seed.
    """

    mean: float
    sd: float
    n: int
    floor: float = 0.0

    def tolerance(self, n_measured: int, k: float = DEFAULT_K) -> float:
        """Allowed ``|measured mean − mean|`` for a mean over ``n_measured`` runs.

        ``k · sd · sqrt(1/n_measured + 1/n)``: ``k`` standard deviations of the difference
        of two independent means, never below ``floor``.
        """
        if n_measured < 1:
            return math.nan
        spread = k * self.sd * math.sqrt(1.0 / n_measured + 1.0 / max(self.n, 1))
        return max(spread, self.floor)


@dataclass(frozen=True)
class GoldenRow:
    """The expectations of one planner × scenario row.

    Attributes
    ----------
    planner, scenario : str
        The row.
    metrics : dict of str to Expectation
        Per metric key.
    runs : int or None
        Runs (aborted included) the row was made from.
    abort_reasons : tuple of str
        The reasons of the aborted runs with every number replaced by ``#``
        (:func:`reason_pattern`); a measured aborted run whose reason is not among them
        fails the check.
    """

    planner: str
    scenario: str
    metrics: dict[str, Expectation]
    runs: int | None = None
    abort_reasons: tuple[str, ...] = ()


@dataclass(frozen=True)
class GoldenFile:
    """A parsed golden-metrics file."""

    path: Path
    rows: tuple[GoldenRow, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def k(self) -> float:
        """The tolerance factor of the file."""
        return float(self.meta.get("k", DEFAULT_K))

    def row(self, planner: str, scenario: str) -> GoldenRow | None:
        """The row of ``planner`` × ``scenario``, if the file has one."""
        for r in self.rows:
            if r.planner == planner and r.scenario == scenario:
                return r
        return None


def reason_pattern(reason: str) -> str:
    """A safety-stop reason with its numbers replaced by ``#`` (its kind, not its values).

    >>> reason_pattern("contact force 52.1 N over the sensor range (50 N) at t=1e-3 s")
    'contact force # N over the sensor range (# N) at t=# s'
    """
    return _NUMBER.sub("#", reason)


def _number(value: Any, where: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(f"{where} must be a number, got {value!r}", path)
    if not math.isfinite(value):
        raise DataError(f"{where} must be finite, got {value!r}", path)
    return float(value)


_EXPECTATION_KEYS = {"mean", "sd", "n", "floor"}


def _expectation(spec: Any, where: str, path: Path) -> Expectation:
    if not isinstance(spec, dict) or not {"mean", "sd", "n"} <= set(spec) <= _EXPECTATION_KEYS:
        raise DataError(f"{where} must be {{ mean = …, sd = …, n = …[, floor = …] }}", path)
    sd = _number(spec["sd"], f"{where}.sd", path)
    floor = _number(spec.get("floor", 0.0), f"{where}.floor", path)
    n = spec["n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DataError(f"{where}.n must be an integer >= 1, got {n!r}", path)
    if sd < 0 or floor < 0:
        raise DataError(f"{where}: sd and floor must be >= 0", path)
    return Expectation(_number(spec["mean"], f"{where}.mean", path), sd, n, floor)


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
        found = meta.get("schema") if isinstance(meta, dict) else None
        raise DataError(
            f"meta.schema must be {GOLDEN_SCHEMA!r}, got {found!r} (regenerate "
            "the file with `make golden-update`)",
            path,
        )
    if "k" in meta and not _number(meta["k"], "meta.k", path) > 0:
        raise DataError(f"meta.k must be > 0, got {meta['k']!r}", path)
    env = meta.get("environment", {})
    if not (isinstance(env, dict) and all(isinstance(v, str) for v in env.values())):
        raise DataError(
            f"meta.environment must be a table of strings (library versions, CPU), got {env!r}",
            path,
        )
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
        bad = sorted(set(r) - {"planner", "scenario", "runs", "metrics", "abort_reasons"})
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
                raise DataError(
                    f"unknown metric {mwhere} (known: {', '.join(sorted(known))})", path
                )
            metrics[name] = _expectation(spec, mwhere, path)
        runs = r.get("runs")
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int)):
            raise DataError(f"{where}.runs must be an integer", path)
        reasons = r.get("abort_reasons", [])
        if not isinstance(reasons, list) or not all(isinstance(x, str) for x in reasons):
            raise DataError(f"{where}.abort_reasons must be an array of strings", path)
        rows.append(
            GoldenRow(
                planner=r["planner"],
                scenario=r["scenario"],
                metrics=metrics,
                runs=runs,
                abort_reasons=tuple(reasons),
            )
        )
    return GoldenFile(path=path, rows=tuple(rows), meta=dict(meta))


def _fmt(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return "0.0" if v == 0 else repr(v)
    return repr(float(f"{v:.6g}"))


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_golden(
    path: str | Path, rows: Sequence[GoldenRow], meta: dict[str, Any], header: Sequence[str] = ()
) -> Path:
    """Write a golden-metrics file atomically (values rounded to 6 significant digits).

    Parameters
    ----------
    path : path-like
        The TOML file.
    rows : sequence of GoldenRow
        The expectations.
    meta : dict
        Entries of ``[meta]`` (``schema`` is set here): strings, bools, numbers, and
        dicts of strings (written as inline tables, e.g. ``environment``).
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
        elif isinstance(v, dict) and all(isinstance(x, str) for x in v.values()):
            items = ", ".join(f"{name} = {_toml_str(x)}" for name, x in v.items())
            lines.append(f"{k} = {{ {items} }}")
        else:
            raise ValueError(
                f"meta value {k!r} must be a string, bool, number or a table of strings"
            )
    for r in rows:
        lines += [
            "",
            "[[rows]]",
            f"planner = {_toml_str(r.planner)}",
            f"scenario = {_toml_str(r.scenario)}",
        ]
        if r.runs is not None:
            lines.append(f"runs = {int(r.runs)}")
        if r.abort_reasons:
            lines.append(
                "abort_reasons = [" + ", ".join(_toml_str(x) for x in r.abort_reasons) + "]"
            )
        lines += ["", "[rows.metrics]"]
        for name, e in r.metrics.items():
            lines.append(
                f"{name} = {{ mean = {_fmt(e.mean)}, sd = {_fmt(e.sd)}, n = {e.n}, "
                f"floor = {_fmt(e.floor)} }}"
            )
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path
