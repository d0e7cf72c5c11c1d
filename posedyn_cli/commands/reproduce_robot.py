"""The ``reproduce --robot`` branch of the ``reproduce`` command (the stage imported here,
inside the call, so that ``reproduce --help`` loads nothing heavy)."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.robot_options import confirmation, robot_settings
from posedyn_cli.errors import SimulationError


def run_on_robot(
    robot: str,
    values: dict[str, object],
    pipeline: Path,
    demo: Path,
    model: Path | None,
    planner: str,
    scenario: str,
    output: Path,
    control_period: float | None,
    allow_aborted: bool,
) -> None:
    """Run the task on the robot and report as ``reproduce`` does.

    Raises
    ------
    SimulationError
        The run (or a dry run's checks) ended aborted (exit 1; with ``allow_aborted`` a run
        that was written only prints it).
    """
    from posedyn_cli.stages.reproduce import ReproduceResult, command_line, format_summary
    from posedyn_cli.stages.robot_run import reproduce_on_robot

    options = robot_settings(robot, values)
    result = reproduce_on_robot(
        pipeline,
        demo,
        model,
        planner,
        scenario,
        output,
        options,
        control_period=control_period,
        confirm=None if options.dry_run else confirmation(bool(values.get("yes"))),
        command=command_line(),
        allow_aborted=allow_aborted,
        say=lambda line: click.echo(line, err=True),
    )
    if result.run_dir is None:  # a dry run
        if result.aborted:
            raise SimulationError(f"dry run: a limit would stop the run: {result.aborted}")
        return
    click.echo(format_summary(ReproduceResult([result.run_dir], [result.metrics], [])))
    if result.aborted and allow_aborted:
        click.echo(f"aborted (saved, marked aborted): {result.aborted}", err=True)
    elif result.aborted and result.kept is not None:
        raise SimulationError(
            f"run aborted (saved beside, marked aborted; the previous run in {result.kept} is "
            f"kept, --allow-aborted replaces it): {result.aborted}"
        )
    elif result.aborted:
        raise SimulationError(f"run aborted (saved, marked aborted): {result.aborted}")
