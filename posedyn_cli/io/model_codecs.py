"""What each model kind stores: its arrays, its header keys, and older versions read back.

The format side of the model files (:mod:`posedyn_cli.io.model_file` is the container).
A codec turns a fitted model's plain fields (numbers, strings, arrays, keyed as the
model's attributes) into the arrays and header of a file and back; it checks the file's
structure (kind, version, which arrays and header keys, their types). The fitted models
themselves, and the domain checks of what a file holds (unit quaternions, sample
periods, value ranges), are in :mod:`posedyn_cli.learning`.

Kinds and versions:

``model-ds``/1
    The pose DS (:mod:`posedyn_cli.learning.pose_ds`); statistics in SI. A DS fitted with
    the iterative orientation maps (``settings.orientation_maps = "iterative"``) also
    holds ``g1_maps`` and ``g2_maps`` (K1/K2, 7: centres, rotation vectors, ρ).
``model-strokes``/1
    A sequence of pose DSs, one per stroke of one demo
    (:mod:`posedyn_cli.learning.stroke_ds`): the whole demo once, and per stroke ``i`` its
    maps ``s{i}_h1`` (K_i, 7: centres, vectors, ρ), its g1 spline ``s{i}_g1_coef`` and
    ``s{i}_frame`` (``rot_b1``, the map's scale); the header lists the strokes' sample
    spans and times. At most :data:`~posedyn_cli.learning.strokes.MAX_STROKES`.
``model-dmp``/2
    The DMP baseline (:mod:`posedyn_cli.learning.dmp_model`); statistics in SI (m, rad,
    s) under the DS's key names. Version 1 held the same arrays and settings with the
    statistics in mm and degrees (``rmse_position_mm``, ``fit_time_s``, …); it is read
    and its statistics converted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.io.model_file import ArraySpec, Dim, ModelFile, save_model
from posedyn_cli.learning.settings import (
    DMP_HEADER_RANGES,
    DMP_WEIGHT_RANGE,
    FORCE_LAM_RANGE,
    MAP_COUNT_RANGE,
    MAX_DEMO_SAMPLES,
    MAX_DMP_WEIGHTS,
    DmpSettings,
    check_header,
    field_ranges,
)
from posedyn_cli.learning.strokes import MAX_STROKES
from posedyn_cli.ranges import Range

DS_KIND = "model-ds"
DS_VERSION = 1
DMP_KIND = "model-dmp"
DMP_VERSION = 2
#: The versions of each kind this posedyn reads.
STROKES_KIND = "model-strokes"
STROKES_VERSION = 1
MODEL_VERSIONS: dict[str, tuple[int, ...]] = {DS_KIND: (1,), DMP_KIND: (1, 2), STROKES_KIND: (1,)}

#: K, the diffeomorphism's maps: at most what ``fit --maps`` can write.
K = Dim("K", MAP_COUNT_RANGE)
#: N, the demo samples: at least 2, at most what ``fit`` takes.
N = Dim("N", Range(2, MAX_DEMO_SAMPLES, "1", "the most demo samples fit takes", integer=True))
#: N - 1, the g1 spline's pieces (checked equal to N - 1 when the model is rebuilt).
PIECES = Dim(
    "N-1", Range(1, MAX_DEMO_SAMPLES - 1, "1", "one piece between two demo samples", integer=True)
)
#: The DMP's forcing-term rows (7 for ``joint7``, 6 for ``cartesian``) and weights per row.
DMP_ROWS = Dim("rows", Range(6, 7, "1", "6 (cartesian) or 7 (joint7) dimensions", integer=True))
DMP_WEIGHTS = Dim(
    "n_weights", Range(2, MAX_DMP_WEIGHTS, "1", "what fit --dmp-weights takes", integer=True)
)

#: Arrays of a ``model-ds`` file.
MODEL_DS_ARRAYS: dict[str, ArraySpec] = {
    "h1_centers": ArraySpec((K, 3)),
    "h1_vectors": ArraySpec((K, 3)),
    "h1_rhos": ArraySpec((K,)),
    "h1_scale": ArraySpec(()),
    "x_end": ArraySpec((3,)),
    "q_end": ArraySpec((4,)),
    "x_a1": ArraySpec((3,)),
    "rot_b1": ArraySpec((3,)),
    "g1_coef": ArraySpec((4, PIECES, 3)),
    "demo_t": ArraySpec((N,)),
    "demo_positions": ArraySpec((N, 3)),
    "demo_quaternions": ArraySpec((N, 4)),
    "force_smoothed": ArraySpec((N,), required=False),
    "force_raw": ArraySpec((N,), required=False),
    "g1_maps": ArraySpec((Dim("K1", MAP_COUNT_RANGE), 7), required=False),
    "g2_maps": ArraySpec((Dim("K2", MAP_COUNT_RANGE), 7), required=False),
}
#: The optional orientation maps of a ``model-ds`` file (the iterative g1 and g2).
_DS_ORIENTATION_MAPS = ("g1_maps", "g2_maps")

#: Arrays of a ``model-dmp`` file (versions 1 and 2); ``weights`` is (7 or 6, n_weights),
#: checked against the settings when the model is rebuilt, and bounded in magnitude (weights
#: times 1e300 overflowed the rollout with six lines of numpy warnings).
MODEL_DMP_ARRAYS: dict[str, ArraySpec] = {
    "weights": ArraySpec((DMP_ROWS, DMP_WEIGHTS), values=DMP_WEIGHT_RANGE),
    "start_y": ArraySpec((7,)),
    "goal_y": ArraySpec((7,)),
    "demo_t": ArraySpec((N,)),
    "demo_positions": ArraySpec((N, 3)),
    "demo_quaternions": ArraySpec((N, 4)),
    "force": ArraySpec((N,), required=False),
    "force_raw": ArraySpec((N,), required=False),
}


def _stroke_arrays(i: int) -> dict[str, ArraySpec]:
    """Stroke ``i``'s arrays in a ``model-strokes`` file (present for ``i`` < the count)."""
    return {
        f"s{i}_h1": ArraySpec((Dim(f"K{i}", MAP_COUNT_RANGE), 7), required=False),
        f"s{i}_g1_coef": ArraySpec((4, Dim(f"N{i}-1", PIECES.range), 3), required=False),
        f"s{i}_frame": ArraySpec((4,), required=False),
    }


