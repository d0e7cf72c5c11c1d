"""The pose DS (paper §2.2) in the planner registry: one stroke (``model-ds``) or many
(``model-strokes``, :mod:`posedyn_cli.learning.stroke_ds`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from posedyn_cli.errors import ConfigError
from posedyn_cli.interfaces.planner import Planner
from posedyn_cli.io.model_codecs import STROKES_KIND
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning import pose_ds
from posedyn_cli.learning.nearest_force import NearestDemoForce
from posedyn_cli.learning.settings import FitSettings, PoseDSSettings
from posedyn_cli.planners.method import RunOptions
from posedyn_cli.planners.method import given as _given

__all__ = ["DS", "PoseDSMethod"]


class PoseDSMethod:
    """The pose DS: ``fit`` is :func:`~posedyn_cli.learning.pose_ds.fit_pose_ds` with the
    demo's smoothed force (eq. 13), the planner a
    :class:`~posedyn_cli.learning.pose_ds.PoseDSPlanner` (or a
    :class:`~posedyn_cli.learning.stroke_ds.StrokePlanner` for a model of many strokes)."""

    name: str = "ds"
    model_kinds: tuple[str, ...] = (pose_ds.MODEL_KIND, STROKES_KIND)
    own_interaction_gains: bool = False
    fit_options: tuple[str, ...] = (
        "n_maps",
        "match_beta",
        "rho_fraction",
        "tolerance",
        "beta",
        "p_ratio",
        "resume_gate",
        "orientation_maps",
        "gamma1_divisor",
        "start_pin",
        "strokes",
    )
    error_kind: str = "matching"
    distinct_end: bool = True

    def fit_settings(
        self,
        n_maps: int | None = None,
        match_beta: float | None = None,
        rho_fraction: float | None = None,
        tolerance: float | None = None,
        beta: float | None = None,
        p_ratio: float | None = None,
        force_lam: float | None = None,
        resume_gate: float | None = None,
        orientation_maps: str | None = None,
        gamma1_divisor: str | None = None,
        start_pin: bool | None = None,
        **others: Any,
    ) -> PoseDSSettings:
        """:class:`PoseDSSettings` from ``fit``'s options (None: the default)."""
        given = _given(
            n_maps=n_maps, beta=match_beta, rho_fraction=rho_fraction, tolerance=tolerance
        )
        try:
            return PoseDSSettings(
                matching=FitSettings(**given),
                **_given(
                    beta=beta,
                    p_ratio=p_ratio,
                    force_lam=force_lam,
                    resume_gate=resume_gate,
                    orientation_maps=orientation_maps,
                    gamma1_divisor=gamma1_divisor,
                    start_pin=start_pin,
                ),
            )
        except ValueError as exc:
            raise ConfigError(f"fit settings: {exc}") from None

    def prepare(self, announce: Callable[[str], None] | None = None) -> float:
        """Compile the DS kernels or load them from numba's cache (seconds)."""
        from posedyn_cli.learning.ds_kernels import warm_up

        return warm_up(announce)

    def step_compile_note(self) -> str | None:
        """The note when numba's cache lacks the DS step kernels."""
        from posedyn_cli.learning.diffeo_jit import cache_place
        from posedyn_cli.learning.ds_kernels import is_cached

        if is_cached(("step_kernel", "planner_step")):
            return None
        return f"compiling the DS step with numba (once, then cached {cache_place()}) ..."

    def warning(self, demo: Trajectory) -> str | None:
        """The one line when the demo reverses, revisits or crosses itself."""
        from posedyn_cli.learning.strokes import assess_demo

        return assess_demo(demo.t, demo.positions, demo.quaternions).line()

    def fit(
        self,
        demo: Trajectory,
        settings: PoseDSSettings | None = None,
        path: str | Path | None = None,
    ) -> pose_ds.PoseDSModel:
        """Fit the pose DS and the demo's force profile (``stats["force_fit_time"]``, s)."""
        from posedyn_cli.learning.force_profile import demo_force_profile

        settings = settings or PoseDSSettings()
        model = pose_ds.fit_pose_ds(demo.t, demo.positions, demo.quaternions, None, settings)
        tic = time.perf_counter()
        model.force = demo_force_profile(demo, lam=settings.force_lam, path=path)
        model.stats["force_fit_time"] = (
            time.perf_counter() - tic if model.force is not None else 0.0
        )
        return model

    def load(self, model_file: ModelFile, path: str | Path | None = None) -> Any:
        """The :class:`~posedyn_cli.learning.pose_ds.PoseDSModel` or
        :class:`~posedyn_cli.learning.stroke_ds.StrokeModel` of a loaded file."""
        from posedyn_cli.learning.models import model_from_file

        return model_from_file(model_file, path)

    def planner(self, model: Any, demo: Trajectory, options: RunOptions) -> Planner:
        """The model's planner with the run's caps, resume gate, rate cap and eq. 13 lookup."""
        gate = {} if options.resume_gate is None else {"resume_gate": options.resume_gate}
        rate = {"max_rate": options.max_rate} if options.max_rate else {}
        planner: Planner = model.planner(**options.caps, **gate, **rate)
        if options.force_lookup == "nearest":
            planner = NearestDemoForce(planner, model.demo_positions)
        return planner

    def run_name(self, model: Any) -> str:
        """``ds``."""
        return self.name


DS = PoseDSMethod()
