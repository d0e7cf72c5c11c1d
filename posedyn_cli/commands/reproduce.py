"""``posedyn reproduce``: the contact task in the MuJoCo cell under a scenario (paper §3.2)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from posedyn_cli.commands.options import MOLD_POSE, SEED, PlannerChoice, check_repeat_seeds, ranged
from posedyn_cli.commands.robot_options import robot_options
from posedyn_cli.errors import ConfigError, SimulationError
from posedyn_cli.workspace import CONTROL_PERIOD

_FILE = click.Path(dir_okay=False, path_type=Path)
#: Most repeats and worker processes one command runs.
MAX_REPEATS = 1000
MAX_JOBS = 256


@click.command(name="reproduce")
@click.option(
    "--pipeline",
    type=_FILE,
    required=True,
    help="Pipeline TOML: [mold], [cell], [operator], [reproduce], "
    "[control.admittance_c], [control.interaction], [supervisor], "
    "[scenarios.*], optional [metrics].",
)
@click.option(
    "--model",
    type=_FILE,
    default=None,
    help="Model file from `posedyn fit`: model-ds for --planner ds, model-dmp for "
    "--planner dmp (not used by offline).",
)
@click.option(
    "--demo",
    type=_FILE,
    required=True,
    help="Demo 2 Parquet: played back by --planner offline; the metrics' reference.",
)
@click.option(
    "--planner",
    type=PlannerChoice(),
    required=True,
    help="ds: pose DS (time-invariant); dmp: DMP (time-driven); offline: the demo "
    "played back against time.",
)
@click.option(
    "--scenario",
    required=True,
    help="Name of a [scenarios.NAME] table (nominal, free-start, interaction, ...).",
)
@click.option(
    "-o",
    "--output",
    "output",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Run directory to write, replaced atomically; an existing one is replaced "
    "only if posedyn wrote it (a run or repeats directory) or it is empty.",
)
@click.option("--seed", type=SEED, default=0, help="Seed of the sensor noise (and variations).")
@click.option(
    "--repeats",
    type=click.IntRange(1, MAX_REPEATS),
    default=1,
    help="Seeded variations (noise, operator timing and pull, friction) run in "
    "parallel into OUTPUT/rep-XX with OUTPUT/repeats.json.",
)
@click.option(
    "--jobs",
    type=click.IntRange(1, MAX_JOBS),
    default=None,
    help="Worker processes for --repeats. Default: the CPU count.",
)
@click.option(
    "--control-period",
    type=ranged(CONTROL_PERIOD),
    default=None,
    help="Control period, s (paper 0.02; UR e-series 0.002). Default: [cell].control_period.",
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
    help="Exit 0 when a safety stop aborted a run (it is still saved and marked "
    "aborted), and let it replace a previous run without aborts: for chains "
    "that compare every outcome, aborts included.",
)
@click.option(
    "--mold-pose",
    type=MOLD_POSE,
    default=None,
    metavar="FILE|x,y,z[,rx,ry,rz]",
    help="The mold's pose in {B} now, if it was fixtured again elsewhere than "
    "[mold] (where it stood for the demonstrations): a mold-pose/1 file from "
    "`posedyn register`, or x,y,z[,rx,ry,rz] in m and rad (rotation vector). "
    "The taught task moves with the mold; no new demonstration is needed.",
)
@robot_options
def command(
    pipeline: Path,
    model: Path | None,
    demo: Path,
    planner: str,
    scenario: str,
    output: Path,
    seed: int,
    repeats: int,
    jobs: int | None,
    control_period: float | None,
    progress: bool | None,
    allow_aborted: bool,
    mold_pose: str | None,
    robot: str | None,
    **robot_values: object,
) -> None:
    """Reproduce the demonstrated task with a planner in the simulated cell.

    Subtasks (paper Fig. 4): reach contact (alpha 0.18), execute (alpha 1) under the
    planner velocity plus admittance C along the tool axis; interact (a hand pulls the
    handle) under the planner velocity plus admittance A. Writes OUTPUT/run.parquet,
    events.parquet, metrics.json and run.rrd. A safety stop still writes the run, marked
    aborted, and exits with status 1 (0 with --allow-aborted). Without --allow-aborted an
    aborted run does not replace a previous run without aborts: it goes to OUTPUT.aborted
    and OUTPUT is kept. A failed or interrupted run leaves OUTPUT as it was.
    """
    from posedyn_cli.commands.robot_options import check_robot_only

    check_robot_only(robot, robot_values)
    if robot is not None:
        from posedyn_cli.commands.reproduce_robot import run_on_robot

        if repeats != 1 or jobs is not None or mold_pose is not None or seed != 0:
            raise ConfigError(
                "--robot runs once: --repeats, --jobs, --seed and --mold-pose are for the cell"
            )
        run_on_robot(
            robot,
            robot_values,
            pipeline,
            demo,
            model,
            planner,
            scenario,
            output,
            control_period,
            allow_aborted,
        )
        return
    from posedyn_cli.stages.reproduce import command_line, format_summary, reproduce

    check_repeat_seeds(seed, repeats)
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    callback = None
    if show and repeats == 1:
        from tqdm import tqdm

        sim_bar = tqdm(
            total=None,
            unit="sim s",
            desc=f"{planner}/{scenario}",
            leave=False,
            bar_format="{desc}: {n:.1f} sim s [{elapsed}, {rate_fmt}]",
        )
        bar = sim_bar

        def callback(t: float) -> None:
            if t - sim_bar.n >= 0.5:
                sim_bar.update(t - sim_bar.n)

    on_done = None
    if show and repeats > 1:
        from tqdm import tqdm

        bar = tqdm(total=repeats, unit="run", desc=f"{planner}/{scenario}", leave=False)

        def on_done() -> None:
            bar.update(1)

    try:
        result = reproduce(
            pipeline,
            demo,
            model,
            planner,
            scenario,
            output,
            seed=seed,
            repeats=repeats,
            control_period=control_period,
            jobs=jobs,
            progress=callback,
            command=command_line(),
            on_repeat_done=on_done,
            allow_aborted=allow_aborted,
            mold_pose=mold_pose,
        )
    finally:
        if bar is not None:
            bar.close()
    click.echo(format_summary(result))
    if result.aborted and allow_aborted:
        click.echo("aborted (saved, marked aborted): " + "; ".join(result.aborted), err=True)
    elif result.aborted and result.kept is not None:
        raise SimulationError(
            f"run aborted (saved beside, marked aborted; the previous run in "
            f"{result.kept} is kept, --allow-aborted replaces it): " + "; ".join(result.aborted)
        )
    elif result.aborted:
        raise SimulationError("run aborted (saved, marked aborted): " + "; ".join(result.aborted))
