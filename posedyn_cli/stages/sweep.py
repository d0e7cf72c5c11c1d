"""The ``sweep`` stage: reproductions over a design of pipeline keys × seeds, on Dask.

A sweep runs one planner on one scenario for every *point* of a design (a full grid of
values and/or a random design over pipeline keys such as ``cell.friction`` or
``control.admittance_c.stiffness``) and, at every point, ``repeats`` seeded repeats, each
one exactly repeat ``k`` of ``posedyn reproduce --repeats`` (seed ``seed + k``, the
``[reproduce.variations]`` drawn from it). The runs are the tasks of a Dask
``distributed`` cluster: the one at ``scheduler`` (``tcp://HOST:PORT``), or a
``LocalCluster`` of ``workers`` processes started for the sweep.

The sweep directory::

    SWEEP/sweep.json            the design (keys, points, seeds, inputs and their sha256)
    SWEEP/pipelines/p-XXX.toml  the pipeline of point XXX: the base file with its keys set
    SWEEP/p-XXX/rep-YY/         run directories, as reproduce writes them
    SWEEP/p-XXX/repeats.json    written once all repeats of the point are finished
    SWEEP/summary.md, .csv      ``compare`` over all points (one row per point)

so that ``posedyn reproduce --pipeline SWEEP/pipelines/p-XXX.toml --seed S --repeats R``
gives the same runs as the sweep's point XXX (only wall times and the command line
differ). Each run is written atomically by the worker that made it, so a sweep that
crashed or was interrupted is resumed by running the same command again: every run
already finished (a complete run directory of the same seed, pipeline, model and code)
is skipped. A worker that dies loses only the run it was making: the scheduler gives it
to another worker (``distributed.scheduler.allowed-failures`` times at most, then it is
reported lost and left for the next rerun).

Workers read the inputs and write the runs by path: on a real cluster the sweep
directory and the input files must be on a file system every worker sees at the same
paths. What ``-o SWEEP`` may be: new or empty, or a sweep directory of the same design
(resumed); anything else is refused before anything runs.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import shutil
import time
import tomllib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.config import PipelineFile
from posedyn_cli.errors import ConfigError, DataError, PosedynError
from posedyn_cli.io.atomic import atomic_path, clean_stale
from posedyn_cli.io.markers import OUTPUT_MARKER, write_output_marker
from posedyn_cli.io.outputs import check_output_dir, is_run_dir, writes_outputs
from posedyn_cli.io.provenance import package_sha256
from posedyn_cli.io.run_dir import METRICS_FILE, file_sha256
from posedyn_cli.io.toml_write import dumps
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.reproduce import (
    check_request,
    run_and_write,
    write_repeats_summary,
)
from posedyn_cli.stages.reproduce_run import RunRequest, load_run_planner
from posedyn_cli.task.config import load_reproduce_settings
from posedyn_cli.task.setup import task_settings_of

SWEEP_FILE = "sweep.json"
SWEEP_SCHEMA = "posedyn-sweep/1"
PIPELINES_DIR = "pipelines"
SUMMARY_MD = "summary.md"
SUMMARY_CSV = "summary.csv"
#: Most points and runs one sweep holds.
MAX_POINTS = 100_000
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class GridAxis:
    """A key and the values it takes in the full-factorial grid."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class RandomAxis:
    """A key drawn uniformly in ``[lo, hi]`` (in ``log`` space when ``log``)."""

    key: str
    lo: float
    hi: float
    log: bool = False


def parse_grid(spec: str) -> GridAxis:
    """``KEY=[v1, v2, ...]`` (a TOML array) as a grid axis.

    Raises
    ------
    ConfigError
        Not of that form, or an empty array.
    """
    key, _, text = spec.partition("=")
    key = key.strip()
    if not key or not text.strip():
        raise ConfigError(f"--grid {spec!r}: expected KEY=[VALUE, ...] (a TOML array)")
    try:
        values = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--grid {spec!r}: the values are not a TOML array ({exc})") from None
    if not isinstance(values, list) or not values:
        raise ConfigError(f"--grid {spec!r}: expected a non-empty TOML array of values")
    return GridAxis(key, tuple(values))


