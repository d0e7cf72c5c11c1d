"""``posedyn compare``: planner × scenario tables from run directories, golden checks."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import ranged
from posedyn_cli.errors import DataError
from posedyn_cli.io.golden import DEFAULT_K
from posedyn_cli.ranges import Range

#: ``--tolerance-factor``: k of the golden tolerances (k standard deviations).
TOLERANCE_FACTOR = Range(
    0.0, 1000.0, "1", "standard deviations: 1000 sd would pass anything", min_open=True
)

_FILE = click.Path(dir_okay=False, path_type=Path)


@click.command(name="compare")
@click.argument(
    "run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False, path_type=Path)
)
@click.option(
    "-o",
    "--output",
    type=_FILE,
    required=True,
    help="Markdown comparison to write (results, aborted runs, the paper's figures).",
)
@click.option(
    "--csv",
    "csv_path",
    type=_FILE,
    default=None,
    help="Also write the table as CSV (one line per planner x scenario).",
)
@click.option(
    "--parquet", "parquet_path", type=_FILE, default=None, help="Also write the table as Parquet."
)
@click.option(
    "--golden",
    type=_FILE,
    default=None,
    help="Golden-metrics TOML to check (e.g. datasets/golden/metrics.toml); exit 1 "
    "with a diff when a metric is out of tolerance.",
)
@click.option(
    "--write-golden",
    type=_FILE,
    default=None,
    help="Write a golden-metrics TOML from these runs, tolerances from their spread.",
)
@click.option(
    "--golden-rows",
    type=click.Choice(["all", "present"]),
    default="all",
    help="With --golden: 'all' fails golden rows that have no runs; 'present' checks "
    "only the planner x scenario rows these runs cover.",
)
@click.option(
    "--tolerance-factor",
    "k",
    type=ranged(TOLERANCE_FACTOR),
    default=DEFAULT_K,
    show_default=True,
    help="With --write-golden: k of the tolerances, k x sd x sqrt(1/m + 1/n) for a "
    "check over m runs of a golden mean over n (never below the metric's "
    "resolution).",
)
@click.option(
    "--allow-pipeline-change",
    is_flag=True,
    help="With --golden: runs of another pipeline file than the golden file's are "
    "a note, not a failure.",
)
@click.option(
    "--side-by-side",
    is_flag=True,
    help="Runs of different pipeline files (e.g. make paper's and make demo's): "
    "each file's runs are a chain, shown side by side in one table.",
)
@click.option(
    "--allow-code-change",
    is_flag=True,
    help="With --golden: runs made by other code than the installed posedyn are a "
    "note, not a failure.",
)
def command(
    run_dirs: tuple[Path, ...],
    output: Path,
    csv_path: Path | None,
    parquet_path: Path | None,
    golden: Path | None,
    write_golden: Path | None,
    golden_rows: str,
    k: float,
    allow_pipeline_change: bool,
    side_by_side: bool,
    allow_code_change: bool,
) -> None:
    """Compare run directories of `posedyn reproduce`: one row per planner x scenario.

    A RUN_DIR of `reproduce --repeats N` (holding rep-XX run directories) stands for all
    its repeats. Prints the Markdown results table and writes OUTPUT (plus CSV/Parquet if
    asked). Aborted runs are counted and listed, not averaged in. Runs of different
    pipeline files cannot be mixed in one table, except side by side (--side-by-side).
    """
    if golden is not None and write_golden is not None:
        raise click.UsageError("give either --golden (check) or --write-golden (make), not both")
    from posedyn_cli.stages.compare import compare_runs

    result = compare_runs(
        run_dirs,
        output,
        csv=csv_path,
        parquet=parquet_path,
        golden=golden,
        write_golden_to=write_golden,
        k=k,
        golden_only_present=golden_rows == "present",
        allow_pipeline_change=allow_pipeline_change,
        allow_code_change=allow_code_change,
        side_by_side=side_by_side,
    )
    click.echo(result.table_markdown)
    click.echo(f"\nwrote {output}" + "".join(f", {p}" for p in (csv_path, parquet_path) if p))
    if result.golden_written is not None:
        click.echo(f"wrote golden metrics {result.golden_written}")
    if result.golden is not None:
        report = result.golden
        for line in report.lines():
            click.echo(line, err=not report.ok)
        if not report.ok:
            n = report.n_failed
            raise DataError(
                f"{n} golden check(s) failed against {golden}; if the change is intended, "
                f"regenerate it from runs of the new code: `make golden-update` (the full "
                f"chain, then posedyn compare RUN_DIR... -o {output} --write-golden {golden})"
            )
