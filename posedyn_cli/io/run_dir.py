"""The run directory that ``reproduce`` writes and ``compare`` reads (docs/file-contracts.md).

A run directory holds four files:

``run.parquet``
    A trajectory file of kind ``run``, one row per control period. Columns (float64
    unless noted; units and frames are also in each field's metadata):

    - ``t`` (s): robot time.
    - ``x y z`` (m, {B}), ``qw qx qy qz`` ({B}, unit, w first): measured tool-tip {E} pose.
    - ``cx cy cz``, ``cqw cqx cqy cqz`` ({B}): commanded tool-tip pose.
    - ``fx fy fz tx ty tz`` (N, N·m, {E}): the contact wrench F_e, the action of the tool on
      the mold about the tip; pressing gives ``fz > 0`` (interfaces/robot.py's convention).
    - ``fin_x fin_y fin_z tin_x tin_y tin_z`` (N, N·m, S_in): the raw inner-sensor reading
      (operator + contact, gravity-compensated), as in ``RobotState.wrench_inner``.
    - ``fout_x fout_y fout_z tout_x tout_y tout_z`` (N, N·m, {F}): the raw outer-sensor
      reading (contact only), as in ``RobotState.wrench_outer``.
    - ``fd`` (N, {E}): desired normal force of eq. 13, α included.
    - ``fn`` (N, {E}): measured normal force, the force the controller regulates (F_e
      along z_E).
    - ``subtask`` (int64): :class:`~posedyn_cli.interfaces.subtask.Subtask` code.
    - ``alpha`` (1): the α of eq. 13 in use.
    - ``step_time`` (s): wall time of the planner step.
    - ``demo_index`` (1): planner progress as a fractional demo sample index
      (``PlannerStep.demo_index``).
    - ``stroke`` (int64, optional): the stroke a planner of many strokes is running,
      0 … S − 1 (``PlannerStep.stroke``); absent for a planner of one stroke.

    Further columns are allowed and kept. ``posedyn.meta`` holds the :class:`RunInfo`
    fields and ``subtasks`` (code → name).

``events.parquet``
    One row per event: ``t`` (s), ``kind`` (``"transition"``, ``"abort"``, ``"operator"``,
    ``"info"``, …), ``from_subtask`` and ``to_subtask`` (int codes, ``-1`` when the event is
    not a transition), ``reason`` (one line, e.g. ``"|f_y| = 8.4 N > 8 N"``) and ``detail``
    (free text or JSON).

``metrics.json``
    ``schema`` (``"posedyn.metrics/1"``), the :class:`RunInfo` fields (planner, scenario,
    pipeline path and sha256, seed, aborted, abort reason, wall time), the task metrics of
    :func:`posedyn_cli.metrics.compute_run_metrics` (SI units, the unit in each key's
    suffix), and ``real_time_factor`` (simulated duration / wall time).

``run.rrd``
    The Rerun recording (:mod:`posedyn_cli.viz.rerun_log`).

:func:`write_run_dir` writes all four, and the ownership marker ``.posedyn-output`` of kind
``run`` (:mod:`posedyn_cli.io.markers`), into a staging directory and renames it into
place, so an interrupted run leaves no half-written directory.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.arm import ArmModel

# the subtask codes of the ``subtask`` column, re-exported for the readers of run files
from posedyn_cli.interfaces.events import Event as Event
from posedyn_cli.interfaces.subtask import SUBTASK_NAMES as SUBTASK_NAMES
from posedyn_cli.interfaces.subtask import Subtask as Subtask
from posedyn_cli.io.atomic import atomic_directory
from posedyn_cli.io.markers import marker_writer
from posedyn_cli.io.trajectory import (
    POSE_COLUMNS,
    WRENCH_COLUMNS,
    Trajectory,
    read_parquet_table,
    read_trajectory,
    write_trajectory,
)

RUN_FILE = "run.parquet"
EVENTS_FILE = "events.parquet"
METRICS_FILE = "metrics.json"
RRD_FILE = "run.rrd"
RUN_DIR_FILES = (RUN_FILE, EVENTS_FILE, METRICS_FILE, RRD_FILE)

METRICS_SCHEMA = "posedyn.metrics/1"
EVENTS_SCHEMA = "events/1"


COMMANDED_COLUMNS = ("cx", "cy", "cz", "cqw", "cqx", "cqy", "cqz")
INNER_WRENCH_COLUMNS = ("fin_x", "fin_y", "fin_z", "tin_x", "tin_y", "tin_z")
OUTER_WRENCH_COLUMNS = ("fout_x", "fout_y", "fout_z", "tout_x", "tout_y", "tout_z")
RUN_SCALAR_COLUMNS = ("fd", "fn", "subtask", "alpha", "step_time", "demo_index")
#: Every column a ``run.parquet`` must have, in file order.
RUN_COLUMNS = (
    *POSE_COLUMNS,
    *COMMANDED_COLUMNS,
    *WRENCH_COLUMNS,
    *INNER_WRENCH_COLUMNS,
    *OUTER_WRENCH_COLUMNS,
    *RUN_SCALAR_COLUMNS,
)

EVENT_COLUMNS = ("t", "kind", "from_subtask", "to_subtask", "reason", "detail")

_RUN_FIELDS: dict[str, dict[str, str]] = {
    **{c: {"unit": "m" if i < 3 else "1", "frame": "B"} for i, c in enumerate(COMMANDED_COLUMNS)},
    **{
        c: {"unit": "N" if c.startswith("f") else "N*m", "frame": "S_in"}
        for c in INNER_WRENCH_COLUMNS
    },
    **{
        c: {"unit": "N" if c.startswith("f") else "N*m", "frame": "F"} for c in OUTER_WRENCH_COLUMNS
    },
    "fd": {"unit": "N", "frame": "E"},
    "fn": {"unit": "N", "frame": "E"},
    "subtask": {"unit": "1"},
    "alpha": {"unit": "1"},
    "step_time": {"unit": "s"},
    "demo_index": {"unit": "1"},
}

#: The handle's grip point C0, where the operator's hand holds it ({B}, m; C0 itself while
#: the hand is off) and whether it holds (1/0): optional ``run.parquet`` columns.
GRIP_COLUMNS = ("grip_x", "grip_y", "grip_z")
HAND_COLUMNS = ("hand_x", "hand_y", "hand_z")
HOLDS_COLUMN = "hand_holds"


def arm_of(run: Trajectory, path: str | Path | None = None) -> ArmModel | None:
    """The arm geometry stored with a run (None for runs written before it was stored, or
    whose joint columns are missing).

    Raises
    ------
    DataError
        If the stored geometry is malformed.
    """
    doc = run.meta.get("arm")
    if doc is None:
        return None
    try:
        arm = ArmModel.from_dict(doc) if isinstance(doc, dict) else None
    except ValueError as exc:
        raise DataError(f"posedyn.meta 'arm': {exc}", path) from None
    if arm is None:
        raise DataError("posedyn.meta 'arm' is not an object", path)
    return arm if all(c in run.data.columns for c in arm.columns) else None


#: Keys every ``metrics.json`` must have (besides the task metrics).
REQUIRED_METRIC_KEYS = (
    "schema",
    "planner",
    "scenario",
    "pipeline",
    "pipeline_sha256",
    "aborted",
    "duration_s",
)


@dataclass(frozen=True)
class RunInfo:
    """Who made a run and how it ended: stored in ``metrics.json`` and ``posedyn.meta``.

    Attributes
    ----------
    planner : str
        ``"ds"``, ``"dmp"``, ``"dmp-cartesian"``, ``"offline"``, …
    scenario : str
        Scenario name from the pipeline (``"nominal"``, ``"free-start"``, ``"interaction"``).
    pipeline : str
        Path of the pipeline file as given on the command line.
    pipeline_sha256 : str
        SHA-256 of the pipeline file's bytes (:func:`file_sha256`); ``compare`` refuses to
        mix runs whose pipelines differ.
    seed : int or None
        Random seed of the run's variations.
    aborted : bool
        Whether a safety stop ended the run.
    abort_reason : str or None
        One-line reason of the safety stop.
    wall_time_s : float
        Wall-clock time of the control loop, s (for the real-time factor).
    model : str or None
        Path of the model file (None for offline playback).
    model_sha256 : str or None
        SHA-256 of the model file.
    demo : str or None
        Path of the demonstration file.
    control_period : float or None
        Control period, s.
    command : str or None
        The command line that made the run.
    code_sha256 : str or None
        Content hash of the posedyn package that made the run
        (:func:`posedyn_cli.io.provenance.package_sha256`).
    environment : dict of str to str
        Library versions, BLAS kernel and CPU the run was made with
        (:func:`posedyn_cli.io.provenance.environment`).
    extra : dict
        Further JSON-serialisable facts (variations drawn from the seed, versions, …).
    """

    planner: str
    scenario: str
    pipeline: str
    pipeline_sha256: str
    seed: int | None = None
    aborted: bool = False
    abort_reason: str | None = None
    wall_time_s: float = math.nan
    model: str | None = None
    model_sha256: str | None = None
    demo: str | None = None
    control_period: float | None = None
    command: str | None = None
    code_sha256: str | None = None
    environment: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (NaN becomes None)."""
        return {k: _json_safe(v) for k, v in dataclasses.asdict(self).items()}


