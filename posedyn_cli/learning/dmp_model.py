"""The fitted DMP baseline (paper §3.1–3.2) on ``movement_primitives``: what a model holds.

Two variants:

``joint7``
    The paper's: one DMP per coordinate of the 7-vector ``(x, y, z, qw, qx, qy, qz)``
    (``movement_primitives.dmp.DMP(n_dims=7)``), fitted to the hemisphere-continuous demo;
    the quaternion part is renormalised after every step.
``cartesian``
    Ude's quaternion DMP (``movement_primitives.dmp.CartesianDMP``): a DMP on the position
    and one on the orientation in the tangent space of the unit quaternions.

A :class:`DmpFit` holds the forcing-term weights, start and goal, ``τ``, the gains, the
demo samples and the smoothed demo normal force; :meth:`DmpFit.build` rebuilds a fresh
``movement_primitives`` object from them. The fit is :mod:`posedyn_cli.learning.dmp_fit`,
the planner :mod:`posedyn_cli.learning.dmp_planner`; the file's layout is
:mod:`posedyn_cli.io.model_codecs` (kind ``model-dmp``, no pickle), and
:func:`load_dmp` adds the domain checks of what a file holds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from movement_primitives.dmp import DMP, CartesianDMP

from posedyn_cli.errors import DataError
from posedyn_cli.interfaces.planner import MAX_STEPS
from posedyn_cli.io.model_codecs import dmp_from_file, dmp_to_file, write_model_file
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.learning.dmp_planner import GOAL_TOLERANCE, DmpPlanner
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.model_checks import check_demo_times, check_dt, check_unit_quaternions
from posedyn_cli.learning.settings import MAX_DMP_WEIGHTS

VARIANTS = ("joint7", "cartesian")
#: Most basis functions per dimension a DMP model may hold (``fit --dmp-weights``).
MAX_WEIGHTS = MAX_DMP_WEIGHTS
#: ``execution_time`` is the demo's duration (``fit_dmp``); a file's may differ from its
#: ``demo_t`` span by this relative amount (rounding of the subtraction), no more.
DURATION_TOLERANCE = 1e-9
#: movement_primitives' default gain of the transformation system.
DEFAULT_ALPHA_Y = 25.0


def check_variant(variant: str) -> str:
    """``variant`` if it is one of :data:`VARIANTS` (raises ValueError otherwise)."""
    if variant not in VARIANTS:
        raise ValueError(
            f"{variant!r} is not a DMP variant, expected " + " or ".join(repr(v) for v in VARIANTS)
        )
    return variant


def new_dmp(
    variant: str, execution_time: float, dt: float, n_weights: int, alpha_y: float, beta_y: float
) -> DMP | CartesianDMP:
    """A fresh, unfitted movement_primitives object of the given variant."""
    if variant == "joint7":
        return DMP(
            n_dims=7,
            execution_time=execution_time,
            dt=dt,
            n_weights_per_dim=n_weights,
            alpha_y=alpha_y,
            beta_y=beta_y,
        )
    return CartesianDMP(
        execution_time=execution_time,
        dt=dt,
        n_weights_per_dim=n_weights,
        alpha_y=alpha_y,
        beta_y=beta_y,
    )


def get_weights(dmp: DMP | CartesianDMP) -> np.ndarray:
    """Forcing-term weights as (n_forcing_dims, n_weights): 7 rows, or 3 position + 3 rotation."""
    if isinstance(dmp, CartesianDMP):
        return np.vstack([dmp.forcing_term_pos.weights_, dmp.forcing_term_rot.weights_]).copy()
    return dmp.forcing_term.weights_.copy()


def set_weights(dmp: DMP | CartesianDMP, weights: np.ndarray) -> None:
    """Set the forcing-term weights (rows as :func:`get_weights` returns them)."""
    if isinstance(dmp, CartesianDMP):
        dmp.forcing_term_pos.weights_[:, :] = weights[:3]
        dmp.forcing_term_rot.weights_[:, :] = weights[3:]
    else:
        dmp.forcing_term.weights_[:, :] = weights


@dataclass
class DmpFit:
    """A fitted DMP and everything needed to rebuild and run it.

    Attributes
    ----------
    variant : str
        ``"joint7"`` or ``"cartesian"``.
    n_weights : int
        Basis functions per forcing-term dimension.
    alpha_y, beta_y : float
        Gains of the transformation system (same in every dimension).
    execution_time : float
        ``τ``: the demo's duration, s.
    dt : float
        The demo's median sampling period, s.
    weights : ndarray, shape (7, n_weights) or (6, n_weights)
        Forcing-term weights (joint7: one row per coordinate; cartesian: 3 position rows,
        then 3 rotation rows).
    start_y, goal_y : ndarray, shape (7,)
        Demo start and goal ``(x, y, z, qw, qx, qy, qz)`` in {B} (goal on the demo's
        continuous hemisphere).
    demo_t : ndarray, shape (N,)
        Demo sample times relative to the first, s.
    demo_positions : ndarray, shape (N, 3)
        Demo tool-tip positions in {B}, m.
    demo_quaternions : ndarray, shape (N, 4)
        Demo orientations, hemisphere-continuous.
    force : ForceProfile or None
        Smoothed demo normal force ``fz`` (``None`` when the demo has no wrench).
    stats : dict
        SI throughout, under the DS's key names: ``fit_time`` (s); the reproduction from
        the demo start at the demo sample times (errors at equal times):
        ``position_rms``/``position_max`` and ``end_error`` (at the last sample), m;
        ``orientation_rms``/``orientation_max``, rad; the ridge (``regularization``,
        ``regularization_auto``, ``forcing_tail_ratio``, ``max_abs_weight``).
    """

    variant: str
    n_weights: int
    alpha_y: float
    beta_y: float
    execution_time: float
    dt: float
    weights: np.ndarray
    start_y: np.ndarray
    goal_y: np.ndarray
    demo_t: np.ndarray
    demo_positions: np.ndarray
    demo_quaternions: np.ndarray
    force: ForceProfile | None = None
    stats: dict[str, float] = field(default_factory=dict)

    def build(self) -> DMP | CartesianDMP:
        """A fresh movement_primitives object with these weights, start and goal."""
        dmp = new_dmp(
            self.variant, self.execution_time, self.dt, self.n_weights, self.alpha_y, self.beta_y
        )
        set_weights(dmp, self.weights)
        dmp.configure(start_y=self.start_y.copy(), goal_y=self.goal_y.copy())
        return dmp

    def planner(
        self,
        goal_tolerance: float = GOAL_TOLERANCE,
        max_linear_speed: float = math.inf,
        max_angular_speed: float = math.inf,
    ) -> DmpPlanner:
        """A planner running this DMP (:class:`.dmp_planner.DmpPlanner`): ``done`` within
        ``goal_tolerance`` (m) of the goal, the step's velocities capped (m/s, rad/s)."""
        return DmpPlanner(
            self,
            goal_tolerance=goal_tolerance,
            max_linear_speed=max_linear_speed,
            max_angular_speed=max_angular_speed,
        )

    def fields(self) -> dict[str, Any]:
        """The model as plain fields (see :func:`posedyn_cli.io.model_codecs.dmp_to_file`)."""
        f = self.force
        return {
            "variant": self.variant,
            "n_weights": self.n_weights,
            "alpha_y": self.alpha_y,
            "beta_y": self.beta_y,
            "execution_time": self.execution_time,
            "dt": self.dt,
            "weights": self.weights,
            "start_y": self.start_y,
            "goal_y": self.goal_y,
            "demo_t": self.demo_t,
            "demo_positions": self.demo_positions,
            "demo_quaternions": self.demo_quaternions,
            "stats": dict(self.stats),
            "force_values": None if f is None else f.values,
            "force_raw": None if f is None else f.raw,
            "force_lam": None if f is None else f.lam,
        }

    def save(self, path: str | Path, meta: Mapping[str, Any]) -> Path:
        """Write the model file (kind ``model-dmp``, the current version) atomically.

        Parameters
        ----------
        path : path-like
            Output file (``.npz`` archive, no pickle).
        meta : mapping
            Caller's metadata (provenance, command); the settings and ``stats`` are
            added to it.
        """
        return write_model_file(path, dmp_to_file(self.fields(), meta))


