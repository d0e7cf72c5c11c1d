"""``posedyn figures RUN_DIR|PLAN|DEMO|MODEL... -o DIR``: the paper's figures as PNG (and SVG)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("figures")
@click.argument(
    "inputs",
    nargs=-1,
    required=True,
    type=click.Path(path_type=Path),
    metavar="RUN_DIR|PLAN|DEMO|MODEL...",
)
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Directory for the figures: a new or empty one, or one posedyn figures wrote "
    "(replaced whole).",
)
@click.option(
    "--demo",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Demo trajectory the pose errors are measured against; default: the one "
    "each run (metrics.json) or plan (its model) records.",
)
@click.option(
    "--pipeline",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Pipeline whose [mold] is drawn under the paths; default: each run's.",
)
@click.option("--svg", is_flag=True, default=False, help="Write SVG files beside the PNGs.")
@click.option(
    "--dpi",
    type=click.IntRange(10, 1000),
    default=110,
    show_default=True,
    help="Resolution of the PNG files.",
)
def command(
    inputs: tuple[Path, ...],
    output: Path,
    demo: Path | None,
    pipeline: Path | None,
    svg: bool,
    dpi: int,
) -> None:
    """Draw the paper's figures from runs, plans, demos and models into a directory.

    \b
    MODEL (posedyn fit, DS)     -> fig3-NAME: the demo in the latent spaces A and C and
                                   in the space B, orientation frames along each (Fig. 3)
    DEMO (demo-record)          -> fig6-NAME: the demo's position, orientation and
                                   contact force (raw and smoothed) over time (Fig. 6),
                                   beside the normals REFERENCE given or the one it records
    PLAN files (posedyn plan)   -> fig7-rollouts: the rollouts over the demo path and
                                   their position and orientation errors (Fig. 7);
                                   fig7-rollouts-3d: the same in 3-D with tool frames
    RUN_DIR (posedyn reproduce) -> run-PLANNER-SCENARIO: the path over the mold with the
                                   grab/release/recontact marks, position and orientation
                                   error, measured and desired force and the force error,
                                   the subtask timeline (its first repeat);
                                   bands-PLANNER-SCENARIO: every usable repeat as median,
                                   25-75 % and min-max bands over normalised time;
                                   3d-PLANNER-SCENARIO: every repeat's path in 3-D against
                                   the demo, tool frames along the first and the demo
    all RUN_DIRs together       -> compare: the comparison table as bars (mean +- sd)

    Beside each image, NAME.json lists its panels and input files. No desired force is
    drawn while the operator holds the arm (none is commanded then).
    """
    from posedyn_cli.stages.figures import make_figures

    res = make_figures(
        inputs,
        output,
        demo=demo,
        pipeline=pipeline,
        formats=("png", "svg") if svg else ("png",),
        dpi=dpi,
    )
    for path in res.images:
        click.echo(f"wrote {path}")