#: Arrays of a ``model-strokes`` file: the whole demo, then each stroke's.
MODEL_STROKES_ARRAYS: dict[str, ArraySpec] = {
    "demo_t": ArraySpec((N,)),
    "demo_positions": ArraySpec((N, 3)),
    "demo_quaternions": ArraySpec((N, 4)),
    "force_smoothed": ArraySpec((N,), required=False),
    "force_raw": ArraySpec((N,), required=False),
}
for _i in range(MAX_STROKES):
    MODEL_STROKES_ARRAYS.update(_stroke_arrays(_i))

#: The arrays each kind declares; :func:`posedyn_cli.io.model_file.load_model` refuses an
#: array not listed for the file's kind, a missing required one, and one of another dtype
#: or shape, before any data is decompressed. ``N`` (demo samples) and ``K``
#: (diffeomorphism maps) must agree across a file's arrays and stay within what ``fit``
#: can write.
MODEL_LAYOUTS: dict[str, Mapping[str, ArraySpec]] = {
    DS_KIND: MODEL_DS_ARRAYS,
    DMP_KIND: MODEL_DMP_ARRAYS,
    STROKES_KIND: MODEL_STROKES_ARRAYS,
}

#: The pose DS's array fields (besides the map's ``h1_*`` and the force), named as in the
#: file and as the fitted model's attributes.
_DS_ARRAY_FIELDS = (
    "x_end",
    "q_end",
    "x_a1",
    "rot_b1",
    "g1_coef",
    "demo_t",
    "demo_positions",
    "demo_quaternions",
)
#: The prefix of the diffeomorphism's arrays in a ``model-ds`` file.
DS_MAP_PREFIX = "h1_"

#: The DMP's array fields, named as in the file and as the fitted model's attributes.
_DMP_ARRAY_FIELDS = ("weights", "start_y", "goal_y", "demo_t", "demo_positions", "demo_quaternions")
#: The DMP's settings (header ``dmp``), with their types.
_DMP_SETTINGS = {
    "variant": str,
    "n_weights": int,
    "alpha_y": float,
    "beta_y": float,
    "execution_time": float,
    "dt": float,
}

#: The ranges of the DMP's numeric settings (header ``dmp``), as ``fit`` writes them.
DMP_SETTING_RANGES = {**DMP_HEADER_RANGES, **field_ranges(DmpSettings)}

#: ``model-dmp``/1 statistics: old key -> (SI key, factor to SI; None: degrees to rad).
_DMP_V1_STATS: dict[str, tuple[str, float | None]] = {
    "fit_time_s": ("fit_time", 1.0),
    "rmse_position_mm": ("position_rms", 1e-3),
    "max_position_mm": ("position_max", 1e-3),
    "goal_position_mm": ("end_error", 1e-3),
    "rmse_orientation_deg": ("orientation_rms", None),
    "max_orientation_deg": ("orientation_max", None),
}


