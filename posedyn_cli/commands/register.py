"""``posedyn register``: the mold's pose in {B} from a recording and the mold STL."""

from __future__ import annotations

import math
from pathlib import Path

import click

from posedyn_cli.commands.options import ranged, ranged_list
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import FORCE, POSITION, YAW_DEG

#: ``--max-residual``: the largest RMS distance of the contact samples to the surface.
MAX_RESIDUAL = Range(
    0.0, 0.1, "m", "a residual of 10 cm is no fit: another mold or frame", min_open=True
)
#: ``--surface-offset``: the recorded TCP's height above the contact point.
SURFACE_OFFSET = Range(-0.1, 0.1, "m", "a ball tip's radius: centimetres")
#: ``--guess``: x,y,z in {B} (m) and the yaw (degrees).
GUESS = ranged_list(("x", "y", "z", "yaw_deg"), (POSITION,) * 3 + (YAW_DEG,), (3, 4))


@click.command("register")
@click.argument("demo", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--mold",
    "stl",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Mold STL (mesh in the mold frame {M}, metres).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the pose (mold-pose/1 JSON) for reproduce --mold-pose / init-pipeline.",
)
@click.option(
    "--guess",
    type=GUESS,
    default=None,
    metavar="x,y,z[,yaw_deg]",
    help="A start for the fit (optional: a coarse search runs anyway).",
)
@click.option(
    "--contact-force",
    type=ranged(FORCE),
    default=3.0,
    help="Samples with a normal force fz of at least this are contact samples.",
)
@click.option(
    "--max-residual",
    type=ranged(MAX_RESIDUAL),
    default=2e-3,
    help="Refuse a fit whose RMS distance of the samples to the surface is larger.",
)
@click.option(
    "--surface-offset",
    type=ranged(SURFACE_OFFSET),
    default=0.0,
    metavar="M",
    help="Height of the recorded TCP above the contact point (a ball tip's radius "
    "if the TCP is at its centre).",
)
def command(
    demo: Path,
    stl: Path,
    output: Path | None,
    guess: tuple[float, ...] | None,
    contact_force: float,
    max_residual: float,
    surface_offset: float,
) -> None:
    """Find the pose of the mold (its frame {M} in {B}) from DEMO's contact samples.

    Least squares of the contact points' distances to the surface (point-to-plane ICP,
    Huber-weighted), from a coarse search over the footprint and the yaw. Prints the pose,
    the residual and how well the points pin it; refuses a fit with a residual over
    --max-residual.
    """
    import numpy as np

    from posedyn_cli.stages.register import run_register

    start = None
    if guess is not None:
        start = [*guess[:3], *(math.radians(g) for g in guess[3:])]
    res = run_register(
        demo,
        stl,
        output,
        guess=None if start is None else np.asarray(start),
        contact_force=contact_force,
        max_residual=max_residual,
        offset=surface_offset,
    )
    for line in res.lines():
        click.echo(line)
    for w in res.warnings:
        click.echo(f"posedyn: warning: {w}", err=True)
    if output is not None:
        click.echo(f"wrote {output}")