def parse_random(spec: str) -> RandomAxis:
    """``KEY=LO:HI`` (uniform) or ``KEY=log:LO:HI`` (log-uniform, LO > 0) as a random axis.

    Raises
    ------
    ConfigError
        Not of that form, bounds not finite, ``LO >= HI``, or ``LO <= 0`` with ``log``.
    """
    key, _, text = spec.partition("=")
    parts = text.split(":")
    log = len(parts) == 3 and parts[0].strip() == "log"
    nums = parts[1:] if log else parts
    try:
        lo, hi = (float(x) for x in nums)
    except ValueError:
        lo = hi = math.nan
    if (
        not key.strip()
        or len(nums) != 2
        or not (math.isfinite(lo) and math.isfinite(hi))
        or not lo < hi
        or (log and not lo > 0)
    ):
        raise ConfigError(
            f"--random {spec!r}: expected KEY=LO:HI or KEY=log:LO:HI with "
            "finite LO < HI (LO > 0 for log)"
        )
    return RandomAxis(key.strip(), lo, hi, log)


def design_points(
    grid: Sequence[GridAxis], randoms: Sequence[RandomAxis], samples: int, design_seed: int
) -> list[dict[str, Any]]:
    """The points of the design: each grid combination × each random sample.

    The random axes form a Latin hypercube of ``samples`` points (each axis split into
    ``samples`` equal strata, one draw per stratum, strata shuffled per axis), drawn from
    ``design_seed``. No axes give one point (the base pipeline).
    """
    keys = [a.key for a in grid] + [a.key for a in randoms]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise ConfigError(f"key {dup} is given twice in the design")
    combos = [
        dict(zip([a.key for a in grid], c, strict=True))
        for c in itertools.product(*(a.values for a in grid))
    ]
    if not randoms:
        return combos
    rng = np.random.default_rng([design_seed, 4099])
    draws: list[dict[str, Any]] = [{} for _ in range(samples)]
    for a in randoms:
        u = (rng.permutation(samples) + rng.uniform(size=samples)) / samples
        lo, hi = (math.log(a.lo), math.log(a.hi)) if a.log else (a.lo, a.hi)
        x = lo + u * (hi - lo)
        for d, v in zip(draws, np.exp(x) if a.log else x, strict=True):
            d[a.key] = float(v)
    return [{**c, **d} for c in combos for d in draws]


def set_key(doc: dict[str, Any], dotted: str, value: Any, where: Path) -> None:
    """Set ``doc[a][b]...`` for ``a.b...`` (an integer part indexes an array of tables).

    Raises
    ------
    ConfigError
        A part of the path before the last does not exist in the base pipeline.
    """
    parts = dotted.split(".")
    node: Any = doc
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise ConfigError(
                f"sweep key {dotted}: no table {'.'.join(parts[: i + 1])} in the base pipeline",
                where,
            )
    last = parts[-1]
    if isinstance(node, list) and last.isdigit() and int(last) < len(node):
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError(f"sweep key {dotted}: {'.'.join(parts[:-1])} is not a table", where)


def _absolute_paths(node: Any, base: Path) -> Any:
    """Relative strings that name a file beside the base pipeline, made absolute."""
    if isinstance(node, dict):
        return {k: _absolute_paths(v, base) for k, v in node.items()}
    if isinstance(node, list):
        return [_absolute_paths(v, base) for v in node]
    if isinstance(node, str) and node and not Path(node).is_absolute() and (base / node).is_file():
        return str((base / node).resolve())
    return node


