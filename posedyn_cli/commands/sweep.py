"""``posedyn sweep``: reproductions over a design of pipeline keys × seeds on a Dask cluster."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from posedyn_cli.commands.options import SEED, PlannerChoice, check_repeat_seeds, ranged
from posedyn_cli.errors import SimulationError
from posedyn_cli.workspace import CONTROL_PERIOD

_FILE = click.Path(dir_okay=False, path_type=Path)


@click.command(name="sweep")
@click.option(
    "--pipeline",
    type=_FILE,
    required=True,
    help="The base pipeline TOML; every design point sets some of its keys.",
)
@click.option(
    "--model",
    type=_FILE,
    default=None,
    help="Model file from `posedyn fit` (model-ds for --planner ds, model-dmp for dmp).",
)
@click.option(
    "--demo",
    type=_FILE,
    required=True,
    help="Demo 2 Parquet: played back by --planner offline; the metrics' reference.",
)
@click.option("--planner", type=PlannerChoice(), required=True)
@click.option("--scenario", required=True, help="Name of a [scenarios.NAME] table.")
@click.option(
    "--grid",
    "grids",
    multiple=True,
    metavar="KEY=[V1, V2, ...]",
    help="A grid axis: a dotted pipeline key and a TOML array of its values, e.g. "
    "'cell.friction=[0.05, 0.1, 0.2]' (an integer part indexes an array of "
    "tables: scenarios.interaction.interactions.0.at). Axes multiply.",
)
@click.option(
    "--random",
    "randoms",
    multiple=True,
    metavar="KEY=LO:HI | KEY=log:LO:HI",
    help="A random axis, uniform (or log-uniform) in [LO, HI]: --samples points "
    "of a Latin hypercube over all random axes (times the grid).",
)
@click.option(
    "--samples",
    type=click.IntRange(1, 100_000),
    default=10,
    help="Points of the random design (with --random).",
)
@click.option("--design-seed", type=SEED, default=0, help="Seed of the random design.")
@click.option(
    "--seed",
    type=SEED,
    default=0,
    help="Repeat k of every point runs with seed SEED + k (as reproduce --repeats).",
)
@click.option(
    "--repeats",
    type=click.IntRange(1, 10_000),
    default=1,
    help="Seeded repeats per point (noise, operator timing and pull, friction).",
)
@click.option(
    "--control-period",
    type=ranged(CONTROL_PERIOD),
    default=None,
    help="Control period, s. Default: [cell].control_period.",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="tcp://HOST:PORT",
    help="Address of a running Dask scheduler (`dask scheduler`, `dask worker "
    "tcp://HOST:PORT`). Default: a LocalCluster of --workers processes.",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=None,
    help="Worker processes of the LocalCluster. Default: the CPU count.",
)
@click.option(
    "-o",
    "--output",
    "output",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Sweep directory: new or empty, or a sweep of the same design to resume "
    "(finished runs are skipped).",
)
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Show a progress bar. Default: when stderr is a terminal.",
)
def command(
    pipeline: Path,
    model: Path | None,
    demo: Path,
    planner: str,
    scenario: str,
    grids: tuple[str, ...],
    randoms: tuple[str, ...],
    samples: int,
    design_seed: int,
    seed: int,
    repeats: int,
    control_period: float | None,
    scheduler: str | None,
    workers: int | None,
    output: Path,
    progress: bool | None,
) -> None:
    """Run reproduce over a design of pipeline keys x seeds on a Dask cluster.

    Every point of the design (the --grid axes multiplied, times --samples draws of the
    --random axes) gets its own pipeline, OUTPUT/pipelines/p-XXX.toml, and --repeats runs
    in OUTPUT/p-XXX/rep-YY with OUTPUT/p-XXX/repeats.json, exactly as `posedyn reproduce
    --pipeline OUTPUT/pipelines/p-XXX.toml --seed SEED --repeats N` makes them. Rerunning
    the same command resumes: finished runs are skipped. Ends with `compare` over all
    points (OUTPUT/summary.md, summary.csv), one row per point. Exits 1 when a run was
    lost (the next rerun makes it); aborted runs are results of the study: written,
    marked aborted and counted in the table.
    """
    check_repeat_seeds(seed, repeats)
    # the stages import numpy, MuJoCo and numba: not for --help
    from posedyn_cli.stages.reproduce import command_line
    from posedyn_cli.stages.sweep import (
        SweepSpec,
        design_points,
        parse_grid,
        parse_random,
        run_sweep,
    )

    points = design_points(
        [parse_grid(g) for g in grids], [parse_random(r) for r in randoms], samples, design_seed
    )
    spec = SweepSpec(
        pipeline, demo, model, planner, scenario, points, seed, repeats, control_period
    )
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    on_result = None
    if show:
        from tqdm import tqdm

        def on_result(done: int, total: int) -> None:
            nonlocal bar
            if bar is None:
                bar = tqdm(total=total, unit="run", desc="sweep", leave=False)
            bar.update(done - bar.n)

    try:
        result = run_sweep(
            spec,
            output,
            scheduler=scheduler,
            workers=workers,
            command=command_line(),
            on_result=on_result,
        )
    finally:
        if bar is not None:
            bar.close()
    if result.summary is not None:
        click.echo(result.summary)
    click.echo(
        f"\n{result.out}: {result.n_points} point(s) x {repeats} repeat(s) = "
        f"{result.n_runs} runs; {result.ran} run now in {result.wall_time:.1f} s, "
        f"{result.skipped} finished before, {len(result.lost)} lost, "
        f"{len(result.aborted)} aborted (kept, in the table)"
    )
    if result.summary is not None:
        click.echo(f"wrote {result.out / 'summary.md'}, {result.out / 'summary.csv'}")
    if result.lost:
        raise SimulationError(
            f"{len(result.lost)} run(s) lost (rerun the same command to make "
            f"them): " + "; ".join(result.lost[:3])
        )