@dataclass
class RunDir:
    """A run directory read back by :func:`read_run_dir`.

    Attributes
    ----------
    path : Path
        The directory.
    metrics : dict
        The parsed ``metrics.json``.
    run : Trajectory or None
        ``run.parquet`` (None when read with ``load_tables=False``).
    events : pandas.DataFrame or None
        ``events.parquet`` (None when read with ``load_tables=False``).
    """

    path: Path
    metrics: dict[str, Any]
    run: Trajectory | None = None
    events: pd.DataFrame | None = None

    @property
    def rrd_path(self) -> Path:
        """Path of ``run.rrd``."""
        return self.path / RRD_FILE

    @property
    def planner(self) -> str:
        """Planner name."""
        return str(self.metrics["planner"])

    @property
    def scenario(self) -> str:
        """Scenario name."""
        return str(self.metrics["scenario"])

    @property
    def pipeline_sha256(self) -> str:
        """SHA-256 of the pipeline the run was made with."""
        return str(self.metrics["pipeline_sha256"])

    @property
    def aborted(self) -> bool:
        """Whether a safety stop ended the run."""
        return bool(self.metrics["aborted"])


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def events_frame(events: Sequence[Event] | pd.DataFrame) -> pd.DataFrame:
    """Return the events as a DataFrame with the ``events.parquet`` columns and dtypes.

    Parameters
    ----------
    events : sequence of Event, or DataFrame with the columns of ``EVENT_COLUMNS``
        Missing ``from_subtask``/``to_subtask`` default to -1, ``reason``/``detail`` to "".
    """
    if isinstance(events, pd.DataFrame):
        df = events.copy()
    else:
        df = pd.DataFrame([dataclasses.asdict(e) for e in events], columns=list(EVENT_COLUMNS))
    for c, default in (("from_subtask", -1), ("to_subtask", -1), ("reason", ""), ("detail", "")):
        if c not in df.columns:
            df[c] = default
    missing = [c for c in EVENT_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"events lack column(s) {', '.join(missing)}")
    df = df[list(EVENT_COLUMNS)].reset_index(drop=True)
    return df.astype(
        {
            "t": np.float64,
            "kind": str,
            "from_subtask": np.int64,
            "to_subtask": np.int64,
            "reason": str,
            "detail": str,
        }
    )