def variant_text(base: PipelineFile, params: dict[str, Any]) -> str:
    """The TOML text of the base pipeline with ``params`` set (paths made absolute)."""
    doc = copy.deepcopy(base.data)
    for key, value in params.items():
        set_key(doc, key, value, base.path)
    return dumps(_absolute_paths(doc, base.base_dir.resolve()))


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    pipeline, demo : Path
        The base pipeline and demo 2.
    model : Path or None
        The model file (None for ``offline``).
    planner, scenario : str
        As for ``reproduce``.
    points : list of dict
        The design points: dotted pipeline key -> value.
    seed, repeats : int
        Repeat ``k`` of every point runs with seed ``seed + k``.
    control_period : float or None
        Overrides ``[cell].control_period``.
    """

    pipeline: Path
    demo: Path
    model: Path | None
    planner: str
    scenario: str
    points: list[dict[str, Any]]
    seed: int = 0
    repeats: int = 1
    control_period: float | None = None


@dataclass(frozen=True)
class SweepTask:
    """One run of the sweep (picklable: it goes to a Dask worker)."""

    request: RunRequest
    out: Path
    command: str | None
    point: str
    params: dict[str, Any]
    base_sha256: str
    base_pipeline: str = ""


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : Path
        The sweep directory.
    n_points, n_runs : int
        Size of the design.
    skipped : int
        Runs found finished and not run again.
    ran : int
        Runs made now.
    lost : list of str
        ``"<run dir>: <why>"`` for each run that failed or whose workers kept dying.
    aborted : list of str
        ``"<run dir>: <reason>"`` for each run a safety stop ended (written, marked).
    wall_time : float
        Seconds from the first task submitted to the last result.
    summary : str or None
        The Markdown table of ``compare`` over the sweep (None when no run finished).
    """

    out: Path
    n_points: int
    n_runs: int
    skipped: int = 0
    ran: int = 0
    lost: list[str] = field(default_factory=list)
    aborted: list[str] = field(default_factory=list)
    wall_time: float = 0.0
    summary: str | None = None


def point_id(i: int) -> str:
    """Name of point ``i`` (``p-000`` ...)."""
    return f"p-{i:03d}"


def run_name(k: int) -> str:
    """Name of repeat ``k`` of a point (``rep-00`` ...), as ``reproduce --repeats``."""
    return f"rep-{k:02d}"


def run_task(task: SweepTask) -> tuple[str, dict[str, Any], str | None]:
    """Make one run and write its directory (on a worker); its path, metrics, abort reason."""
    extra = {
        "sweep_point": task.point,
        "sweep_params": task.params,
        "sweep_base_pipeline": task.base_pipeline,
        "sweep_base_sha256": task.base_sha256,
    }
    path, metrics, reason = run_and_write(task.request, task.out, task.command, extra)
    return str(path), metrics, reason


def _design_doc(spec: SweepSpec, texts: list[str]) -> dict[str, Any]:
    return {
        "schema": SWEEP_SCHEMA,
        "pipeline": str(spec.pipeline),
        "pipeline_sha256": file_sha256(spec.pipeline),
        "demo": str(spec.demo),
        "demo_sha256": file_sha256(spec.demo),
        "model": None if spec.model is None else str(spec.model),
        "model_sha256": None if spec.model is None else file_sha256(spec.model),
        "planner": spec.planner,
        "scenario": spec.scenario,
        "control_period": spec.control_period,
        "seed": spec.seed,
        "repeats": spec.repeats,
        "points": [
            {"id": point_id(i), "params": p, "pipeline_sha256": _text_sha256(t)}
            for i, (p, t) in enumerate(zip(spec.points, texts, strict=True))
        ],
    }


