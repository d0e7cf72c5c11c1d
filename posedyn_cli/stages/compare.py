"""``compare``: turn run directories into planner × scenario tables and check golden metrics.

The stage reads the run directories, refuses outputs it must not write, calls the report
(:mod:`posedyn_cli.report`: rows in :mod:`~posedyn_cli.report.statistics`, tables in
:mod:`~posedyn_cli.report.tables` and :mod:`~posedyn_cli.report.document`, golden metrics
in :mod:`~posedyn_cli.report.golden`) and writes its outputs atomically, all or none.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.golden import DEFAULT_K, read_golden, write_golden
from posedyn_cli.io.outputs import check_output_file, claim_output
from posedyn_cli.io.run_dir import RUN_DIR_FILES, read_run_dir
from posedyn_cli.report.columns import GOLDEN_KEYS
from posedyn_cli.report.document import markdown_document, side_by_side_document
from posedyn_cli.report.golden import (
    GOLDEN_HEADER,
    GoldenReport,
    check_golden,
    golden_meta,
    golden_rows,
    run_environment_differences,
)
from posedyn_cli.report.statistics import (
    Row,
    aggregate,
    check_pipelines,
    expand_run_dirs,
    split_chains,
)
from posedyn_cli.report.tables import (
    aborted_table,
    left_out_table,
    result_frame,
    results_table,
    side_by_side_table,
)

# GOLDEN_KEYS, aggregate, check_golden, expand_run_dirs and run_environment_differences
# are also imported from here by tests and scripts (scripts/drift_table.py,
# scripts/golden_table.py); their home is posedyn_cli.report.
__all__ = [
    "GOLDEN_KEYS",
    "Comparison",
    "aggregate",
    "check_golden",
    "compare_runs",
    "expand_run_dirs",
    "run_environment_differences",
]


@dataclass
class Comparison:
    """The result of :func:`compare_runs`."""

    rows: list[Row]
    markdown: str
    table_markdown: str
    frame: pd.DataFrame
    golden: GoldenReport | None = None
    golden_written: Path | None = None


def _check_outputs(
    outputs: dict[str, str | Path | None],
    inputs: Sequence[str | Path | None],
    owned: str | Path | None = None,
) -> None:
    """Refuse outputs that are inputs, directories, unwritable, or given twice."""
    _check_distinct(outputs)
    for option, path in outputs.items():
        if path is not None:
            check_output_file(path, inputs, option=option, owned=owned)


def _check_distinct(outputs: dict[str, str | Path | None]) -> None:
    given: list[tuple[str, Path]] = []
    for option, path in outputs.items():
        if path is None:
            continue
        for other_option, other in given:
            if Path(path).resolve() == other.resolve():
                raise ConfigError(
                    f"{option} {path}: the same file as {other_option}; give "
                    "each output its own path"
                )
        given.append((option, Path(path)))


def compare_runs(
    run_dirs: Sequence[str | Path],
    output: str | Path,
    csv: str | Path | None = None,
    parquet: str | Path | None = None,
    golden: str | Path | None = None,
    write_golden_to: str | Path | None = None,
    k: float = DEFAULT_K,
    golden_only_present: bool = False,
    allow_pipeline_change: bool = False,
    allow_code_change: bool = False,
    side_by_side: bool = False,
    owned: str | Path | None = None,
) -> Comparison:
    """Read run directories, write the comparison files and check or write golden metrics.

    Parameters
    ----------
    run_dirs : sequence of path-like
        Run directories written by ``reproduce``, or directories of repeats
        (:func:`~posedyn_cli.report.statistics.expand_run_dirs`).
    output : path-like
        The Markdown comparison.
    csv, parquet : path-like, optional
        The table for tools (columns of :func:`~posedyn_cli.report.tables.result_frame`).
    golden : path-like, optional
        A golden-metrics file to check; the result is in ``Comparison.golden`` (the caller
        decides the exit code).
    write_golden_to : path-like, optional
        Write a golden-metrics file from these runs instead.
    k : float
        With ``write_golden_to``: the tolerance factor recorded in the file
        (:meth:`posedyn_cli.io.golden.Expectation.tolerance`).
    golden_only_present : bool
        Check only the golden rows that these runs cover (the others are noted).
    allow_pipeline_change, allow_code_change : bool
        See :func:`posedyn_cli.report.golden.check_golden`.
    side_by_side : bool
        Runs of different pipeline files are allowed: each file's runs are a chain, and
        the Markdown puts the chains side by side in one table
        (:func:`~posedyn_cli.report.tables.side_by_side_table`); the CSV/Parquet frame gets
        a ``chain`` column. No golden check or write then.
    owned : path-like, optional
        A posedyn output directory the caller holds and writes into (a sweep's summary):
        the outputs may lie in it, and the caller's lock covers them.

    Raises
    ------
    DataError
        A run directory is missing files or is malformed, runs of different pipelines are
        mixed, or the golden file is malformed. Nothing is written then.
    """
    outputs = {"-o": output, "--csv": csv, "--parquet": parquet, "--write-golden": write_golden_to}
    _check_distinct(outputs)
    with contextlib.ExitStack() as claims:
        if owned is None:
            for option, path in outputs.items():
                if path is not None:
                    claims.enter_context(claim_output(Path(path), option))
        return _compare_runs(
            run_dirs,
            outputs,
            golden,
            k,
            golden_only_present,
            allow_pipeline_change,
            allow_code_change,
            side_by_side,
            owned,
        )


def _compare_runs(
    run_dirs: Sequence[str | Path],
    outputs: dict[str, str | Path | None],
    golden: str | Path | None,
    k: float,
    golden_only_present: bool,
    allow_pipeline_change: bool,
    allow_code_change: bool,
    side_by_side: bool,
    owned: str | Path | None,
) -> Comparison:
    output, csv, parquet = outputs["-o"], outputs["--csv"], outputs["--parquet"]
    write_golden_to = outputs["--write-golden"]
    assert output is not None
    if not run_dirs:
        raise DataError("no run directories given")
    if not (k > 0 and math.isfinite(k)):
        raise ValueError("k must be finite and > 0")
    given_dirs = list(run_dirs)
    run_dirs = expand_run_dirs(run_dirs)
    seen: dict[Path, str | Path] = {}
    for p in run_dirs:
        key = Path(p).resolve()
        if key in seen:
            raise DataError(
                f"run directory given twice ({seen[key]} and {p}): each run must count once"
            )
        seen[key] = p
    runs = [read_run_dir(p, load_tables=False) for p in run_dirs]
    if side_by_side and (golden is not None or write_golden_to is not None):
        raise ConfigError(
            "--side-by-side compares chains of different pipelines; check or "
            "write golden metrics one chain at a time"
        )
    if not side_by_side:
        check_pipelines(runs)
    gfile = read_golden(golden, GOLDEN_KEYS) if golden is not None else None
    _check_outputs(
        outputs,
        [golden, *given_dirs, *run_dirs, *[Path(p) / f for p in run_dirs for f in RUN_DIR_FILES]],
        owned,
    )
    if side_by_side:
        chains = split_chains(runs)
        rows = [r for c in chains for r in c.rows]
        doc = side_by_side_document(chains)
        frame = pd.concat(
            [result_frame(c.rows).assign(chain=c.label) for c in chains], ignore_index=True
        )
        table_md = side_by_side_table(chains)
    else:
        rows = aggregate(runs)
        doc = markdown_document(rows, runs)
        frame = result_frame(rows)
        table_md = results_table(rows) + "\n\n" + aborted_table(rows)
        if any(r.left_out for r in rows):
            table_md += "\n\n" + left_out_table(rows)
    expectations = golden_rows(rows) if write_golden_to is not None else []  # before any write
    # all outputs are written to temporary files first and renamed only when every one of
    # them was written: a failure leaves none of them, not a mixed set
    with contextlib.ExitStack() as stack:
        stack.enter_context(atomic_path(Path(output))).write_text(doc)
        if csv is not None:
            frame.to_csv(stack.enter_context(atomic_path(Path(csv))), index=False)
        if parquet is not None:
            frame.to_parquet(stack.enter_context(atomic_path(Path(parquet))), index=False)
    result = Comparison(rows=rows, markdown=doc, table_markdown=table_md, frame=frame)
    if gfile is not None:
        result.golden = check_golden(
            rows,
            gfile,
            runs,
            only_present=golden_only_present,
            allow_pipeline_change=allow_pipeline_change,
            allow_code_change=allow_code_change,
        )
    if write_golden_to is not None:
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        result.golden_written = write_golden(
            write_golden_to, expectations, meta=golden_meta(runs, k, stamp), header=GOLDEN_HEADER
        )
    return result
