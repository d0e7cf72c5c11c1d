"""Fitting the DMP baseline to a pose demonstration (paper §3.1–3.2).

Regularisation (the fit's stated criterion)
-------------------------------------------
The forcing term of a DMP is a phase-gated sum of normalised radial basis functions,
``f(z) = z Σ ψ_i(z) w_i / Σ ψ_i(z)`` (Ijspeert et al., Neural Computation 25(2), 2013,
eqs. 2.3–2.4). Its convergence to the goal after ``τ`` rests on ``f`` being bounded while
``z → 0``: past the last centre (``z(τ)``) the normalisation hands the whole sum to the
last few weights, so ``f`` past ``τ`` is ``z`` times about the last weight. Ijspeert et al.
fit each weight by locally weighted regression, which keeps every weight near the local
target ``f/z``; ``movement_primitives`` fits all weights at once by least squares over
heavily overlapping basis functions, which on this project's demo (50 weights, no ridge)
gives weights of ±6e5 with alternating signs and a forcing term past ``τ`` up to 3.3 times
its largest value over the demo (a steady push into the mold once the phase is spent).
``fit_dmp(regularization="auto")`` (the default) therefore takes the ridge coefficient
from the demo alone: the smallest ``λ`` of ``0, 1e-10, 1e-9, …, 1e2`` for which, in every
dimension, ``max |f|`` over ``[τ, 3τ]`` (3τ: the run's duration limit) is at most
``max |f|`` over the demo ``[0, τ]``, i.e. the forcing term past ``τ`` stays within the
range the demo itself needed. On the shipped demo that is ``λ = 1e-5`` (tail/demo ratio
0.87, largest weight 2e4; demo rollout RMSE 2.12 mm / 1.31° against 1.97 mm / 1.30°
unregularised). Clamping the phase at ``z(τ)`` instead (the other remedy one might think
of) would keep ``f(z(τ)) ≠ 0`` acting for ever and move the attractor off the goal,
against the DMP's convergence argument, so it is not used. The chosen ``λ``, the grid
position and the ratio are in ``stats``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from movement_primitives.dmp import DMP, CartesianDMP

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import angular_distance, make_continuous, quat_normalize
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.dmp_model import (
    DEFAULT_ALPHA_Y,
    DmpFit,
    check_variant,
    get_weights,
    new_dmp,
)
from posedyn_cli.learning.force_profile import demo_force_profile
from posedyn_cli.learning.settings import DmpSettings

#: Fewest demo samples a fit accepts.
MIN_SAMPLES = 10
#: Ridge coefficients ``fit_dmp(regularization="auto")`` tries, smallest first.
RIDGE_GRID = (0.0, *(10.0**k for k in range(-10, 3)))
#: The forcing term is checked for boundedness over ``[τ, TAIL_FACTOR τ]``.
TAIL_FACTOR = 3.0


def forcing_tail_ratio(
    dmp: DMP | CartesianDMP, execution_time: float, tail_factor: float = TAIL_FACTOR, n: int = 400
) -> float:
    """Largest ratio, over the forcing-term dimensions, of ``max |f|`` past ``τ`` to before.

    Parameters
    ----------
    dmp : DMP or CartesianDMP
        A fitted movement_primitives object.
    execution_time : float
        ``τ``, s.
    tail_factor : float
        The tail is ``[τ, tail_factor τ]``.
    n : int
        Samples per interval.

    Returns
    -------
    float
        ``max_d (max_{t∈[τ, kτ]} |f_d(t)|) / (max_{t∈[0, τ]} |f_d(t)|)`` (dimensions whose
        forcing term is zero over the demo are left out; 0 if all are).
    """
    terms = (
        [dmp.forcing_term_pos, dmp.forcing_term_rot]
        if isinstance(dmp, CartesianDMP)
        else [dmp.forcing_term]
    )
    t_demo = np.linspace(0.0, execution_time, n)
    t_tail = np.linspace(execution_time, tail_factor * execution_time, n)
    worst = 0.0
    for ft in terms:
        inside = np.abs(ft(t_demo)).max(axis=1)
        tail = np.abs(ft(t_tail)).max(axis=1)
        ok = inside > 0.0
        if ok.any():
            worst = max(worst, float(np.max(tail[ok] / inside[ok])))
    return worst


def fit_dmp(
    demo: Trajectory,
    variant: str = DmpSettings.variant,
    n_weights: int = DmpSettings.n_weights,
    alpha_y: float | None = None,
    beta_y: float | None = None,
    regularization: float | str = "auto",
    force_lam: float | None = None,
    path: str | Path | None = None,
    settings: DmpSettings | None = None,
) -> DmpFit:
    """Fit a DMP to a pose demonstration.

    Parameters
    ----------
    demo : Trajectory
        Tool-tip poses in {B} (``t``, ``x y z`` in m, unit ``qw qx qy qz``), optionally a
        wrench whose ``fz`` is the normal contact force.
    variant : {"joint7", "cartesian"}
        See :mod:`posedyn_cli.learning.dmp_model`.
    n_weights : int
        Basis functions per dimension (≥ 2).
    alpha_y : float, optional
        Gain of the transformation system (default 25, movement_primitives' default).
    beta_y : float, optional
        Spring gain (default ``alpha_y / 4``: critically damped).
    regularization : float or "auto"
        Ridge coefficient of the weight regression (≥ 0), or ``"auto"``: the smallest of
        :data:`RIDGE_GRID` that keeps the forcing term past ``τ`` within its range over the
        demo (see the module docstring).
    force_lam : float, optional
        Smoothing parameter of the demo force's spline (``None``: by GCV), as for the DS.
    path : path-like, optional
        The demo's file, named in error messages.
    settings : DmpSettings, optional
        The variant, basis count and force smoothing as one object (the library's and
        the planner registry's form); when given, it replaces ``variant``, ``n_weights``
        and ``force_lam``.

    Returns
    -------
    DmpFit
        With ``stats`` (SI, see :class:`~posedyn_cli.learning.dmp_model.DmpFit`) measured
        by a kinematic rollout from the demo start at the demo's sample times.

    Raises
    ------
    ValueError
        For an unknown variant or bad settings (the stage turns it into a ConfigError).
    DataError
        For a demo under 10 samples or one that does not move.
    """
    if settings is not None:
        variant, n_weights, force_lam = settings.variant, settings.n_weights, settings.force_lam
    check_variant(variant)
    if int(n_weights) != n_weights or n_weights < 2:
        raise ValueError(f"DMP n_weights must be an integer ≥ 2, got {n_weights!r}")
    a = DEFAULT_ALPHA_Y if alpha_y is None else float(alpha_y)
    if not a > 0.0:
        raise ValueError(f"DMP alpha_y must be > 0, got {alpha_y!r}")
    b = a / 4.0 if beta_y is None else float(beta_y)
    if not b > 0.0:
        raise ValueError(f"DMP beta_y must be > 0, got {beta_y!r}")
    auto = isinstance(regularization, str)
    if auto and regularization != "auto":
        raise ValueError(
            f"DMP regularization must be 'auto' or a number ≥ 0, got {regularization!r}"
        )
    if not auto and not (0.0 <= float(regularization) < math.inf):
        raise ValueError(f"DMP regularization must be a finite number ≥ 0, got {regularization!r}")
    n = len(demo)
    if n < MIN_SAMPLES:
        raise DataError(f"demo has {n} samples, a DMP fit needs at least {MIN_SAMPLES}")
    t = demo.t - demo.t[0]
    positions = demo.positions
    quaternions = make_continuous(quat_normalize(demo.quaternions))
    travel = float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())
    turn = float(angular_distance(quaternions[0], quaternions).max())
    if travel < 1e-6 and turn < 1e-6:
        raise DataError("demo does not move (path length and rotation are zero)")
    execution_time = float(t[-1])
    dt = float(np.median(np.diff(t)))
    Y = np.hstack([positions, quaternions])

    started = time.perf_counter()
    grid = RIDGE_GRID if auto else (float(regularization),)
    for lam in grid:
        dmp = new_dmp(variant, execution_time, dt, int(n_weights), a, b)
        dmp.imitate(t, Y, regularization_coefficient=lam)
        ratio = forcing_tail_ratio(dmp, execution_time)
        if ratio <= 1.0:
            break
    weights = get_weights(dmp)
    fit_time = time.perf_counter() - started

    fit = DmpFit(
        variant=variant,
        n_weights=int(n_weights),
        alpha_y=a,
        beta_y=b,
        execution_time=execution_time,
        dt=dt,
        weights=weights,
        start_y=Y[0].copy(),
        goal_y=Y[-1].copy(),
        demo_t=t,
        demo_positions=positions.copy(),
        demo_quaternions=quaternions,
        force=demo_force_profile(demo, lam=force_lam, path=path),
    )
    pos, quat = fit.planner().rollout(positions[0], quaternions[0], t)
    e_pos = np.linalg.norm(pos - positions, axis=1)
    e_rot = angular_distance(quat, quaternions)
    fit.stats = {
        "fit_time": fit_time,
        "position_rms": float(np.sqrt(np.mean(e_pos**2))),
        "position_max": float(e_pos.max()),
        "end_error": float(e_pos[-1]),
        "orientation_rms": float(np.sqrt(np.mean(e_rot**2))),
        "orientation_max": float(e_rot.max()),
        "regularization": lam,
        "regularization_auto": bool(auto),
        "forcing_tail_ratio": ratio,
        "max_abs_weight": float(np.abs(weights).max()),
    }
    return fit
