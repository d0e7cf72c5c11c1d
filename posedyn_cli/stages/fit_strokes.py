"""``posedyn fit --strokes``: one pose DS per stroke of a demo, in one ``model-strokes`` file.

Also the check behind ``fit``'s warning that one DS cannot follow a demo
(:func:`stroke_warning`). The split and the model are :mod:`posedyn_cli.learning.strokes`
and :mod:`posedyn_cli.learning.stroke_ds`.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.force_profile import demo_force_profile
from posedyn_cli.learning.settings import PoseDSSettings
from posedyn_cli.learning.stroke_ds import fit_strokes
from posedyn_cli.learning.strokes import assess_demo

__all__ = ["parse_strokes", "run_fit_strokes", "stroke_warning"]


def parse_strokes(text: str) -> str | list[float]:
    """``auto`` or ``T1,T2,…`` (s from the demo's start) of ``--strokes`` (ConfigError)."""
    text = text.strip()
    if text.lower() == "auto":
        return "auto"
    try:
        times = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(
            f"option --strokes: {text!r}: expected auto or boundary times T1,T2,... in s"
        ) from None
    if not all(math.isfinite(v) for v in times):
        raise ConfigError(f"option --strokes: {text!r}: times must be finite numbers of s")
    return times


def stroke_warning(demo: Trajectory) -> str | None:
    """The one-line warning when one pose DS cannot follow ``demo`` (None when it can)."""
    return assess_demo(demo.t, demo.positions, demo.quaternions).line()


def run_fit_strokes(
    demo: Trajectory,
    demo_path: Path,
    out_path: str | Path,
    strokes: str,
    settings: PoseDSSettings,
    force_lam: float | None,
    meta: dict[str, Any],
) -> dict[str, Any]:
    """Fit and write the stroke model; the figures ``fit`` reports.

    Returns
    -------
    dict
        ``path``, ``fit_time``/``force_time`` (s), ``position_rms``/``position_max`` (m)
        and ``orientation_rms``/``orientation_max`` (rad) of the matching over every
        stroke's samples, ``n_maps`` (all strokes), ``n_strokes``, ``spans`` (s).

    Raises
    ------
    ConfigError
        A ``--strokes`` time outside the demo or leaving an empty stroke; the iterative
        orientation maps (a stroke model stores each stroke's g1 spline only).
    DataError
        The demo splits into more strokes than a model holds, or a stroke ends where it
        starts.
    """
    if settings.orientation_maps != "spline":
        raise ConfigError(
            f"option --strokes: a model of many strokes holds each stroke's g1 spline only, "
            f"not orientation_maps = {settings.orientation_maps!r} (fit one DS, or the spline)"
        )
    spec = parse_strokes(strokes)
    try:
        model = fit_strokes(demo.t, demo.positions, demo.quaternions, None, settings, spec)
    except ValueError as exc:
        if spec == "auto" or "stroke time" not in str(exc):
            raise DataError(f"fit --strokes {strokes}: {exc}", demo_path) from None
        raise ConfigError(f"option --strokes: {exc}") from None
    tic = time.perf_counter()
    model.force = demo_force_profile(demo, lam=force_lam, path=demo_path)
    force_time = time.perf_counter() - tic if model.force is not None else 0.0
    path = model.save(out_path, meta)
    st = [m.stats for m in model.strokes]
    n = np.array([m.n_samples for m in model.strokes], dtype=np.float64)
    return {
        "path": Path(path),
        "fit_time": float(sum(s["fit_time"] for s in st)),
        "force_time": force_time,
        "position_rms": float(
            np.sqrt(np.sum(n * np.square([s["position_rms"] for s in st])) / n.sum())
        ),
        "position_max": float(max(s["position_max"] for s in st)),
        "orientation_rms": float(
            np.sqrt(np.sum(n * np.square([s["orientation_rms"] for s in st])) / n.sum())
        ),
        "orientation_max": float(max(s["orientation_max"] for s in st)),
        "n_maps": int(sum(s["n_maps"] for s in st)),
        "n_strokes": model.n_strokes,
        "spans": model.spans,
    }
