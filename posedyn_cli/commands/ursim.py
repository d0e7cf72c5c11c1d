"""``posedyn ursim``: serve a UR e-series controller whose arm is the MuJoCo cell."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import MAX_SEED, ranged
from posedyn_cli.errors import ConfigError
from posedyn_cli.ranges import Range

_TIME = Range(0.0, 86_400.0, "s", "controller time of at most a day")
_DELAY = Range(0.0, 60.0, "s", "a delay a client notices, at most a minute")
_RATE = Range(1.0, 500.0, "Hz", "the UR controller's 500 Hz at most")


@click.command(name="ursim")
@click.option("--host", required=True, metavar="127.X.Y.Z", help="Loopback address to serve on.")
@click.option(
    "--pipeline",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    required=True,
    help="Pipeline TOML: the cell, the mold, [realism] (sensor models, RTDE latency), the "
    "operator and the scenarios.",
)
@click.option(
    "--seed",
    type=click.IntRange(0, MAX_SEED),
    default=0,
    help="Seed of the sensors, calibration and hand.",
)
@click.option(
    "--hand",
    default="none",
    metavar="NAME",
    help="The simulated operator: none, demo1, demo2, or a scenario of the pipeline "
    "(nominal, interaction, ...).",
)
@click.option(
    "--start",
    default=None,
    metavar="NAME",
    help="Start pose: demo1, demo2 or a scenario [default: the hand's, else demo1].",
)
@click.option(
    "--demo",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Demo 2 file, for a scenario's hand or start pose.",
)
@click.option(
    "--reference",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Reference trajectory (normals' output), for the demo2 hand or start pose.",
)
@click.option(
    "--duration",
    type=ranged(_TIME),
    default=None,
    metavar="S",
    help="Stop after S s [default: run until SIGINT/SIGTERM].",
)
@click.option(
    "--powered-off",
    is_flag=True,
    help="Start powered off with brakes engaged (power on and brake release from the dashboard).",
)
@click.option(
    "--drop-at",
    type=ranged(_TIME),
    default=None,
    metavar="S",
    help="Fault: close every connection and stop listening at S s.",
)
@click.option(
    "--pstop-at",
    type=ranged(_TIME),
    default=None,
    metavar="S",
    help="Fault: a protective stop at S s.",
)
@click.option(
    "--estop-at",
    type=ranged(_TIME),
    default=None,
    metavar="S",
    help="Fault: an emergency stop at S s (the dashboard's 'restart safety' releases it).",
)
@click.option(
    "--delay-at",
    type=ranged(_TIME),
    default=None,
    metavar="S",
    help="Fault: from S s on, RTDE output leaves --delay s late.",
)
@click.option(
    "--delay", type=ranged(_DELAY), default=0.5, metavar="S", help="The output delay of --delay-at."
)
@click.option(
    "--ft-port",
    type=click.IntRange(0, 65535),
    default=63351,
    help="Port of the S_out stream (0: any free one).",
)
@click.option(
    "--ft-rate",
    type=ranged(_RATE),
    default=500.0,
    metavar="HZ",
    help="Lines per second of the S_out stream.",
)
@click.option(
    "--stats",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the counters and timing as JSON here on exit.",
)
def command(
    host: str,
    pipeline: Path,
    seed: int,
    hand: str,
    start: str | None,
    demo: Path | None,
    reference: Path | None,
    duration: float | None,
    powered_off: bool,
    drop_at: float | None,
    pstop_at: float | None,
    estop_at: float | None,
    delay_at: float | None,
    delay: float,
    ft_port: int,
    ft_rate: float,
    stats: Path | None,
) -> None:
    """Serve a UR e-series controller (RTDE, dashboard, script ports) and the external
    sensor S_out on a loopback address, its arm the MuJoCo cell, for ur_rtde.

    Prints one line when ready and serves until SIGINT/SIGTERM or --duration. See
    docs/ursim.md for what is emulated and what is not.
    """
    from posedyn_cli.ursim.faults import FaultPlan
    from posedyn_cli.ursim.serve import serve

    try:
        faults = FaultPlan(
            drop_at=drop_at,
            protective_stop_at=pstop_at,
            estop_at=estop_at,
            delay_at=delay_at,
            delay=delay,
        )
    except ValueError as exc:
        raise ConfigError(f"--delay-at/--delay: {exc}") from None
    serve(
        pipeline,
        host,
        seed=seed,
        hand=hand,
        start=start,
        demo=demo,
        reference=reference,
        duration=duration,
        faults=faults,
        powered_off=powered_off,
        ft_port=ft_port,
        ft_rate=ft_rate,
        stats=stats,
    )
