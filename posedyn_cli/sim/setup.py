"""Build the simulated cell from a pipeline file (``[mold]``, ``[cell]`` and ``[realism]``)."""

from __future__ import annotations

from numpy.typing import ArrayLike

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.errors import ConfigError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.sim.calibration import draw_calibration, true_field
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.mold_field import MoldField, sample_mold
from posedyn_cli.sim.real_cell import RealisticCell
from posedyn_cli.sim.realism_config import RealismConfig


def mold_field_from_pipeline(
    pipeline: PipelineFile, cell: CellConfig, pose: tuple[ArrayLike, ArrayLike] | None = None
) -> MoldField:
    """The pipeline's mold (``[mold]``) sampled as the cell's height field, in {B}.

    ``pose`` (position m, rotation vector rad) places it elsewhere than ``[mold]`` says
    (a re-fixtured mold).
    """
    mold = section(pipeline, "mold", MoldConfig)
    position, rotation = mold.pose if pose is None else pose
    return sample_mold(pipeline.resolve(mold.stl), position, cell.hfield_cell, rotation)


def cell_from_pipeline(pipeline: PipelineFile, seed: int = 0) -> Cell:
    """A :class:`Cell` configured by the pipeline's ``[cell]`` and ``[mold]`` tables.

    Raises
    ------
    ConfigError
        If a table is missing or has a missing, unknown or invalid key.
    DataError
        If the mold STL cannot be used (see :func:`sample_mold`).
    """
    cfg = section(pipeline, "cell", CellConfig)
    return Cell(cfg, mold_field_from_pipeline(pipeline, cfg), seed=seed)


def realism_from_pipeline(pipeline: PipelineFile) -> RealismConfig | None:
    """The ``[realism]`` tables, or None when the pipeline has none (the ideal cell).

    Raises
    ------
    ConfigError
        If a ``[realism]`` key is unknown, missing or invalid.
    """
    if "realism" not in pipeline.data:
        return None
    return section(pipeline, "realism", RealismConfig)


def cell_for_run(
    pipeline: PipelineFile,
    cell: CellConfig,
    seed: int = 0,
    mold_pose: tuple[ArrayLike, ArrayLike] | None = None,
    demo: bool = False,
) -> tuple[Cell, dict[str, float]]:
    """The cell a stage runs in: the ideal :class:`Cell`, or with a ``[realism]`` table a
    :class:`~posedyn_cli.sim.real_cell.RealisticCell` on the real (mis-calibrated) mold.

    ``demo``: the cell is for recording a demonstration, which ``[realism] demo_cell =
    "ideal"`` records in the ideal cell.

    Returns the cell and facts for the run's metadata (the calibration draw; empty for
    the ideal cell).

    Raises
    ------
    ConfigError
        If a table is missing or has a missing, unknown or invalid key.
    DataError
        If the mold STL cannot be used.
    """
    nominal = mold_field_from_pipeline(pipeline, cell, mold_pose)
    realism = realism_from_pipeline(pipeline)
    if realism is None or (demo and realism.demo_cell == "ideal"):
        return Cell(cell, nominal, seed=seed), {}
    cal_seed = seed if realism.vary_calibration else realism.calibration_seed
    draw = draw_calibration(realism.calibration, cal_seed)
    try:
        real = RealisticCell(cell, true_field(nominal, draw), realism, seed=seed, calibration=draw)
    except ValueError as exc:
        raise ConfigError(str(exc), pipeline.path) from None
    return real, {**draw.facts(), "calibration_seed": float(cal_seed)}
