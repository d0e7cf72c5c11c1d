"""``posedyn demo-record``: the kinesthetic demonstrations in the simulated cell."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import SEED, ranged
from posedyn_cli.commands.robot_options import DEMO_DURATION, DEMO_PERIOD, robot_options
from posedyn_cli.errors import ConfigError


@click.command("demo-record")
@click.option(
    "--pipeline",
    type=click.Path(path_type=Path),
    required=True,
    help="Pipeline TOML ([mold] [cell] [operator] [stroke] [demo2] [control.admittance_a/b]).",
)
@click.option(
    "--stage",
    type=click.IntRange(1, 2),
    required=True,
    help="1: stroke under admittance A; 2: follow the reference, admittance B.",
)
@click.option(
    "--reference",
    type=click.Path(path_type=Path),
    default=None,
    help="Reference trajectory from `posedyn normals` (stage 2 only).",
)
@click.option(
    "-o", "--output", type=click.Path(path_type=Path), required=True, help="Output demo Parquet."
)
@click.option("--seed", type=SEED, default=0, help="Seed of the operator and sensor noise.")
@click.option(
    "--force-sensor",
    type=click.Choice(("outer", "inner")),
    default="outer",
    help="Stage 2: record the contact wrench from S_out (outer, the paper's "
    "two-sensor tool) or what a single flange sensor reads, -S_in (inner: the "
    "hand's push and the contact together).",
)
@click.option(
    "--duration",
    type=ranged(DEMO_DURATION),
    default=None,
    help="With --robot, --stage 1: how long to record, s.",
)
@click.option(
    "--control-period",
    type=ranged(DEMO_PERIOD),
    default=None,
    help="With --robot: control and sample period, s. Default: 0.002 (500 Hz, the RTDE rate).",
)
@robot_options
def command(
    pipeline: Path,
    stage: int,
    reference: Path | None,
    output: Path,
    seed: int,
    force_sensor: str,
    duration: float | None,
    control_period: float | None,
    robot: str | None,
    **robot_values: object,
) -> None:
    """Record demonstration 1 or 2 in the MuJoCo UR5e cell (source = sim), or with
    --robot on a UR arm (source = robot; docs/real-robot.md)."""
    from posedyn_cli.commands.robot_options import check_robot_only

    check_robot_only(robot, robot_values)
    if robot is not None:
        _on_robot(
            robot,
            robot_values,
            pipeline,
            stage,
            reference,
            output,
            seed,
            force_sensor,
            duration,
            control_period,
        )
        return
    if duration is not None or control_period is not None:
        raise ConfigError("--duration and --control-period are for --robot")
    if stage == 1:
        if reference is not None:
            raise ConfigError("--reference is for --stage 2 only")
        if force_sensor != "outer":
            raise ConfigError("--force-sensor is for --stage 2 only")
        from posedyn_cli.stages.demo_record import record_demo1

        res = record_demo1(pipeline, output, seed=seed)
    else:
        if reference is None:
            raise ConfigError("--stage 2 needs --reference (from `posedyn normals`)")
        from posedyn_cli.stages.demo_record import record_demo2

        res = record_demo2(pipeline, reference, output, seed=seed, force_sensor=force_sensor)
    click.echo(f"wrote {res.output}: {res.rows} rows, {res.duration:.2f} s")


def _on_robot(
    robot: str,
    values: dict[str, object],
    pipeline: Path,
    stage: int,
    reference: Path | None,
    output: Path,
    seed: int,
    force_sensor: str,
    duration: float | None,
    control_period: float | None,
) -> None:
    from posedyn_cli.commands.robot_options import confirmation, robot_settings
    from posedyn_cli.stages.robot_demo import DEMO_PERIOD, record_demo_on_robot

    if seed != 0 or force_sensor != "outer":
        raise ConfigError(
            "--seed and --force-sensor are for the cell: on the robot the sensor is "
            "--outer-sensor (default: the UR's own)"
        )
    options = robot_settings(robot, values)
    res = record_demo_on_robot(
        pipeline,
        stage,
        output,
        options,
        reference=reference,
        duration=duration,
        period=control_period or DEMO_PERIOD,
        confirm=None if options.dry_run else confirmation(bool(values.get("yes"))),
        say=lambda line: click.echo(line, err=True),
    )
    if not options.dry_run:
        click.echo(f"wrote {res.output}: {res.rows} rows, {res.duration:.2f} s")
