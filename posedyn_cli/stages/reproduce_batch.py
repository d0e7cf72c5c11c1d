"""``reproduce-batch``: several ``reproduce`` rows (planner × scenario) in one worker pool.

Row ``i`` gives exactly what ``posedyn reproduce --planner P --scenario S --model M -o OUT
--seed SEED --repeats N`` gives (the same seeds, the same run and repeats directories,
the same rules for what an output may replace and for aborted runs), but the runs of all
rows are the tasks of one pool of worker processes: no core waits for the last repeats
of a row while other rows have runs to do, and the inputs are read and the JIT kernels
loaded once per worker instead of once per row. Every output is checked before any run;
the rows' directories are staged and put in place only when all runs have finished (a
failure or an interrupt leaves every output as it was).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from posedyn_cli.errors import ConfigError
from posedyn_cli.io.atomic import staged_directory
from posedyn_cli.io.markers import marker_writer
from posedyn_cli.io.outputs import check_output_run_dir, claim_output
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.reproduce import (
    ReproduceResult,
    _mold_path,
    _run_files,
    _target,
    _write,
    check_request,
    run_and_write,
    write_repeats_summary,
)
from posedyn_cli.stages.reproduce_run import RunOutcome, RunRequest, load_run_planner, simulate
from posedyn_cli.stages.workers import worker_pool
from posedyn_cli.task.config import load_reproduce_settings


@dataclass(frozen=True)
class BatchRow:
    """One row of a batch: a planner on a scenario, into its own output directory."""

    planner: str
    scenario: str
    model: Path | None
    out: Path


def _repeat(args: tuple[RunRequest, Path, str | None]) -> tuple[dict[str, Any], str | None]:
    request, out, command = args
    _, metrics, reason = run_and_write(request, out, command)
    return metrics, reason


def _single(request: RunRequest) -> RunOutcome:
    return simulate(request)


def _task(args: tuple[str, Any]) -> tuple[str, Any]:
    kind, payload = args
    return kind, (_repeat(payload) if kind == "repeat" else _single(payload))


def reproduce_batch(
    pipeline: Path,
    demo: Path,
    rows: Sequence[BatchRow],
    seed: int = 0,
    repeats: int = 1,
    control_period: float | None = None,
    jobs: int | None = None,
    command: str | None = None,
    on_run_done: Callable[[], None] | None = None,
    allow_aborted: bool = False,
) -> list[ReproduceResult]:
    """Run every row's reproduction(s) in one worker pool; one result per row, in order.

    Parameters are those of :func:`posedyn_cli.stages.reproduce.reproduce`, with ``rows``
    in place of its planner, scenario, model and output; ``on_run_done`` is called once
    per finished run of any row.

    Raises
    ------
    ConfigError, DataError
        Before anything runs: a bad option, table or input of any row, two rows with one
        output, or an output that may not be replaced.
    """
    if not rows:
        raise ConfigError("no rows given (--row PLANNER SCENARIO MODEL OUTPUT)")
    if repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    pipeline, demo = Path(pipeline), Path(demo)
    seen: dict[Path, Path] = {}
    for row in rows:
        key = Path(row.out).resolve()
        if key in seen:
            raise ConfigError(
                f"--row output {row.out} is given twice; each row needs its own output directory"
            )
        seen[key] = row.out
    keys = sorted(seen)
    for outer in keys:
        for inner in keys:
            if inner != outer and outer in inner.parents:
                raise ConfigError(
                    f"--row output {seen[inner]} lies inside the output {seen[outer]} of "
                    "another row; give each row a directory of its own, side by side"
                )
    with contextlib.ExitStack() as claims:
        for row in rows:
            claims.enter_context(claim_output(row.out, "--row"))
        demo_traj = read_trajectory(demo, kinds=("demo", "trajectory"), min_rows=3)
        pipe = load_checked_pipeline(pipeline)
        requests = []
        for row in rows:
            request = RunRequest(
                pipeline, demo, row.model, row.planner, row.scenario, seed, False, control_period
            )
            try:
                check_request(request)
                load_run_planner(request, demo_traj, load_reproduce_settings(pipe, row.scenario))
            except ConfigError as exc:
                raise ConfigError(
                    f"--row {row.planner} {row.scenario} {row.model or '-'} {row.out}: {exc}"
                ) from None
            _run_files(request.pipeline, request.demo, request.model)
            check_output_run_dir(row.out, _inputs(request))
            requests.append(request)
        workers = max(1, min(len(rows) * repeats, jobs or os.cpu_count() or 1))
        tasks: list[tuple[str, Any]]
        with contextlib.ExitStack() as stack:
            if repeats == 1:
                tasks = [("single", r) for r in requests]
            else:
                staged = [
                    stack.enter_context(staged_directory(row.out, marker_writer("repeats")))
                    for row in rows
                ]
                tasks = [
                    (
                        "repeat",
                        (replace(r, seed=seed + k, vary=True), s.path / f"rep-{k:02d}", command),
                    )
                    for r, s in zip(requests, staged, strict=True)
                    for k in range(repeats)
                ]
            if workers == 1:
                done = []
                for t in tasks:
                    done.append(_task(t))
                    if on_run_done is not None:
                        on_run_done()
            else:
                with worker_pool(workers) as pool:
                    done = []
                    # imap keeps the order of the tasks (results come back as they are ready)
                    for r in pool.imap(_task, tasks, chunksize=1):
                        done.append(r)
                        if on_run_done is not None:
                            on_run_done()
            if repeats == 1:
                return [
                    _put_single(row, request, outcome, command, allow_aborted)
                    for row, request, (_, outcome) in zip(rows, requests, done, strict=True)
                ]
            results = []
            for i, (row, request, s) in enumerate(zip(rows, requests, staged, strict=True)):
                mine = [payload for _, payload in done[i * repeats : (i + 1) * repeats]]
                any_aborted = any(reason is not None for _, reason in mine)
                s.target, kept = _target(
                    Path(row.out), any_aborted, allow_aborted, _inputs(request)
                )
                dirs = [s.target / f"rep-{k:02d}" for k in range(repeats)]
                metrics = [m for m, _ in mine]
                aborted = [
                    f"{d}: {reason}"
                    for d, (_, reason) in zip(dirs, mine, strict=True)
                    if reason is not None
                ]
                write_repeats_summary(s.path / "repeats.json", request, dirs, metrics)
                results.append(ReproduceResult(dirs, metrics, aborted, kept))
        return results


def _inputs(request: RunRequest) -> tuple[Path | None, ...]:
    return (request.pipeline, request.demo, request.model, _mold_path(request.pipeline))


def _put_single(
    row: BatchRow,
    request: RunRequest,
    outcome: RunOutcome,
    command: str | None,
    allow_aborted: bool,
) -> ReproduceResult:
    aborted = outcome.end_state == "aborted"
    target, kept = _target(Path(row.out), aborted, allow_aborted, _inputs(request))
    path = _write(target, request, outcome, command)
    metrics = json.loads((path / "metrics.json").read_text())
    return ReproduceResult(
        [path], [metrics], [f"{path}: {outcome.abort_reason}"] if aborted else [], kept
    )
