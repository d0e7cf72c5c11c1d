"""The DMP baseline (paper §3.2) in the planner registry, both variants (``joint7``, the
paper's seven independent DMPs, and ``cartesian``, the quaternion DMP)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from posedyn_cli.errors import ConfigError
from posedyn_cli.interfaces.planner import Planner
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.settings import DmpSettings
from posedyn_cli.planners.method import NothingToPrepare, RunOptions, given

__all__ = ["DMP", "DmpMethod"]


class DmpMethod(NothingToPrepare):
    """The DMP: ``fit`` is :func:`~posedyn_cli.learning.dmp_fit.fit_dmp` (the variant in the
    :class:`~posedyn_cli.learning.settings.DmpSettings`), the planner a
    :class:`~posedyn_cli.learning.dmp_planner.DmpPlanner`; its interaction runs take the
    DMP's own admittance A (paper §3.2)."""

    name: str = "dmp"
    model_kinds: tuple[str, ...] = ("model-dmp",)
    own_interaction_gains: bool = True
    fit_options: tuple[str, ...] = ("dmp_variant", "dmp_weights")
    error_kind: str = "reproduction"
    distinct_end: bool = False

    def fit_settings(
        self,
        dmp_variant: str | None = None,
        dmp_weights: int | None = None,
        force_lam: float | None = None,
        **others: Any,
    ) -> DmpSettings:
        """:class:`DmpSettings` from ``fit``'s options (None: the default)."""
        try:
            return DmpSettings(
                **given(variant=dmp_variant, n_weights=dmp_weights, force_lam=force_lam)
            )
        except ValueError as exc:
            raise ConfigError(f"fit settings: {exc}") from None

    def fit(
        self, demo: Trajectory, settings: DmpSettings | None = None, path: str | Path | None = None
    ) -> Any:
        """Fit the DMP and the demo's force profile (a :class:`DmpFit`); ConfigError for
        settings the fit refuses."""
        from posedyn_cli.learning.dmp_fit import fit_dmp

        try:
            return fit_dmp(demo, path=path, settings=settings or DmpSettings())
        except ValueError as exc:
            raise ConfigError(f"fit --method dmp (--dmp-variant/--dmp-weights): {exc}") from None

    def load(self, model_file: ModelFile, path: str | Path | None = None) -> Any:
        """The :class:`~posedyn_cli.learning.dmp_model.DmpFit` of a loaded file."""
        from posedyn_cli.learning.models import model_from_file

        return model_from_file(model_file, path)

    def planner(self, model: Any, demo: Trajectory, options: RunOptions) -> Planner:
        """The DMP's planner with the run's speed caps and eq. 13 lookup."""
        planner: Planner = model.planner(**options.caps)
        if options.force_lookup == "nearest":
            from posedyn_cli.learning.nearest_force import NearestDemoForce

            planner = NearestDemoForce(planner, model.demo_positions)
        return planner

    def run_name(self, model: Any) -> str:
        """``dmp`` for the paper's variant, ``dmp-<variant>`` for another."""
        variant = str(getattr(model, "variant", "joint7"))
        return self.name if variant == "joint7" else f"{self.name}-{variant}"


DMP = DmpMethod()
