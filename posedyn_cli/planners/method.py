"""What every planning method provides (:class:`PlannerMethod`) and what a run hands it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:  # this module stays light: the registry is read for --help
    from posedyn_cli.interfaces.planner import Planner
    from posedyn_cli.io.model_file import ModelFile
    from posedyn_cli.io.trajectory import Trajectory

__all__ = ["NothingToPrepare", "PlannerMethod", "RunOptions", "given"]


def given(**values: Any) -> dict[str, Any]:
    """The values that were given (not None): the rest take the settings' defaults."""
    return {k: v for k, v in values.items() if v is not None}


@dataclass(frozen=True)
class RunOptions:
    """The run-time options a reproduction hands every planner (``[reproduce]``).

    Attributes
    ----------
    max_linear_speed, max_angular_speed : float
        Caps on the planner's step velocities, m/s and rad/s (``inf``: none).
    resume_gate : float or None
        The DS's resume gate d0, m (None: the model's own).
    max_rate : float or None
        The DS's cap on its latent rate, 1/s (None: none).
    offline_playback : {"reference", "feed-forward", "printed"}
        The offline playback's mode.
    offline_feedback_gain : float
        Its pose feedback gain, 1/s.
    force_lookup : {"planner", "nearest"}
        Eq. 13's desired force at the planner's own demo index, or at the demo sample
        nearest the current position (the paper's; the DS and the DMP).
    """

    max_linear_speed: float = math.inf
    max_angular_speed: float = math.inf
    resume_gate: float | None = None
    max_rate: float | None = None
    offline_playback: str = "reference"
    offline_feedback_gain: float = 5.0
    force_lookup: str = "planner"

    @property
    def caps(self) -> dict[str, float]:
        """The speed caps as planner keyword arguments."""
        return {
            "max_linear_speed": self.max_linear_speed,
            "max_angular_speed": self.max_angular_speed,
        }


class PlannerMethod(Protocol):
    """One way of planning, as the registry (:mod:`posedyn_cli.planners`) holds it.

    Attributes
    ----------
    name : str
        The ``--planner``/``--method`` name.
    model_kinds : tuple of str
        The model-file kinds it runs (:mod:`posedyn_cli.io.model_codecs`); empty for a
        method that builds its planner from the demo itself (``offline``).
    own_interaction_gains : bool
        Whether its runs take ``[control.interaction]``'s ``dmp_mass``/``dmp_damping``
        (the paper's DMP interaction experiment used its own admittance A).
    fit_options : tuple of str
        The ``posedyn fit`` options (parameter names) only this method takes, beside the
        common ones (``force_lam``); the command refuses another method's.
    error_kind : str
        What ``fit`` reports its error as (``"matching"``: the fitted map against the
        demo; ``"reproduction"``: a rollout against it).
    distinct_end : bool
        Whether it needs a demo that ends away from where it starts (a DS converges to
        its end: an end at the start is no goal).
    """

    name: str
    model_kinds: tuple[str, ...]
    own_interaction_gains: bool
    fit_options: tuple[str, ...]
    error_kind: str
    distinct_end: bool

    def fit_settings(self, **options: Any) -> Any:
        """The method's settings object from ``fit``'s options (None: the default; the
        other methods' options are ignored); ConfigError for a bad value."""
        ...

    def prepare(self, announce: Any = None) -> float:
        """Work before the first fit (compiling kernels); the seconds it took."""
        ...

    def warning(self, demo: Trajectory) -> str | None:
        """One line when the method cannot follow ``demo`` as it is (None: it can)."""
        ...

    def step_compile_note(self) -> str | None:
        """One line to show before the first step when that step compiles kernels (None:
        it will not)."""
        ...

    def fit(self, demo: Trajectory, settings: Any = None, path: str | Path | None = None) -> Any:
        """Fit a model to ``demo`` (a :class:`Trajectory` with positions, orientations and,
        for a contact task, the wrench); ``settings`` is the method's settings object
        (None: its defaults), ``path`` the demo's file for error messages. The model has
        ``save(path, meta)``, ``planner(**options)`` and ``stats`` (``fit_time`` s,
        ``position_rms``/``position_max`` m, ``orientation_rms``/``orientation_max``
        rad)."""
        ...

    def load(self, model_file: ModelFile, path: str | Path | None = None) -> Any:
        """The fitted model of a loaded model file of one of :attr:`model_kinds`
        (:class:`~posedyn_cli.errors.DataError` naming ``path`` if it cannot be used)."""
        ...

    def planner(self, model: Any, demo: Trajectory, options: RunOptions) -> Planner:
        """The run's planner: from ``model`` (None for a method without model files) and
        the demo the run reproduces, with the run's options."""
        ...

    def run_name(self, model: Any) -> str:
        """The planner's name in a run's files (``ds``, ``dmp``, ``dmp-cartesian``, …)."""
        ...


class NothingToPrepare:
    """The defaults of a method with no settings, no kernels to compile and no demo it
    cannot follow (a base class for :class:`PlannerMethod` implementations)."""

    def fit_settings(self, **options: Any) -> Any:
        """None: no settings."""
        return None

    def prepare(self, announce: Any = None) -> float:
        """Nothing to compile."""
        return 0.0

    def step_compile_note(self) -> str | None:
        """None: nothing to compile."""
        return None

    def warning(self, demo: Trajectory) -> str | None:
        """None: it follows any demo."""
        return None