def write_run_dir(
    path: str | Path,
    run_df: pd.DataFrame,
    events: Sequence[Event] | pd.DataFrame,
    metrics: Mapping[str, Any],
    meta: RunInfo,
    rrd_writer: Callable[[Path], None],
    fields: Mapping[str, Mapping[str, str]] | None = None,
    arm: ArmModel | None = None,
) -> Path:
    """Write a complete run directory atomically.

    Parameters
    ----------
    path : path-like
        The run directory; an existing one is replaced only when everything is written.
    run_df : pandas.DataFrame
        One row per control period with (at least) the columns ``RUN_COLUMNS``.
    events : sequence of Event or DataFrame
        The events (see :func:`events_frame`).
    metrics : mapping
        Task metrics, normally :func:`posedyn_cli.metrics.compute_run_metrics`'s result;
        must hold ``duration_s``. NaN values are stored as null.
    meta : RunInfo
        Identity of the run and how it ended.
    rrd_writer : callable
        Called with the path where ``run.rrd`` must be written (inside the temporary
        directory), e.g. ``lambda p: write_run_rrd(p, ...)``.
    fields : mapping, optional
        Field metadata (``unit``, ``frame``) of extra columns, merged over the defaults.
    arm : ArmModel, optional
        The arm's drawable geometry, stored as ``arm`` in ``run.parquet``'s ``posedyn.meta``
        (its joint columns must be in ``run_df``; units rad or m are set here).

    Returns
    -------
    Path
        The run directory.

    Raises
    ------
    ValueError
        If ``run_df`` lacks columns, ``metrics`` lacks ``duration_s`` or the writer made no
        ``run.rrd`` (programming errors of the caller, not user errors).
    """
    missing = [c for c in (*RUN_COLUMNS, *(arm.columns if arm else ())) if c not in run_df.columns]
    if missing:
        raise ValueError(f"run_df lacks column(s) {', '.join(missing)}")
    if "duration_s" not in metrics:
        raise ValueError("metrics lack 'duration_s'")
    ev = events_frame(events)
    info = meta.as_dict()
    ordered = [*RUN_COLUMNS, *[c for c in run_df.columns if c not in RUN_COLUMNS]]
    data = run_df[ordered].reset_index(drop=True).copy()
    data["subtask"] = data["subtask"].astype(np.int64)
    run_meta = {**info, "subtasks": {str(k): v for k, v in SUBTASK_NAMES.items()}}
    duration = float(metrics["duration_s"])
    wall = meta.wall_time_s
    rtf = duration / wall if wall and math.isfinite(wall) and wall > 0 else math.nan
    doc = {
        "schema": METRICS_SCHEMA,
        **info,
        **{k: _json_safe(v) for k, v in metrics.items()},
        "real_time_factor": _json_safe(rtf),
    }
    target = Path(path)
    with atomic_directory(target, marker_writer("run")) as tmp:
        all_fields = {k: dict(v) for k, v in _RUN_FIELDS.items()}
        all_fields.update(
            {
                c: {"unit": "m", "frame": "B"}
                for c in (*GRIP_COLUMNS, *HAND_COLUMNS)
                if c in data.columns
            }
        )
        if HOLDS_COLUMN in data.columns:
            all_fields[HOLDS_COLUMN] = {"unit": "1"}
        for b in arm.bodies if arm else ():
            if b.column is not None:
                all_fields[b.column] = {"unit": "rad" if b.joint == "hinge" else "m"}
        for k, v in (fields or {}).items():
            all_fields.setdefault(k, {}).update(v)
        file_meta = run_meta if arm is None else {**run_meta, "arm": arm.as_dict()}
        write_trajectory(
            tmp / RUN_FILE, data, kind="run", meta=file_meta, wrench_frame="E", fields=all_fields
        )
        _write_events(tmp / EVENTS_FILE, ev, run_meta)
        (tmp / METRICS_FILE).write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
        rrd_writer(tmp / RRD_FILE)
        if not (tmp / RRD_FILE).is_file():
            raise ValueError(f"rrd_writer wrote no {RRD_FILE}")
    return target


