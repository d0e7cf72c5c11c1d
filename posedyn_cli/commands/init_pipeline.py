"""``posedyn init-pipeline``: a pipeline TOML for your own cell (mold STL + recording)."""

from __future__ import annotations

from pathlib import Path

import click

from posedyn_cli.commands.options import MOLD_POSE, accept_option


@click.command("init-pipeline")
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
    required=True,
    help="Pipeline TOML to write.",
)
@click.option(
    "--mold-pose",
    type=MOLD_POSE,
    default=None,
    metavar="FILE|x,y,z[,rx,ry,rz]",
    help="The mold's pose in {B}: a register -o file, or x,y,z[,rx,ry,rz] in m "
    "and rad (rotation vector); default: register it "
    "from DEMO's contact samples.",
)
@click.option(
    "--template",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Pipeline to start from [default: the shipped pipelines/layup.toml].",
)
@accept_option("the pipeline's header comment")
def command(
    demo: Path,
    stl: Path,
    output: Path,
    mold_pose: str | None,
    template: Path | None,
    accept: str | None,
) -> None:
    """Write a pipeline for DEMO (an import-rtde demo) on the mold STL.

    Mold placement from the registration, force limits from the recording and the UR's
    sensor, the UR's 500 Hz control period, a near-rigid tool tip; every other key (and
    its comment) from the template.
    """
    from posedyn_cli.stages.init_pipeline import init_pipeline

    res = init_pipeline(stl, demo, output, mold_pose=mold_pose, template=template, accept=accept)
    for line in res.lines:
        click.echo(line)
    for w in res.warnings:
        click.echo(f"posedyn: warning: {w}", err=True)
    click.echo(f"wrote {res.output}")