def _require_kind(model: ModelFile, kind: str) -> None:
    """Raise :class:`DataError` unless ``model`` is of ``kind`` in a version this reads."""
    readable = MODEL_VERSIONS[kind]
    if model.kind != kind or model.version not in readable:
        raise DataError(
            f"model is {model.kind!r} version {model.version}, expected {kind!r} version "
            + " or ".join(str(v) for v in readable)
        )


def dmp_stats_v1_to_si(stats: Mapping[str, Any]) -> dict[str, Any]:
    """``model-dmp``/1 statistics (mm, deg) under the version-2 SI keys (m, rad).

    Keys of version 1 without a unit (``regularization``, ``forcing_tail_ratio``, …) and
    unknown keys are kept as they are.
    """
    out: dict[str, Any] = {}
    for key, value in stats.items():
        if key in _DMP_V1_STATS:
            new, factor = _DMP_V1_STATS[key]
            v = float(value)
            out[new] = math.radians(v) if factor is None else v * factor
        else:
            out[key] = value
    return out


def dmp_to_file(fields: Mapping[str, Any], meta: Mapping[str, Any]) -> ModelFile:
    """The ``model-dmp``/2 content of a fitted DMP.

    Parameters
    ----------
    fields : mapping
        The DMP's fields: ``variant``, ``n_weights``, ``alpha_y``, ``beta_y``,
        ``execution_time``, ``dt``, the arrays ``weights``, ``start_y``, ``goal_y``,
        ``demo_t``, ``demo_positions``, ``demo_quaternions``, ``stats`` (SI), and
        ``force_values``/``force_raw``/``force_lam`` (all ``None`` without a force).
    meta : mapping
        Caller's metadata (provenance, command); the keys ``"dmp"`` (the settings) and
        ``"fit_stats"`` are set here.
    """
    arrays: dict[str, np.ndarray] = {k: fields[k] for k in _DMP_ARRAY_FIELDS}
    settings: dict[str, Any] = {k: fields[k] for k in _DMP_SETTINGS}
    has_force = fields["force_values"] is not None
    settings["has_force"] = has_force
    if has_force:
        arrays["force"] = fields["force_values"]
        arrays["force_raw"] = fields["force_raw"]
        settings["force_lam"] = fields["force_lam"]
    header = {**dict(meta), "dmp": settings, "fit_stats": dict(fields["stats"])}
    return ModelFile(kind=DMP_KIND, version=DMP_VERSION, arrays=arrays, meta=header)


def dmp_from_file(model: ModelFile) -> dict[str, Any]:
    """The fields of a ``model-dmp`` file (version 1 or 2), as :func:`dmp_to_file` takes them.

    Arrays come back as float64, settings as their types, statistics in SI (version 1's
    converted); ``force_values``/``force_raw``/``force_lam`` are ``None`` without a force
    (``force_lam`` NaN when a force was stored without it).

    Raises
    ------
    DataError
        If the model is of another kind or version, lacks arrays or settings, holds
        settings of the wrong type, or a force of another length than the demo.
    """
    _require_kind(model, DMP_KIND)
    arrays = model.arrays
    required = [k for k, spec in MODEL_DMP_ARRAYS.items() if spec.required]
    missing = [k for k in required if k not in arrays]
    settings = model.meta.get("dmp")
    if missing or not isinstance(settings, dict):
        what = ", ".join(missing) if missing else "the 'dmp' settings"
        raise DataError(f"DMP model file lacks {what}")
    try:
        settings = check_header(settings, DMP_SETTING_RANGES, "dmp")
        fields: dict[str, Any] = {k: kind(settings[k]) for k, kind in _DMP_SETTINGS.items()}
        stats = dict(model.meta.get("fit_stats", {}))
        fields["stats"] = dmp_stats_v1_to_si(stats) if model.version == 1 else stats
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise DataError(f"DMP model file has bad settings ({exc})") from None
    for k in _DMP_ARRAY_FIELDS:
        fields[k] = np.asarray(arrays[k], dtype=np.float64)
    fields["force_values"] = fields["force_raw"] = fields["force_lam"] = None
    if "force" in arrays:
        values = np.asarray(arrays["force"], dtype=np.float64)
        raw = np.asarray(arrays.get("force_raw", values), dtype=np.float64)
        n = len(fields["demo_t"])
        if values.shape != (n,) or raw.shape != (n,):
            raise DataError("DMP model file has a force profile of the wrong length")
        try:
            lam = float(settings.get("force_lam", "nan"))
        except (TypeError, ValueError) as exc:
            raise DataError(f"DMP model file has bad settings ({exc})") from None
        fields.update(force_values=values, force_raw=raw, force_lam=lam)
    return fields