def _write_events(path: Path, ev: pd.DataFrame, meta: Mapping[str, Any]) -> None:
    table = pa.Table.from_pandas(ev, preserve_index=False)
    units = {"t": b"s"}
    schema = pa.schema(
        [f.with_metadata({b"unit": units[f.name]}) if f.name in units else f for f in table.schema]
    ).with_metadata(
        {
            b"posedyn.schema": EVENTS_SCHEMA.encode(),
            b"posedyn.meta": json.dumps(dict(meta)).encode(),
        }
    )
    pq.write_table(pa.Table.from_arrays(table.columns, schema=schema), path)


def read_metrics(path: str | Path) -> dict[str, Any]:
    """Read and check a ``metrics.json`` file.

    Raises
    ------
    DataError
        If the file is missing, not JSON, of another schema, or lacks a required key.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError("no such file", path)
    try:
        doc = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"not valid JSON ({exc})", path) from None
    if not isinstance(doc, dict):
        raise DataError("expected a JSON object", path)
    if doc.get("schema") != METRICS_SCHEMA:
        raise DataError(f"schema is {doc.get('schema')!r}, expected {METRICS_SCHEMA!r}", path)
    missing = [k for k in REQUIRED_METRIC_KEYS if k not in doc]
    if missing:
        raise DataError(f"missing key(s) {', '.join(missing)}", path)
    return doc


def read_events(path: str | Path) -> pd.DataFrame:
    """Read and check an ``events.parquet`` file (columns and dtypes of ``EVENT_COLUMNS``)."""
    path = Path(path)
    table = read_parquet_table(path)
    schema = (table.schema.metadata or {}).get(b"posedyn.schema")
    if schema is not None and schema.decode(errors="replace") != EVENTS_SCHEMA:
        raise DataError(
            f"posedyn.schema is {schema.decode(errors='replace')!r}, expected {EVENTS_SCHEMA!r}",
            path,
        )
    df = table.to_pandas()
    missing = [c for c in EVENT_COLUMNS if c not in df.columns]
    if missing:
        raise DataError(f"missing column(s) {', '.join(missing)}", path)
    for c in ("t", "from_subtask", "to_subtask"):
        if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
            raise DataError(f"column {c!r} is {df[c].dtype}, expected numbers", path)
    for c in ("t", "from_subtask", "to_subtask"):
        if len(df) and not np.all(np.isfinite(df[c].to_numpy(np.float64))):
            raise DataError(f"column {c!r} has missing or non-finite values", path)
    return events_frame(df)


def read_run_dir(path: str | Path, load_tables: bool = True) -> RunDir:
    """Read and validate a run directory.

    Parameters
    ----------
    path : path-like
        The run directory.
    load_tables : bool
        Also read ``run.parquet`` and ``events.parquet`` (``compare`` needs only the
        metrics; the presence of every file is checked either way).

    Raises
    ------
    DataError
        A one-line message naming the directory and the missing or bad file.
    """
    path = Path(path)
    if not path.is_dir():
        raise DataError("not a run directory (no such directory)", path)
    for name in RUN_DIR_FILES:
        if not (path / name).is_file():
            raise DataError(
                f"run directory is missing {name} (expected {', '.join(RUN_DIR_FILES)}; "
                "written by 'posedyn reproduce')",
                path,
            )
    metrics = read_metrics(path / METRICS_FILE)
    if not load_tables:
        return RunDir(path=path, metrics=metrics)
    run = read_trajectory(path / RUN_FILE, kinds=("run",), min_rows=1, require=RUN_COLUMNS)
    events = read_events(path / EVENTS_FILE)
    return RunDir(path=path, metrics=metrics, run=run, events=events)


def _json_safe(v: Any) -> Any:
    """Turn numpy scalars/arrays into Python values and NaN/inf into None, recursively."""
    if isinstance(v, Mapping):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_safe(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_json_safe(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v
