"""``posedyn mold --from-recording``: a mold STL from a demonstration when there is no CAD."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import ranged, ranged_list
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import FORCE, POSITION

#: ``--tip-radius``: the ball tip's radius (the range of ``[cell] tip_radius``).
TIP_RADIUS = Range(1e-3, 0.05, "m", "a rounded tool tip, 1 mm to 5 cm")
#: ``--tip-compliance``: the tip's give along the tool axis per newton.
TIP_COMPLIANCE = Range(0.0, 1.0, "m/N", "rigid (0) to a 1 N/m pad ([cell] pad_stiffness >= 1)")
#: ``--cell``: the height field's grid spacing (the range of ``[cell] hfield_cell``).
CELL = Range(1e-3, 0.05, "m", "1 mm to 5 cm, like the simulator's height field")
#: ``--margin``: the surface's reach beyond the trace.
MARGIN = Range(0.0, 0.5, "m", "an approach beside the part, not the whole table")


@click.command(name="mold")
@click.option(
    "--from-recording",
    "recording",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Demo Parquet with the contact wrench F_e in {E} (a stroke over the part).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Mold STL to write (binary; an open height-field sheet, metres).",
)
@click.option(
    "--pipeline",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Pipeline TOML: its [cell] gives the tip radius, compliance (1 / pad_stiffness) "
    "and grid spacing (hfield_cell); explicit options win. Its [mold] is not read.",
)
@click.option(
    "--contact-force",
    type=ranged(FORCE),
    default=3.0,
    show_default=True,
    help="Samples with a normal force fz of at least this (N) are contact samples.",
)
@click.option(
    "--tip-radius",
    type=ranged(TIP_RADIUS),
    default=None,
    help="Radius of the tool's ball tip, m. Default: [cell] tip_radius of --pipeline, "
    "else the recording's cell, else 0.01 (pipelines/layup.toml).",
)
@click.option(
    "--tip-compliance",
    type=ranged(TIP_COMPLIANCE),
    default=None,
    help="Give of the tip along the tool axis per newton of fz, m/N (0: rigid). Default: "
    "1 / [cell] pad_stiffness of --pipeline, else the recording's cell, else 0.",
)
@click.option(
    "--tcp",
    type=click.Choice(["end", "centre"]),
    default="end",
    show_default=True,
    help="Where the recorded TCP lies on the ball: its end along the tool axis "
    "(posedyn's {E}) or its centre.",
)
@click.option(
    "--cell",
    type=ranged(CELL),
    default=None,
    help="Grid spacing of the height field, m. Default: [cell] hfield_cell of "
    "--pipeline, else 0.005.",
)
@click.option(
    "--margin",
    type=ranged(MARGIN),
    default=0.05,
    show_default=True,
    help="How far the surface reaches beyond the trace's extent, m (extrapolated).",
)
@click.option(
    "--mold-position",
    type=ranged_list(("x", "y", "z"), (POSITION,) * 3, (3,)),
    default="0,0,0",
    show_default=True,
    metavar="X,Y,Z",
    help="Origin in {B} of the frame {M} the STL is written in, m (axes parallel to "
    "{B}'s); give the same to normals --mold-position or [mold] position.",
)
def command(
    recording: Path,
    output: Path,
    pipeline: Path | None,
    contact_force: float,
    tip_radius: float | None,
    tip_compliance: float | None,
    tcp: str,
    cell: float | None,
    margin: float,
    mold_position: tuple[float, float, float],
) -> None:
    """Build a mold STL from the contact trace of a recording (no CAD needed).

    The contact samples' tip positions, moved along the contact force's direction by the
    tip radius (a ball tip; the force along the normal when friction is low), give surface
    points; a smooth height field z(x, y) is fitted to them and to the slopes the forces
    give across the path, extended by --margin, and meshed. Prints the samples used, the
    covered area, the residual and where the surface is extrapolated. Refuses a recording
    with too few contact samples or one that presses at one spot.
    """
    from posedyn_cli.stages.mold_from_recording import run_mold_from_recording

    result = run_mold_from_recording(
        recording,
        output,
        pipeline_path=pipeline,
        contact_force=contact_force,
        tip_radius=tip_radius,
        tip_compliance=tip_compliance,
        tcp="centre" if tcp == "centre" else "end",
        cell=cell,
        margin=margin,
        mold_position=mold_position,
    )
    for line in result.lines():
        click.echo(line)