def ds_to_file(fields: Mapping[str, Any], meta: Mapping[str, Any]) -> ModelFile:
    """The ``model-ds``/1 content of a fitted pose DS.

    Parameters
    ----------
    fields : mapping
        The DS's fields: the map's arrays under ``h1_*`` (``h1_centers``, ``h1_vectors``,
        ``h1_rhos``, ``h1_scale``), the arrays ``x_end``, ``q_end``, ``x_a1``, ``rot_b1``,
        ``g1_coef``, ``demo_t``, ``demo_positions``, ``demo_quaternions``; ``dt``,
        ``n_samples``, ``duration`` (s), ``settings`` (a plain dict), ``stats`` (SI),
        ``force_values``/``force_raw``/``force_lam`` (all ``None`` without a force), and
        ``g1_maps``/``g2_maps`` (``None`` for the spline form).
    meta : mapping
        Caller's metadata (provenance, command); the keys ``method``, ``dt``,
        ``n_samples``, ``duration``, ``settings``, ``stats`` and ``force_lam`` are set here.
    """
    arrays: dict[str, np.ndarray] = {
        k: fields[k] for k in MODEL_DS_ARRAYS if k.startswith(DS_MAP_PREFIX)
    }
    arrays.update({k: fields[k] for k in _DS_ARRAY_FIELDS})
    if fields["force_values"] is not None:
        arrays["force_smoothed"] = fields["force_values"]
        arrays["force_raw"] = fields["force_raw"]
    for name in _DS_ORIENTATION_MAPS:
        if fields.get(name) is not None:
            arrays[name] = fields[name]
    header = {
        **dict(meta),
        "method": "ds",
        "dt": fields["dt"],
        "n_samples": fields["n_samples"],
        "duration": fields["duration"],
        "settings": fields["settings"],
        "stats": fields["stats"],
        "force_lam": None if fields["force_values"] is None else fields["force_lam"],
    }
    return ModelFile(kind=DS_KIND, version=DS_VERSION, arrays=arrays, meta=header)


def ds_from_file(model: ModelFile) -> dict[str, Any]:
    """The fields of a ``model-ds``/1 file, as :func:`ds_to_file` takes them.

    Arrays come back as float64 (``g1_coef`` C-ordered), ``settings`` and ``stats`` as
    dicts, ``dt`` as stored (checked by the model); ``force_values``/``force_raw``/
    ``force_lam`` are ``None`` without a force (``force_lam`` NaN when a force was stored
    without it, ``force_raw`` the smoothed values when only those were stored).

    Raises
    ------
    DataError
        If the model is of another kind or version, lacks arrays, or holds settings or
        statistics that are not tables.
    """
    _require_kind(model, DS_KIND)
    arrays = model.arrays
    missing = [k for k, spec in MODEL_DS_ARRAYS.items() if spec.required and k not in arrays]
    if missing:
        raise DataError(f"model-ds file lacks array(s) {', '.join(missing)}")
    meta = model.meta
    settings, stats = meta.get("settings", {}), meta.get("stats", {})
    if not isinstance(settings, dict) or not isinstance(stats, dict):
        raise DataError("model-ds file has settings or statistics that are not tables")
    fields: dict[str, Any] = {k: arrays[k] for k in MODEL_DS_ARRAYS if k.startswith(DS_MAP_PREFIX)}
    for k in _DS_ARRAY_FIELDS:
        fields[k] = np.asarray(arrays[k], dtype=np.float64)
    fields["g1_coef"] = np.ascontiguousarray(fields["g1_coef"])
    for name in _DS_ORIENTATION_MAPS:
        fields[name] = (
            np.ascontiguousarray(arrays[name], dtype=np.float64) if name in arrays else None
        )
    fields.update(dt=meta.get("dt"), settings=dict(settings), stats=dict(stats))
    fields["force_values"] = fields["force_raw"] = fields["force_lam"] = None
    if "force_smoothed" in arrays:
        values = np.asarray(arrays["force_smoothed"], dtype=np.float64)
        lam = meta.get("force_lam")
        try:
            lam_value = math.nan if lam is None else FORCE_LAM_RANGE.check(lam, "header force_lam")
        except (TypeError, ValueError) as exc:
            raise DataError(f"model-ds file has a bad force_lam ({exc})") from None
        fields.update(
            force_values=values,
            force_raw=np.asarray(arrays.get("force_raw", values), dtype=np.float64),
            force_lam=lam_value,
        )
    return fields


def write_model_file(path: str | Path, model: ModelFile) -> Path:
    """Write a model file's content atomically (see :func:`.model_file.save_model`)."""
    return save_model(path, model.kind, model.version, model.arrays, model.meta)
