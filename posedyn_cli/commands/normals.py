"""``posedyn normals``: the reference trajectory from demo 1 and the mold (paper §2.1)."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import deferred, ranged, ranged_list
from posedyn_cli.learning.settings import field_ranges
from posedyn_cli.stages.normals_settings import HEADINGS, NormalsSettings
from posedyn_cli.workspace import POSITION

#: The options' ranges: those the ``[normals]`` keys declare (one declaration for both).
_RANGES = field_ranges(NormalsSettings)


@click.command(name="normals")
@click.argument("demo1", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--mold",
    "mold",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Mold STL (mesh in the mold frame {M}, metres). Default: [mold].stl of --pipeline.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Reference trajectory Parquet file to write.",
)
@click.option(
    "--mold-position",
    type=ranged_list(("x", "y", "z"), (POSITION,) * 3, (3,)),
    default=None,
    metavar="X,Y,Z",
    help="Origin of {M} in the robot base frame {B}, metres. Default: "
    "[mold].position of --pipeline, else 0,0,0.",
)
@click.option(
    "--pipeline",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Pipeline TOML: reads [mold] (stl, position) and the optional [normals] "
    "table; explicit options win.",
)
@click.option(
    "--max-distance",
    type=ranged(_RANGES["max_distance"]),
    **deferred(
        "Largest accepted distance from a demo sample to the mold, metres.",
        NormalsSettings.max_distance,
    ),
)
@click.option(
    "--min-speed",
    type=ranged(_RANGES["min_speed"]),
    **deferred(
        "Tangential speed (m/s) below which a sample keeps the last direction of motion.",
        NormalsSettings.min_speed,
    ),
)
@click.option(
    "--smoothing",
    type=ranged(_RANGES["smoothing"]),
    **deferred(
        "Time window (s) of the local quadratic fit that gives the direction of motion.",
        NormalsSettings.smoothing,
    ),
)
@click.option(
    "--heading",
    type=click.Choice(HEADINGS),
    default=None,
    help="Tool y axis: along the motion at each sample (motion), or along the demo's first "
    "direction of motion throughout (fixed: back-and-forth wiping, a zig-zag or a raster). "
    "Default: [normals].heading of --pipeline, else motion.",
)
@click.pass_context
def command(
    ctx: click.Context,
    demo1: Path,
    mold: Path | None,
    output: Path,
    mold_position: tuple[float, float, float] | None,
    pipeline: Path | None,
    max_distance: float | None,
    min_speed: float | None,
    smoothing: float | None,
    heading: str | None,
) -> None:
    """Build the reference trajectory (demo positions, orientation from the mold normals).

    For each sample of DEMO1: the nearest mold point, the smooth (Phong) outward normal n
    and the signed distance. Reference orientation: z = -n (into the surface), y = the
    direction of motion on the tangent plane, x = y x z. (Eqs. 4-5 of the paper as printed
    give y against the motion; we follow the text.) Writes t x y z qw qx qy qz nx ny nz
    surface_distance.
    """
    from posedyn_cli.stages.normals import run_normals

    result = run_normals(
        demo1,
        output,
        mold_path=mold,
        mold_position=mold_position,
        pipeline_path=pipeline,
        max_distance=max_distance,
        min_speed=min_speed,
        smoothing=smoothing,
        heading=heading,
    )
    click.echo(
        f"wrote {result.output}: {result.rows} samples, distance to the mold max "
        f"{result.max_abs_distance * 1e3:.2f} mm (median {result.median_abs_distance * 1e3:.2f} "
        f"mm), {result.held_rows} slow samples kept the last direction"
    )