def load_dmp(model_file: ModelFile) -> DmpFit:
    """Rebuild a :class:`DmpFit` from a loaded ``model-dmp`` file (version 1 or 2).

    Raises
    ------
    DataError
        If the model is of another kind or version, or lacks or has malformed content.
    """
    f = dmp_from_file(model_file)
    force = None
    if f["force_values"] is not None:
        force = ForceProfile(values=f["force_values"], raw=f["force_raw"], lam=f["force_lam"])
    try:
        variant = check_variant(f["variant"])
        n_weights = f["n_weights"]
        fit = DmpFit(
            variant=variant,
            n_weights=n_weights,
            alpha_y=f["alpha_y"],
            beta_y=f["beta_y"],
            execution_time=f["execution_time"],
            dt=check_dt(f["dt"], "header dmp.dt"),
            weights=f["weights"],
            start_y=f["start_y"],
            goal_y=f["goal_y"],
            demo_t=f["demo_t"],
            demo_positions=f["demo_positions"],
            demo_quaternions=f["demo_quaternions"],
            force=force,
            stats=f["stats"],
        )
        check_demo_times(fit.demo_t)
        check_unit_quaternions(fit.demo_quaternions, "demo_quaternions")
        check_unit_quaternions(fit.start_y[3:], "start_y[3:7]")
        check_unit_quaternions(fit.goal_y[3:], "goal_y[3:7]")
        if not all(math.isfinite(v) for v in (fit.alpha_y, fit.beta_y, fit.execution_time)):
            raise ValueError("alpha_y, beta_y and execution_time must be finite")
        if not 2 <= n_weights <= MAX_WEIGHTS:
            raise ValueError(f"n_weights is {n_weights}, expected 2 to {MAX_WEIGHTS}")
        span = float(fit.demo_t[-1] - fit.demo_t[0])
        if abs(fit.execution_time - span) > DURATION_TOLERANCE * max(span, 1.0):
            raise ValueError(
                f"header dmp.execution_time is {fit.execution_time!r} s, expected the demo's "
                f"duration {span!r} s (demo_t)"
            )
        if fit.execution_time / fit.dt > MAX_STEPS:
            raise ValueError(
                f"execution_time / dt is {fit.execution_time / fit.dt:.3g} steps, above {MAX_STEPS}"
            )
    except ValueError as exc:
        raise DataError(f"DMP model file has bad settings ({exc})") from None
    rows = 7 if variant == "joint7" else 6
    n = len(fit.demo_t)
    if (
        fit.weights.shape != (rows, n_weights)
        or fit.start_y.shape != (7,)
        or fit.goal_y.shape != (7,)
        or fit.demo_positions.shape != (n, 3)
        or fit.demo_quaternions.shape != (n, 4)
        or not fit.execution_time > 0.0
    ):
        raise DataError("DMP model file has arrays of inconsistent shapes")
    return fit
