"""The offline baseline (paper §3.2) in the planner registry: the demonstration played back
against time, built from the demo itself (no model file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.interfaces.planner import Planner
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.planners.method import NothingToPrepare, RunOptions

__all__ = ["OFFLINE", "OfflineMethod"]


class OfflineMethod(NothingToPrepare):
    """The offline playback: its "model" is the demo (``fit`` returns it), the planner an
    :class:`~posedyn_cli.learning.playback.OfflinePlanner` in the run's playback mode."""

    name: str = "offline"
    model_kinds: tuple[str, ...] = ()
    own_interaction_gains: bool = False
    fit_options: tuple[str, ...] = ()
    error_kind: str = "reproduction"
    distinct_end: bool = False

    def fit(self, demo: Trajectory, settings: Any = None, path: str | Path | None = None) -> Any:
        """The demo itself: the playback needs nothing fitted."""
        return demo

    def load(self, model_file: ModelFile, path: str | Path | None = None) -> Any:
        """Refused: the offline playback has no model file."""
        raise ConfigError("--planner offline plays the demo back and takes no --model")

    def planner(self, model: Any, demo: Trajectory, options: RunOptions) -> Planner:
        """The demo's playback with the run's mode, feedback gain and speed caps."""
        from posedyn_cli.learning.playback import OfflinePlanner

        if not demo.has_wrench:
            raise DataError("offline playback needs the demo's wrench columns (fx..tz)")
        return OfflinePlanner.from_demo(
            demo,
            mode=options.offline_playback,
            feedback_gain=options.offline_feedback_gain,
            **options.caps,
        )

    def run_name(self, model: Any) -> str:
        """``offline``."""
        return self.name


OFFLINE = OfflineMethod()
