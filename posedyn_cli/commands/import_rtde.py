"""``posedyn import-rtde``: a UR recording (record.py or ur_rtde) → trajectory Parquet."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from posedyn_cli.commands.options import FC, accept_option, ranged, ranged_list
from posedyn_cli.workspace import (
    CONTACT_SETTLE,
    FORCE,
    RECORDING_TIME,
    SAMPLE_RATE,
    TOOL_OFFSET_NAMES,
    TOOL_OFFSET_RANGES,
)

if TYPE_CHECKING:
    from posedyn_cli.stages.import_rtde import ImportOptions, ImportResult


def _pipeline_limits(path: Path | None) -> tuple[float | None, float | None]:
    """``[supervisor]`` max_contact_force and contact_force of a pipeline file (or None)."""
    if path is None:
        return None, None
    from posedyn_cli.config import load_pipeline, section
    from posedyn_cli.control.supervisor import SupervisorParams

    sup = section(load_pipeline(path), "supervisor", SupervisorParams, required=False)
    return sup.max_contact_force, sup.contact_force


#: The options every importer takes (import-rtde, import-table), in --help order.
RECORDING_OPTIONS = (
    click.option(
        "--tool-offset",
        type=ranged_list(TOOL_OFFSET_NAMES, TOOL_OFFSET_RANGES, (3, 6)),
        default=None,
        metavar="x,y,z[,rx,ry,rz]",
        help="Tool tip in the robot's TCP frame (m, rad axis-angle) if the TCP was not set "
        "to the tip.",
    ),
    click.option(
        "--rate",
        type=ranged(SAMPLE_RATE),
        default=None,
        metavar="HZ",
        help="Resample at this rate (default: the recording's median rate, and only "
        "when the sampling is irregular).",
    ),
    click.option(
        "--t-start",
        type=ranged(RECORDING_TIME),
        default=None,
        metavar="S",
        help="Drop the samples before this time (s from the first sample).",
    ),
    click.option(
        "--t-end",
        type=ranged(RECORDING_TIME),
        default=None,
        metavar="S",
        help="Drop the samples after this time (s from the first sample).",
    ),
    click.option(
        "--contact-only",
        is_flag=True,
        help="Keep the contact span only: from the first to the last sample whose "
        "normal force reaches --contact-force, less --contact-settle after the "
        "touch-down.",
    ),
    click.option(
        "--contact-force",
        type=ranged(FORCE),
        default=None,
        metavar="N",
        help="Normal force that counts as contact [default: the pipeline's "
        "[supervisor] contact_force, else 3 N].",
    ),
    click.option(
        "--contact-settle",
        type=ranged(CONTACT_SETTLE),
        default=0.25,
        metavar="S",
        help="With --contact-only: the impact time trimmed after the touch-down.",
    ),
    click.option(
        "--max-force",
        type=ranged(FORCE),
        default=None,
        metavar="N",
        help="Force limit to warn about [default: the pipeline's [supervisor] "
        "max_contact_force, else 50 N].",
    ),
    click.option(
        "--pipeline",
        type=click.Path(path_type=Path),
        default=None,
        help="Read the force limits from this pipeline file.",
    ),
    click.option(
        "--no-force",
        "allow_no_force",
        is_flag=True,
        help="Accept a recording without force columns (poses only).",
    ),
    accept_option("the demo's metadata"),
)


def recording_options(f: FC) -> FC:
    """Apply :data:`RECORDING_OPTIONS` to a command."""
    for option in reversed(RECORDING_OPTIONS):
        f = option(f)
    return f


def build_options(
    tool_offset: tuple[float, ...] | None,
    rate: float | None,
    t_start: float | None,
    t_end: float | None,
    contact_only: bool,
    contact_force: float | None,
    contact_settle: float,
    max_force: float | None,
    pipeline: Path | None,
    allow_no_force: bool,
    accept: str | None,
) -> ImportOptions:
    """The stage's options from :data:`RECORDING_OPTIONS`' values (the pipeline's limits
    filling in the forces not given)."""
    import numpy as np

    from posedyn_cli.stages.import_rtde import ImportOptions

    pipe_max, pipe_contact = _pipeline_limits(pipeline)
    return ImportOptions(
        tool_offset=np.array([*(tool_offset or ()), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:6]),
        rate=rate,
        t_start=t_start,
        t_end=t_end,
        contact_only=contact_only,
        contact_force=contact_force if contact_force is not None else (pipe_contact or 3.0),
        contact_settle=contact_settle,
        max_force=max_force if max_force is not None else (pipe_max or 50.0),
        allow_no_force=allow_no_force,
        accept=accept,
    )


def report(res: ImportResult) -> None:
    """Print an import's summary, notes, warnings (stderr) and what it wrote."""
    if res.summary is not None:
        for line in res.summary.lines():
            click.echo(line)
    for note in res.notes:
        click.echo(note)
    for w in res.warnings:
        click.echo(f"posedyn: warning: {w}", err=True)
    click.echo(f"wrote {res.output}: {res.rows} rows, {res.duration:.2f} s")


@click.command("import-rtde")
@click.argument("csv", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    required=True,
    help="Output trajectory Parquet (kind demo, source robot).",
)
@recording_options
def command(csv: Path, output: Path, **recording: Any) -> None:
    """Convert a recording of a real UR e-series to a demo trajectory.

    Reads UR's RTDE client record.py files (space-separated) and ur_rtde
    startFileRecording files (comma-separated), any column order: timestamp,
    actual_TCP_pose_0..5 and actual_TCP_force_0..5. Writes the tool tip in {B} and the
    contact wrench F_e in {E}: minus actual_TCP_force (UR's external wrench in base axes),
    moved to the tip and rotated into the tool axes, so that pressing gives fz > 0.
    Prints a summary and warnings (irregular sampling, a still tail, force beyond the
    limit, no contact).
    """
    from posedyn_cli.stages.import_rtde import import_rtde

    opts = build_options(**recording)  # the values of RECORDING_OPTIONS
    report(import_rtde(csv, output, options=opts))
