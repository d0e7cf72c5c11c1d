"""``posedyn import-table``: any arm's recording (a CSV or Parquet table) → trajectory Parquet."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from posedyn_cli.commands.import_rtde import build_options, recording_options, report


@click.command("import-table")
@click.argument("table", type=click.Path(path_type=Path))
@click.option(
    "--map",
    "column_map",
    type=click.Path(path_type=Path),
    required=True,
    help="Column map TOML: the columns of time, pose and wrench, their units, the "
    "wrench's frame (docs/import-table.md).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    required=True,
    help="Output trajectory Parquet (kind demo, source robot).",
)
@recording_options
def command(table: Path, column_map: Path, output: Path, **recording: Any) -> None:
    """Convert a recording of any arm, a plain table, to a demo trajectory.

    TABLE is a CSV (one header line; comma, tab, semicolon or space separated) or a
    Parquet file with a column of time, the TCP's pose in the robot's base frame (position
    and a quaternion, rotation vector, ZYX Euler angles or a column-major 4x4 matrix) and
    the wrench; the --map file names them, their units (m/mm, rad/deg, s/ms) and the
    wrench's frame (base, TCP, or a sensor frame). Writes the same demo as import-rtde: the
    tool tip in {B} and the contact wrench F_e in {E} (pressing gives fz > 0), with the
    same summary, warnings, crop and recording check.
    """
    from posedyn_cli.stages.import_table import import_table

    opts = build_options(**recording)  # the values of RECORDING_OPTIONS
    report(import_table(table, column_map, output, options=opts))