def _text_sha256(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()


def _same_design(a: dict[str, Any], b: dict[str, Any]) -> bool:
    keys = (
        "schema",
        "pipeline_sha256",
        "demo_sha256",
        "model_sha256",
        "planner",
        "scenario",
        "control_period",
        "seed",
        "repeats",
        "points",
    )
    return all(
        json.dumps(a.get(k), sort_keys=True) == json.dumps(b.get(k), sort_keys=True) for k in keys
    )


def check_output_sweep_dir(out: Path, design: dict[str, Any], inputs: Sequence[Path | None]) -> str:
    """``"new"`` (new or empty) or ``"resume"`` (a sweep of the same design); else refuse.

    The ownership rule of :func:`posedyn_cli.io.outputs.check_output_dir`: a sweep
    directory is posedyn's when its ``.posedyn-output`` marker (kind ``sweep``) says so.

    Raises
    ------
    ConfigError
        ``out`` is the current directory or a parent of it, or is, holds or lies in an input.
    DataError
        ``out`` is a file, a symlink, holds something else, lies inside another posedyn
        output, or holds a sweep of another design.
    """
    clean_stale(out / SWEEP_FILE)
    state = check_output_dir(out, ("sweep",), inputs, what="posedyn sweep")
    if state in ("new", "empty"):
        return "new"
    names = sorted(os.listdir(out))
    try:
        old = json.loads((out / SWEEP_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        old = None
    if not isinstance(old, dict) or old.get("schema") != SWEEP_SCHEMA:
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        raise DataError(
            f"-o {out}: not a posedyn sweep directory (it holds {shown}); not "
            "used: give a new or empty directory, or a sweep to resume"
        )
    if not _same_design(old, design):
        raise DataError(
            f"-o {out}: holds a sweep of another design (inputs, planner, "
            "scenario, points or seeds differ); not resumed: give a new directory"
        )
    allowed = {
        SWEEP_FILE,
        PIPELINES_DIR,
        SUMMARY_MD,
        SUMMARY_CSV,
        *(p["id"] for p in design["points"]),
    }
    foreign = [n for n in names if n not in allowed and n != OUTPUT_MARKER]
    if foreign:
        raise DataError(
            f"-o {out}: the sweep directory also holds {foreign[0]}, which posedyn "
            "did not write; not resumed"
        )
    return "resume"


def _finished(
    run_dir: Path, request: RunRequest, pipeline_sha: str, model_sha: str | None, code_sha: str
) -> bool:
    if not is_run_dir(run_dir):
        return False
    try:
        m = json.loads((run_dir / METRICS_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return (
        m.get("seed") == request.seed
        and m.get("pipeline_sha256") == pipeline_sha
        and m.get("model_sha256") == model_sha
        and m.get("code_sha256") == code_sha
    )


def _check_point(path: Path, request: RunRequest) -> None:
    """The checks ``reproduce`` makes before it runs, on a point's pipeline: every table,
    the scenario, the control period against the physics step (the task's settings)."""
    task_settings_of(load_checked_pipeline(path), request.scenario, request.control_period)


@contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A Dask client of the cluster at ``scheduler``, or of a new LocalCluster.

    The LocalCluster's worker processes run one thread each, with one BLAS thread, and die
    with this process (``prctl(PR_SET_PDEATHSIG)`` on Linux, as the ``--repeats`` pool).
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            "posedyn sweep needs Dask: pip install 'posedyn[sweep]' (dask and distributed)"
        ) from None
    import logging

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    n = max(1, workers or os.cpu_count() or 1)
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            worker_dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        client.register_plugin(_die_with_parent_plugin())
        yield client


def _die_with_parent_plugin() -> Any:
    """A Dask worker plugin: the worker process dies with the process that started it."""
    from distributed import WorkerPlugin

    class DieWithParent(WorkerPlugin):
        idempotent = True
        name = "posedyn-die-with-parent"

        def setup(self, worker: Any) -> None:
            from posedyn_cli.stages.workers import die_with_parent

            die_with_parent(os.getppid())

    return DieWithParent()


@writes_outputs("out")
def run_sweep(
    spec: SweepSpec,
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    command: str | None = None,
    on_result: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run (or resume) a sweep and write its directory and summary.

    Parameters
    ----------
    spec : SweepSpec
        The design, the inputs and the seeds.
    out : Path
        The sweep directory.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``); default: a LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (default: the CPU count).
    client : dask.distributed.Client, optional
        Use this client instead (tests; a caller that manages its cluster).
    command : str, optional
        The command line, stored in every run's metadata.
    on_result : callable, optional
        Called with (runs done now, runs to do) after every finished or lost run.

    Raises
    ------
    ConfigError, DataError
        Before anything runs: bad options, keys or inputs, or an output that may not be used.
    """
    out = Path(out)
    if spec.repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {spec.repeats}")
    if not spec.points:
        raise ConfigError("the design has no points")
    if len(spec.points) > MAX_POINTS or len(spec.points) * spec.repeats > MAX_RUNS:
        raise ConfigError(
            f"the design has {len(spec.points):,} points x {spec.repeats} "
            f"repeats, above the limit of {MAX_RUNS:,} runs"
        )
    base_request = RunRequest(
        spec.pipeline,
        spec.demo,
        spec.model,
        spec.planner,
        spec.scenario,
        spec.seed,
        True,
        spec.control_period,
    )
    check_request(base_request)
    base = load_checked_pipeline(spec.pipeline)
    settings = load_reproduce_settings(base, spec.scenario)
    demo = read_trajectory(spec.demo, kinds=("demo", "trajectory"), min_rows=3)
    load_run_planner(base_request, demo, settings)
    texts = [variant_text(base, p) for p in spec.points]
    design = _design_doc(spec, texts)
    state = check_output_sweep_dir(out, design, (spec.pipeline, spec.demo, spec.model))
    # every point's pipeline is checked before anything is written or run
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for i, text in enumerate(texts):
            path = Path(tmp) / f"{point_id(i)}.toml"
            path.write_text(text)
            try:
                _check_point(path, base_request)
            except ConfigError as exc:
                # name the base pipeline and the keys, not the temporary file
                msg = str(exc)
                if exc.path is not None and msg.startswith(f"{exc.path}: "):
                    msg = msg[len(f"{exc.path}: ") :]
                raise ConfigError(
                    f"design point {point_id(i)} ({_params_text(spec.points[i])}): {msg}",
                    spec.pipeline,
                ) from None
    existed = os.path.lexists(out)
    if state == "new":
        out.mkdir(parents=True, exist_ok=True)
        write_output_marker(out, "sweep", files=False)
        with atomic_path(out / SWEEP_FILE) as tmp_path:
            tmp_path.write_text(json.dumps(design, indent=2) + "\n")
    try:
        return _sweep_into(
            out, spec, design, texts, base_request, scheduler, workers, client, command, on_result
        )
    except BaseException:
        # a sweep that wrote no run yet leaves nothing; finished runs stay, to be resumed
        if state == "new" and not any(is_run_dir(d) for d in out.glob("p-*/rep-*")):
            for entry in [out] if not existed else list(out.iterdir()):
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)
        raise


def _sweep_into(
    out: Path,
    spec: SweepSpec,
    design: dict[str, Any],
    texts: list[str],
    base_request: RunRequest,
    scheduler: str | None,
    workers: int | None,
    client: Any,
    command: str | None,
    on_result: Callable[[int, int], None] | None,
) -> SweepResult:
    pipelines = out / PIPELINES_DIR
    for i, text in enumerate(texts):
        path = pipelines / f"{point_id(i)}.toml"
        if not (path.is_file() and path.read_text() == text):
            with atomic_path(path) as tmp_path:
                tmp_path.write_text(text)
    code_sha = package_sha256()
    model_sha = None if spec.model is None else file_sha256(spec.model)
    base_sha = design["pipeline_sha256"]
    result = SweepResult(out, len(spec.points), len(spec.points) * spec.repeats)
    tasks: list[SweepTask] = []
    for i, params in enumerate(spec.points):
        pid = point_id(i)
        # absolute paths: a worker on another host has another working directory
        request = replace(
            base_request,
            pipeline=(pipelines / f"{pid}.toml").resolve(),
            demo=spec.demo.resolve(),
            model=None if spec.model is None else spec.model.resolve(),
        )
        for k in range(spec.repeats):
            run_request = replace(request, seed=spec.seed + k)
            run_dir = out / pid / run_name(k)
            if _finished(
                run_dir, run_request, design["points"][i]["pipeline_sha256"], model_sha, code_sha
            ):
                result.skipped += 1
                continue
            if os.path.lexists(run_dir) and not is_run_dir(run_dir):
                raise DataError(
                    f"{run_dir}: not a posedyn run directory; the sweep does not replace it"
                )
            tasks.append(
                SweepTask(
                    run_request,
                    run_dir.resolve(),
                    command,
                    pid,
                    params,
                    base_sha,
                    str(spec.pipeline),
                )
            )
    if tasks:
        _run_tasks(tasks, result, scheduler, workers, client, on_result)
    _write_point_summaries(out, spec, base_request)
    result.aborted = _aborted_runs(out, spec)
    if any((out / point_id(i)).is_dir() for i in range(len(spec.points))):
        from posedyn_cli.stages.compare import compare_runs

        comparison = compare_runs([out], out / SUMMARY_MD, csv=out / SUMMARY_CSV, owned=out)
        result.summary = comparison.table_markdown
    return result


def _params_text(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items()) or "base pipeline"


def _run_tasks(
    tasks: list[SweepTask],
    result: SweepResult,
    scheduler: str | None,
    workers: int | None,
    client: Any,
    on_result: Callable[[int, int], None] | None,
) -> None:
    from dask.distributed import as_completed

    def go(c: Any) -> None:
        tic = time.perf_counter()
        futures = {
            c.submit(
                run_task,
                t,
                pure=False,
                key=f"posedyn-run-{t.point}-{t.out.name}-{os.getpid()}-{id(t)}",
            ): t
            for t in tasks
        }
        for done, fut in enumerate(as_completed(futures), 1):
            task = futures[fut]
            try:
                fut.result()
                result.ran += 1
            except PosedynError as exc:
                result.lost.append(f"{task.out}: {exc}")
            except Exception as exc:  # noqa: BLE001 - a dead worker, a bug: the run is lost
                result.lost.append(f"{task.out}: {type(exc).__name__}: {exc}")
            if on_result is not None:
                on_result(done, len(tasks))
        result.wall_time = time.perf_counter() - tic

    if client is not None:
        go(client)
        return
    with dask_client(scheduler, workers) as c:
        go(c)


def _point_runs(out: Path, pid: str, repeats: int) -> list[Path]:
    return [out / pid / run_name(k) for k in range(repeats)]


def _write_point_summaries(out: Path, spec: SweepSpec, base_request: RunRequest) -> None:
    for i in range(len(spec.points)):
        pid = point_id(i)
        dirs = _point_runs(out, pid, spec.repeats)
        if not all(is_run_dir(d) for d in dirs):
            continue
        metrics = [json.loads((d / METRICS_FILE).read_text()) for d in dirs]
        request = replace(base_request, pipeline=out / PIPELINES_DIR / f"{pid}.toml")
        write_repeats_summary(out / pid / "repeats.json", request, dirs, metrics)


def _aborted_runs(out: Path, spec: SweepSpec) -> list[str]:
    found = []
    for i in range(len(spec.points)):
        for d in _point_runs(out, point_id(i), spec.repeats):
            if not is_run_dir(d):
                continue
            m = json.loads((d / METRICS_FILE).read_text())
            if m.get("aborted"):
                found.append(f"{d}: {m.get('abort_reason')}")
    return found
