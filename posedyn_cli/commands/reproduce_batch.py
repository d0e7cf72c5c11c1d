"""``posedyn reproduce-batch``: several planner × scenario rows of reproduce in one pool."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from posedyn_cli.commands.options import SEED, check_repeat_seeds, ranged
from posedyn_cli.errors import SimulationError
from posedyn_cli.workspace import CONTROL_PERIOD

_FILE = click.Path(dir_okay=False, path_type=Path)
MAX_REPEATS = 1000
MAX_JOBS = 256


@click.command(name="reproduce-batch")
@click.option("--pipeline", type=_FILE, required=True, help="Pipeline TOML, as for reproduce.")
@click.option(
    "--demo",
    type=_FILE,
    required=True,
    help="Demo 2 Parquet: played back by the offline planner; the metrics' reference.",
)
@click.option(
    "--row",
    "rows",
    type=(str, str, str, click.Path(file_okay=False, path_type=Path)),
    multiple=True,
    required=True,
    metavar="PLANNER SCENARIO MODEL OUTPUT",
    help="One reproduce row: planner (ds, dmp, offline), scenario, model file ('-' "
    "for none: offline) and run directory. Repeat for every row.",
)
@click.option("--seed", type=SEED, default=0, help="Seed of every row (repeat k: SEED + k).")
@click.option(
    "--repeats",
    type=click.IntRange(1, MAX_REPEATS),
    default=1,
    help="Seeded variations per row, into OUTPUT/rep-XX with OUTPUT/repeats.json.",
)
@click.option(
    "--jobs",
    type=click.IntRange(1, MAX_JOBS),
    default=None,
    help="Worker processes shared by all rows. Default: the CPU count.",
)
@click.option(
    "--control-period",
    type=ranged(CONTROL_PERIOD),
    default=None,
    help="Control period, s. Default: [cell].control_period.",
)
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Show a progress bar. Default: when stderr is a terminal.",
)
@click.option(
    "--allow-aborted",
    is_flag=True,
    default=False,
    help="As for reproduce: exit 0 when a safety stop aborted a run, and let it "
    "replace a previous run without aborts.",
)
def command(
    pipeline: Path,
    demo: Path,
    rows: tuple[tuple[str, str, str, Path], ...],
    seed: int,
    repeats: int,
    jobs: int | None,
    control_period: float | None,
    progress: bool | None,
    allow_aborted: bool,
) -> None:
    """Run several reproduce rows with one pool of worker processes.

    Each --row gives what `posedyn reproduce --planner P --scenario S --model M -o OUTPUT`
    with the same --seed and --repeats gives; the runs of all rows share the workers.
    Every output is checked before any run, and all are put in place when all runs end.
    """
    check_repeat_seeds(seed, repeats)
    # the stages import numpy, MuJoCo and numba: not for --help
    from posedyn_cli.stages.reproduce import command_line, format_summary
    from posedyn_cli.stages.reproduce_batch import BatchRow, reproduce_batch

    batch = [BatchRow(p, s, None if m == "-" else Path(m), o) for p, s, m, o in rows]
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    on_done = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(batch) * repeats, unit="run", desc="reproduce", leave=False)

        def on_done() -> None:
            bar.update(1)

    try:
        results = reproduce_batch(
            pipeline,
            demo,
            batch,
            seed=seed,
            repeats=repeats,
            control_period=control_period,
            jobs=jobs,
            command=command_line(),
            on_run_done=on_done,
            allow_aborted=allow_aborted,
        )
    finally:
        if bar is not None:
            bar.close()
    aborted = [a for r in results for a in r.aborted]
    for r in results:
        click.echo(format_summary(r))
    kept = [r.kept for r in results if r.kept is not None]
    if aborted and allow_aborted:
        click.echo("aborted (saved, marked aborted): " + "; ".join(aborted), err=True)
    elif aborted and kept:
        raise SimulationError(
            f"run(s) aborted (saved beside, marked aborted; the previous "
            f"runs in {', '.join(map(str, kept))} are kept, --allow-aborted "
            "replaces them): " + "; ".join(aborted)
        )
    elif aborted:
        raise SimulationError("run(s) aborted (saved, marked aborted): " + "; ".join(aborted))
