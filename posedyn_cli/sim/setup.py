"""Build the simulated cell from a pipeline file (``[mold]`` and ``[cell]`` tables)."""

from __future__ import annotations

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.mold_field import MoldField, sample_mold


def mold_field_from_pipeline(pipeline: PipelineFile, cell: CellConfig) -> MoldField:
    """The pipeline's mold (``[mold]``) sampled as the cell's height field, in {B}."""
    mold = section(pipeline, "mold", MoldConfig)
    return sample_mold(pipeline.resolve(mold.stl), mold.position, cell.hfield_cell)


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
