"""``posedyn fit``: learn a pose DS (or the DMP baseline) from one demonstration.

The demo is a trajectory Parquet (docs/file-contracts.md): tool-tip poses in {B}, optionally the
contact wrench ``F_e`` in {E} (``fz`` = normal force, positive pressing), whose normal
force the model stores smoothed for the desired-force lookup of eq. 13.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli import __version__, planners
from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import WRENCH_COLUMNS, Trajectory, read_trajectory
from posedyn_cli.learning.recording_kind import check_kind, classify_demo
from posedyn_cli.learning.settings import (
    DEMO_DURATION_RANGE,
    MAX_DEMO_SAMPLES,
    MIN_DEMO_SAMPLES,
    DmpSettings,
    DSFitTable,
    PoseDSSettings,
)
from posedyn_cli.stages.demo_checks import check_demo_motion
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline

__all__ = ["FitResult", "ds_settings", "dmp_settings", "fit_table", "run_fit"]

#: Fewest demo samples ``fit`` accepts.
MIN_SAMPLES = MIN_DEMO_SAMPLES
#: A demo (for the DS) must end at least this far from where it starts, m.
MIN_START_END = 1e-3


@dataclass(frozen=True)
class FitResult:
    """Summary of a fit, for the command's report.

    Attributes
    ----------
    path : Path
        The model file written.
    method : str
        ``"ds"`` or ``"dmp"``.
    fit_time : float
        Time of the fit proper, s (DS: maps h1/g1; the force smoothing is ``force_time``).
    force_time : float
        Time of the force smoothing, s (0 without wrench columns).
    position_error : float
        RMS matching (DS) or reproduction (DMP) position error, m.
    position_max : float
        Its maximum, m.
    orientation_error : float
        RMS orientation error, rad.
    orientation_max : float
        Its maximum, rad.
    n_samples : int
        Demo samples.
    jit_time : float
        Compiling (or loading from numba's cache) the DS kernels before the fit, s.
    details : dict
        Method-specific statistics.
    recording : str or None
        The demo's kind in one line (None: no contact force to tell it from).
    """

    path: Path
    method: str
    fit_time: float
    force_time: float
    position_error: float
    position_max: float
    orientation_error: float
    orientation_max: float
    n_samples: int
    jit_time: float
    details: dict[str, Any]
    recording: str | None = None
    #: One line when one pose DS cannot follow the demo (``--strokes`` not given).
    warning: str | None = None
    #: What the errors measure: ``"matching"`` (the DS's map) or ``"reproduction"`` (a
    #: rollout: the DMP's).
    error_kind: str = "matching"


def check_demo(demo: Trajectory, path: Path, distinct_end: bool) -> None:
    """Reject demos the method cannot learn (raises DataError naming the file);
    ``distinct_end``: the method needs the demo to end away from its start (the DS)."""
    if len(demo) > MAX_DEMO_SAMPLES:
        raise DataError(
            f"has {len(demo):,} rows, fit takes at most {MAX_DEMO_SAMPLES:,} demo samples "
            "(resample the recording)",
            path,
        )
    span = float(demo.t[-1] - demo.t[0])
    problem = DEMO_DURATION_RANGE.problem(span)
    if problem is not None:
        raise DataError(f"column t: the demo's duration {problem}", path)
    check_demo_motion(demo, path)
    p = demo.positions
    gap = float(np.linalg.norm(p[-1] - p[0]))
    if distinct_end and gap < MIN_START_END:
        raise DataError(
            f"demo ends where it starts ({gap * 1e3:.3g} mm apart): the pose DS needs the end "
            f"point at least {MIN_START_END * 1e3:g} mm from the start",
            path,
        )


def ds_settings(**options: Any) -> PoseDSSettings:
    """:class:`PoseDSSettings` from ``fit``'s options (None: the default; ConfigError if bad)."""
    settings: PoseDSSettings = planners.get("ds").fit_settings(**options)
    return settings


def dmp_settings(variant: str | None = None, n_weights: int | None = None) -> DmpSettings:
    """:class:`DmpSettings` from the given options (None: the default; ConfigError if bad)."""
    settings: DmpSettings = planners.get("dmp").fit_settings(
        dmp_variant=variant, dmp_weights=n_weights
    )
    return settings


def fit_table(pipeline: str | Path | None) -> DSFitTable:
    """The ``[fit]`` table of a pipeline file (its defaults without a file or the table).

    Raises
    ------
    ConfigError
        A missing or bad pipeline file, or a bad key of any of its tables.
    """
    if pipeline is None:
        return DSFitTable()
    return section(load_checked_pipeline(pipeline), "fit", DSFitTable, required=False)


@writes_outputs("out_path")
def run_fit(
    demo_path: str | Path,
    out_path: str | Path,
    method: str = "ds",
    dmp_variant: str | None = None,
    n_maps: int | None = None,
    match_beta: float | None = None,
    rho_fraction: float | None = None,
    tolerance: float | None = None,
    beta: float | None = None,
    p_ratio: float | None = None,
    dmp_weights: int | None = None,
    force_lam: float | None = None,
    command: str | None = None,
    resume_gate: float | None = None,
    announce: Callable[[str], None] | None = None,
    no_force: bool = False,
    accept: str | None = None,
    strokes: str | None = None,
    orientation_maps: str | None = None,
    gamma1_divisor: str | None = None,
    start_pin: bool | None = None,
    pipeline: str | Path | None = None,
) -> FitResult:
    """Fit a model to a demo and write the model file atomically.

    Every setting left ``None`` takes its value from the pipeline's ``[fit]`` table when
    ``pipeline`` is given (the DS's form: ``orientation_maps``, ``gamma1_divisor``,
    ``p_ratio``, ``start_pin``), else its default from
    :mod:`posedyn_cli.learning.settings` (``PoseDSSettings``, ``FitSettings``,
    ``DmpSettings``).

    Parameters
    ----------
    demo_path, out_path : path-like
        Demo trajectory Parquet; model file to write (``.npz``).
    method : {"ds", "dmp"}
    dmp_variant : {"joint7", "cartesian"}, optional
        DMP variant (``method="dmp"``).
    n_maps, match_beta, rho_fraction, tolerance : optional
        Diffeomorphic matching: K, step β in (0, 1], ρ bound fraction, early-stop distance (m).
    beta : float, optional
        Orientation gain of the latent DS, 1/s, negative.
    p_ratio : float, optional
        a in ``P = R diag(−1, −a, −a) Rᵀ``.
    dmp_weights : int, optional
        DMP basis functions per dimension.
    force_lam : float, optional
        Force smoothing parameter (None: GCV).
    command : str, optional
        The command line, stored in the model's metadata.
    announce : callable, optional
        Called with a one-line message before the numba kernels are compiled (first run).
    resume_gate : float, optional
        d0 of the DS resume gate, m (0: off), stored in the model so every planner built
        from it (``plan``, ``reproduce``) uses it.
    no_force : bool
        Fit the motion alone, with no demonstrated force (``plan`` uses such a model;
        ``reproduce``, a contact task, refuses it). Without it a demo with no wrench
        columns is refused.
    accept : str, optional
        A recording kind other than ``stroke`` to fit anyway
        (:mod:`posedyn_cli.learning.recording_kind`); the model's metadata records it.
    strokes : str, optional
        ``"auto"`` or ``"T1,T2,…"`` (s): one DS per stroke in a ``model-strokes`` file
        (:mod:`posedyn_cli.stages.fit_strokes`); without it a DS fit warns (``warning``)
        when one DS cannot follow the demo.
    orientation_maps : {"spline", "iterative"}, optional
        The form of g1 and g2 (``PoseDSSettings.orientation_maps``).
    gamma1_divisor : {"N-1", "N"}, optional
        The count of eq. 12 (``PoseDSSettings.gamma1_divisor``).
    start_pin : bool, optional
        Pin h1 at the demo's start point (``PoseDSSettings.start_pin``).
    pipeline : path-like, optional
        A pipeline file whose ``[fit]`` table gives the DS settings left ``None``
        (:class:`~posedyn_cli.learning.settings.DSFitTable`); the whole file is checked.

    Raises
    ------
    DataError
        Unreadable demo, under 10 samples, non-finite values, a demo that does not move,
        a demo without wrench columns (unless ``no_force``), a demo that is not a stroke
        along a surface (unless ``accept`` names its kind).
    ConfigError
        Bad settings.
    """
    methods = planners.fitting_names()
    if method not in methods:
        raise ConfigError(f"option --method: {method!r}, expected one of {', '.join(methods)}")
    fitter = planners.get(method)
    table = fit_table(pipeline)
    if "orientation_maps" in fitter.fit_options:  # the [fit] table is the pose DS's form
        orientation_maps = orientation_maps or table.orientation_maps
        gamma1_divisor = gamma1_divisor or table.gamma1_divisor
        p_ratio = table.p_ratio if p_ratio is None else p_ratio
        start_pin = table.start_pin if start_pin is None else start_pin
    if strokes is not None and "strokes" not in fitter.fit_options:
        raise ConfigError(f"option --strokes does not apply to --method {method}")
    demo_path = Path(demo_path)
    demo = read_trajectory(demo_path, kinds=("demo", "trajectory"), min_rows=MIN_SAMPLES)
    check_demo(demo, demo_path, fitter.distinct_end and strokes is None)
    if not demo.has_wrench and not no_force:
        raise DataError(
            f"no wrench columns ({', '.join(WRENCH_COLUMNS)}): the contact task needs demo 2's "
            "contact force (eq. 13; import the recording with actual_TCP_force), or give "
            "--no-force to fit the motion alone (for plan; reproduce refuses it)",
            demo_path,
        )
    if no_force and demo.has_wrench:  # the motion alone: the force columns are left out
        demo = Trajectory(
            demo.data.drop(columns=list(WRENCH_COLUMNS)),
            demo.kind,
            demo.meta,
            {k: v for k, v in demo.fields.items() if k not in WRENCH_COLUMNS},
        )
    kind = None if no_force else classify_demo(demo)
    try:
        accepted = check_kind(kind, accept)
    except ValueError as exc:
        raise DataError(str(exc), demo_path) from None
    check_output_file(out_path, (demo_path,))
    meta = {
        "command": command or "fit",
        "demo": str(demo_path),
        "posedyn": __version__,
        "demo_meta": demo.meta,
        "recording_kind": None if kind is None else kind.meta(accepted),
    }
    if pipeline is not None:
        meta["pipeline"] = str(pipeline)
    recording = None
    if kind is not None:
        recording = kind.line() + (f"; accepted with --accept {kind.kind}" if accepted else "")
    settings = fitter.fit_settings(
        n_maps=n_maps,
        match_beta=match_beta,
        rho_fraction=rho_fraction,
        tolerance=tolerance,
        beta=beta,
        p_ratio=p_ratio,
        force_lam=force_lam,
        resume_gate=resume_gate,
        dmp_variant=dmp_variant,
        dmp_weights=dmp_weights,
        orientation_maps=orientation_maps,
        gamma1_divisor=gamma1_divisor,
        start_pin=start_pin,
    )
    jit_time = fitter.prepare(announce)
    if strokes is not None:
        from posedyn_cli.stages.fit_strokes import run_fit_strokes

        r = run_fit_strokes(demo, demo_path, out_path, strokes, settings, force_lam, meta)
        return FitResult(
            path=r["path"],
            method=fitter.name,
            fit_time=r["fit_time"],
            force_time=r["force_time"],
            position_error=r["position_rms"],
            position_max=r["position_max"],
            orientation_error=r["orientation_rms"],
            orientation_max=r["orientation_max"],
            n_samples=len(demo),
            jit_time=jit_time,
            details=r,
            recording=recording,
            error_kind=fitter.error_kind,
        )
    warning = fitter.warning(demo)
    model = fitter.fit(demo, settings, demo_path)
    path = model.save(out_path, {**meta, "method": fitter.name})
    s = dict(model.stats)
    return FitResult(
        path=Path(path),
        method=fitter.name,
        fit_time=float(s["fit_time"]),
        force_time=float(s.get("force_fit_time", 0.0)),
        position_error=float(s["position_rms"]),
        position_max=float(s["position_max"]),
        orientation_error=float(s["orientation_rms"]),
        orientation_max=float(s["orientation_max"]),
        n_samples=len(demo),
        jit_time=jit_time,
        details=s,
        recording=recording,
        warning=warning,
        error_kind=fitter.error_kind,
    )
