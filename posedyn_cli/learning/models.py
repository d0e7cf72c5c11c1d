"""Load any posedyn model file as a :class:`~posedyn_cli.interfaces.planner.Planner`.

Dispatches on the model kind: ``model-ds`` (version 1, :mod:`posedyn_cli.learning.pose_ds`),
``model-strokes`` (version 1, :mod:`posedyn_cli.learning.stroke_ds`) and ``model-dmp``
(versions 1 and 2, :mod:`posedyn_cli.learning.dmp_model`); the kinds, versions and array
layouts are :mod:`posedyn_cli.io.model_codecs`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.interfaces.planner import Planner
from posedyn_cli.io.model_codecs import MODEL_LAYOUTS, MODEL_VERSIONS, STROKES_KIND
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.io.model_file import load_model as read_model_file
from posedyn_cli.learning import pose_ds
from posedyn_cli.learning.model_checks import check_demo_times, check_dt, check_unit_quaternions

if TYPE_CHECKING:
    from posedyn_cli.learning.dmp_model import DmpFit
    from posedyn_cli.learning.pose_ds import PoseDSModel
    from posedyn_cli.learning.stroke_ds import StrokeModel

#: Model kinds and the schema versions this posedyn reads.
MODEL_KINDS = MODEL_VERSIONS


def load_model_file(path: str | Path) -> ModelFile:
    """Read a model file of any kind this posedyn reads, holding only its declared arrays.

    Raises
    ------
    DataError
        Missing file, not a model, another kind or version, an unknown, missing,
        misshapen, oversized or non-finite array (see
        :func:`posedyn_cli.io.model_file.load_model`).
    """
    return read_model_file(path, MODEL_KINDS, MODEL_LAYOUTS)


_load = load_model_file


def _ds_from_file(model: ModelFile, path: str | Path | None) -> pose_ds.PoseDSModel:
    """The pose DS of a loaded ``model-ds`` file; every problem a :class:`DataError`."""
    try:
        return pose_ds.PoseDSModel.from_model_file(model)
    except DataError as exc:
        if path is None or exc.path is not None:
            raise
        raise DataError(str(exc), path) from None
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"model-ds file is malformed ({exc})", path) from None


def _strokes_from_file(model: ModelFile, path: str | Path | None) -> StrokeModel:
    """The stroke DSs of a loaded ``model-strokes`` file; every problem a :class:`DataError`."""
    from posedyn_cli.learning.stroke_ds import strokes_from_file

    try:
        return strokes_from_file(model)
    except DataError as exc:
        if path is None or exc.path is not None:
            raise
        raise DataError(str(exc), path) from None


def planner_from_model_file(
    model: ModelFile, path: str | Path | None = None, **options: Any
) -> Planner:
    """Build the planner of an already loaded model file (see :func:`load_planner`)."""
    try:
        if model.kind == pose_ds.MODEL_KIND:
            return _ds_from_file(model, path).planner(**options)
        if model.kind == STROKES_KIND:
            return _strokes_from_file(model, path).planner(**options)
        from posedyn_cli.learning.dmp_model import load_dmp

        try:
            return load_dmp(model).planner(**options)
        except DataError as exc:
            if path is None or exc.path is not None:
                raise
            raise DataError(str(exc), path) from None
    except TypeError as exc:
        raise ConfigError(f"planner option not accepted by a {model.kind} model: {exc}") from None


def load_planner(path: str | Path, **options: Any) -> Planner:
    """Load a model file and return its planner.

    Parameters
    ----------
    path : path-like
        A ``model-ds``/1, ``model-strokes``/1 or ``model-dmp``/1–2 file.
    **options
        Passed to the planner (DS: ``max_linear_speed`` m/s, ``max_angular_speed`` rad/s,
        ``done_tolerance`` m; DMP: ``goal_tolerance`` m).

    Raises
    ------
    DataError
        Missing file, not a model, another kind or version, malformed content.
    ConfigError
        An option the planner does not take.
    """
    return planner_from_model_file(_load(path), path, **options)


def load_model_meta(path: str | Path) -> dict[str, Any]:
    """Kind, version and the facts ``plan`` needs of a model, without building a planner.

    Returns
    -------
    dict
        ``kind``, ``version``, ``method`` (``"ds"``/``"dmp"``), ``dt`` (demo period, s),
        ``duration`` (s), ``n_samples``, ``start_position``/``start_quaternion`` and
        ``end_position``/``end_quaternion`` (the demo's, in {B}), ``meta`` (the header).
    """
    model = _load(path)
    a = model.arrays
    try:
        t = np.asarray(a["demo_t"], dtype=np.float64)
        p = np.asarray(a["demo_positions"], dtype=np.float64)
        q = np.asarray(a["demo_quaternions"], dtype=np.float64)
        ds = model.kind in (pose_ds.MODEL_KIND, STROKES_KIND)
        dt_value = model.meta["dt"] if ds else model.meta["dmp"]["dt"]
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{model.kind} file lacks its demo samples or dt", path) from None
    if p.ndim != 2 or p.shape != (t.shape[0], 3) or q.shape != (t.shape[0], 4) or len(t) < 2:
        raise DataError(f"{model.kind} file has demo arrays of inconsistent shapes", path)
    try:
        dt = check_dt(dt_value, "header dt" if ds else "header dmp.dt")
        check_demo_times(t)
        check_unit_quaternions(q, "demo_quaternions")
    except ValueError as exc:
        raise DataError(f"{model.kind} file: {exc}", path) from None
    return {
        "kind": model.kind,
        "version": model.version,
        "method": "ds" if ds else "dmp",
        "dt": dt,
        "duration": float(t[-1] - t[0]),
        "n_samples": int(t.shape[0]),
        "start_position": p[0].copy(),
        "start_quaternion": q[0].copy(),
        "end_position": p[-1].copy(),
        "end_quaternion": q[-1].copy(),
        "meta": model.meta,
    }


def model_from_file(
    model: ModelFile, path: str | Path | None = None
) -> PoseDSModel | StrokeModel | DmpFit:
    """The fitted model of an already loaded model file (see :func:`load_model`)."""
    if model.kind == pose_ds.MODEL_KIND:
        return _ds_from_file(model, path)
    if model.kind == STROKES_KIND:
        return _strokes_from_file(model, path)
    from posedyn_cli.learning.dmp_model import load_dmp

    try:
        return load_dmp(model)
    except DataError as exc:
        if path is None or exc.path is not None:
            raise
        raise DataError(str(exc), path) from None


def load_model(path: str | Path) -> PoseDSModel | StrokeModel | DmpFit:
    """Load a model file as the fitted model itself (not its planner).

    Parameters
    ----------
    path : path-like
        A ``model-ds``, ``model-strokes`` or ``model-dmp`` file (as ``posedyn fit`` writes it).

    Returns
    -------
    PoseDSModel, StrokeModel or DmpFit
        The fitted pose DS, the stroke DSs, or the fitted DMP; ``.planner()`` (DS) or
        :func:`load_planner` gives the planner.

    Raises
    ------
    DataError
        Missing file, not a model, another kind or version, malformed content.
    """
    return model_from_file(_load(path), path)
