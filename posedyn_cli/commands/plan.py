"""``posedyn plan MODEL -o PLAN``: kinematic closed-loop rollout of a fitted model."""

from __future__ import annotations

import click

from posedyn_cli.commands.options import ranged
from posedyn_cli.learning.settings import (
    DEFAULT_MAX_ANGULAR_SPEED,
    DEFAULT_MAX_LINEAR_SPEED,
    PLAN_RANGES,
    PoseDSSettings,
    field_ranges,
)


@click.command("plan")
@click.argument("model", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Plan Parquet to write (trajectory kind 'plan').",
)
@click.option(
    "--start",
    default=None,
    metavar="x,y,z,qw,qx,qy,qz",
    help="Start pose in {B} (m within 1 m of the base, unit quaternion); default: the demo start.",
)
@click.option(
    "--dt",
    type=ranged(PLAN_RANGES["dt"]),
    default=None,
    help="Planning period, s; default: the demo's sample period.",
)
@click.option(
    "--perturb",
    multiple=True,
    metavar="SPEC",
    help="stop:T0-T1 (held still) or push:T0-T1:dx,dy,dz[,rx,ry,rz] (moved by that "
    "offset, m and rad in {B}, over [T0,T1); at most 0.5 m, pi rad, 2 m/s, 2 pi rad/s, "
    "what a hand can push); repeatable.",
)
@click.option(
    "--max-time",
    type=ranged(PLAN_RANGES["max_time"]),
    default=None,
    help="Rollout time limit, s; default: 3x the demo duration + perturbations + 10 s.",
)
@click.option(
    "--max-linear-speed",
    type=ranged(PLAN_RANGES["max_linear_speed"]),
    default=None,
    help=f"DS speed cap, m/s (default {DEFAULT_MAX_LINEAR_SPEED}).",
)
@click.option(
    "--max-angular-speed",
    type=ranged(PLAN_RANGES["max_angular_speed"]),
    default=None,
    help=f"DS angular speed cap, rad/s (default {DEFAULT_MAX_ANGULAR_SPEED}).",
)
@click.option(
    "--resume-gate",
    type=ranged(field_ranges(PoseDSSettings)["resume_gate"]),
    default=None,
    help="DS resume gate d0, m (0 = off); default: the model's (fit --resume-gate).",
)
def command(
    model: str,
    output: str,
    start: str | None,
    dt: float | None,
    perturb: tuple[str, ...],
    max_time: float | None,
    max_linear_speed: float | None,
    max_angular_speed: float | None,
    resume_gate: float | None,
) -> None:
    """Roll the planner of MODEL out from a start pose and write PLAN."""
    from posedyn_cli.stages.plan import run_plan

    res = run_plan(
        model,
        output,
        start=start,
        dt=dt,
        perturb=perturb,
        max_time=max_time,
        max_linear_speed=max_linear_speed,
        max_angular_speed=max_angular_speed,
        resume_gate=resume_gate,
        announce=lambda message: click.echo(f"posedyn: {message}", err=True),
    )
    click.echo(
        f"plan: {res.n_steps} steps, {res.duration:.2f} s, {res.outcome}: {res.outcome_reason}; "
        f"median step {res.median_step_time * 1e6:.1f} us"
    )
    click.echo(f"wrote {res.path}")
