"""The time-invariant pose dynamical system of paper §2.2 (eqs. 8–12), fitted to one demo.

Spaces (all relative to the demo's end pose ``(x_end, q_end)``):

- B: ``x_B = x − x_end``, ``q_B = q_end⁻¹ ⊗ q`` (eq. 8).
- A: the straight line ``x_A,i = t_i x_B,1``, ``t_i = (N−i)/(N−1)``, with orientation
  ``q_A,i = q_B,1^{t_i}`` (eq. 9).
- C: the same positions with identity orientation.

Maps (eq. 10): ``x_B = h1(x_A)`` (iterative diffeomorphic matching, pinned at the start
point and at the origin, :mod:`posedyn_cli.learning.diffeo`), ``q_B = g1(x_A) ⊗ q_A`` and
``q_A = g2(x_C)``.

``g2`` has a closed form on the latent line: ``g2(x) = q_B,1^{t(x)}`` with
``t(x) = clip(x·x_A,1 / ‖x_A,1‖², 0, 1)``; ``g1`` is a cubic spline of the rotation vector of
``q_B,i ⊗ q_A,i⁻¹`` over the sample index ``(N−1)(1−t)``, exact at every sample. With
``PoseDSSettings.orientation_maps = "iterative"`` both are fitted as the paper prints it,
by the iterative method, as functions of the 3-D latent position
(:mod:`posedyn_cli.learning.rotation_maps`); the spline is fitted and stored in both forms.

Latent DS (eqs. 11–12): ``ẋ = γ1(x) P x`` with ``P = R diag(−1, −a, −a) Rᵀ`` (first column of R
along ``x_A,1``) and ``γ1(x) = v0 / ‖x‖``, ``v0 = ‖x_A,1‖ / (n Δt)``, then ``γ1 = 1/Δt``
within ``‖x_A,1‖ / n`` of the origin; ``n = N − 1`` (one latent spacing per demo period) or
the paper's ``n = N`` (``PoseDSSettings.gamma1_divisor``). ``a = 1`` is ``P = −I``, the
paper's (eq. 12 states the latent speed for ``‖P x‖ = ‖x‖``). Orientation:
``ω = β log(q ⊗ g2(x)⁻¹) + ω_r``, ``β < 0``, discretised exactly. h1 is pinned at the start
point and the origin, or at the origin alone (``PoseDSSettings.start_pin = False``).

Resume gate (not in the paper): with ``x = s u + w`` (``w ⊥ u``), ``ṡ = −σ(‖w‖) γ1 s``,
``ẇ = −a γ1 w``, ``σ(d) = 1 / (1 + (d/d0)⁴)``, ``d0 = PoseDSSettings.resume_gate`` (0: the
paper's DS); ``V = s² + ‖w‖²`` decreases, so the DS stays globally asymptotically stable.

The derivation is in docs/maths.md; the measurements behind g1, γ1, ``a = 20`` and the gate
are in docs/decisions.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from posedyn_cli.geometry.quaternion import (
    angular_distance,
    make_continuous,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_power,
    rotvec_from_quat,
)
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.model_codecs import (
    DS_KIND,
    DS_MAP_PREFIX,
    DS_VERSION,
    ds_from_file,
    ds_to_file,
    write_model_file,
)
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.learning.diffeo import Diffeomorphism, fit_diffeomorphism
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.model_checks import check_demo_times, check_dt, check_unit_quaternions
from posedyn_cli.learning.pose_ds_step import (
    C_BETA,
    C_DEMO_DT,
    C_G_MODE,
    C_GATE,
    C_N_DIV,
    C_N_PIECES,
    C_P_RATIO,
    C_Q_END,
    C_ROT_B1,
    C_SCALE,
    C_SIZE,
    C_U,
    C_V0,
    C_X1_NORM,
    C_X_END,
    OUT_CAPPED,
    OUT_DONE,
    OUT_INDEX,
    OUT_POS,
    OUT_QA,
    OUT_QUAT,
    OUT_V,
    OUT_W,
    OUT_XA,
    PLANNER_OUT_SIZE,
    g1_rotvec,
    planner_step,
)
from posedyn_cli.learning.rotation_maps import RotationMaps, fit_rotation_maps
from posedyn_cli.learning.settings import (
    DEFAULT_MAX_ANGULAR_SPEED,
    DEFAULT_MAX_LINEAR_SPEED,
    DONE_ANGLE,
    DONE_TOLERANCE,
    FitSettings,
    PoseDSSettings,
    check_header,
    field_ranges,
)

__all__ = [
    "DEFAULT_MAX_ANGULAR_SPEED",
    "DEFAULT_MAX_LINEAR_SPEED",
    "DONE_ANGLE",
    "DONE_TOLERANCE",
    "MODEL_KIND",
    "MODEL_VERSION",
    "FitSettings",
    "PoseDSModel",
    "PoseDSPlanner",
    "PoseDSSettings",
    "fit_pose_ds",
]

MODEL_KIND = DS_KIND
MODEL_VERSION = DS_VERSION


@dataclass
class PoseDSModel:
    """A fitted pose DS and what ``plan``/``reproduce`` need of the demo.

    Attributes
    ----------
    h1 : Diffeomorphism
        ``x_B = h1(x_A)`` (physical units).
    x_end, q_end : ndarray
        Demo end pose in {B} (m, unit quaternion).
    x_a1 : ndarray, shape (3,)
        Latent start point ``x_A,1 = x_B,1``, m.
    rot_b1 : ndarray, shape (3,)
        Rotation vector of ``q_B,1`` (rad); ``g2(x) = exp(t(x) · rot_b1)``.
    g1_coef : ndarray, shape (4, N−1, 3)
        g1 spline pieces (rotation vector, rad) over the sample index.
    demo_t, demo_positions, demo_quaternions : ndarray
        The demo samples ({B}, s, m).
    dt : float
        Mean demo sample period, s.
    force : ForceProfile or None
        Smoothed normal force ``F_e,z`` per demo sample (N, pressing positive).
    settings : PoseDSSettings
    stats : dict
        Fit time (s), matching errors (m, deg), map count.
    g1_maps, g2_maps : RotationMaps or None
        The iteratively fitted g1 and g2 (``settings.orientation_maps = "iterative"``);
        None for the spline form.
    """

    h1: Diffeomorphism
    x_end: np.ndarray
    q_end: np.ndarray
    x_a1: np.ndarray
    rot_b1: np.ndarray
    g1_coef: np.ndarray
    demo_t: np.ndarray
    demo_positions: np.ndarray
    demo_quaternions: np.ndarray
    dt: float
    force: ForceProfile | None
    settings: PoseDSSettings
    stats: dict[str, Any] = field(default_factory=dict)
    g1_maps: RotationMaps | None = None
    g2_maps: RotationMaps | None = None

    @property
    def n_samples(self) -> int:
        """N, the number of demo samples."""
        return int(self.demo_t.shape[0])

    @property
    def duration(self) -> float:
        """Demo duration, s."""
        return float(self.demo_t[-1] - self.demo_t[0])

    def g1(self, t: np.ndarray) -> np.ndarray:
        """g1 at latent line parameters ``t`` (shape (n,)) as unit quaternions (n, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        r = np.empty((t.shape[0], 3))
        for i, ti in enumerate(t):
            g1_rotvec(float(ti), self.g1_coef, r[i])
        return quat_from_rotvec(r)

    def line_parameter(self, x_a: np.ndarray) -> np.ndarray:
        """Projected latent line parameter ``t(x_A)`` in [0, 1] (1 = start, 0 = end)."""
        x_a = np.asarray(x_a, dtype=np.float64)
        return np.clip(x_a @ self.x_a1 / float(self.x_a1 @ self.x_a1), 0.0, 1.0)

    def fields(self) -> dict[str, Any]:
        """The model as plain fields (see :func:`posedyn_cli.io.model_codecs.ds_to_file`)."""
        return {
            **self.h1.to_arrays(DS_MAP_PREFIX),
            "x_end": self.x_end,
            "q_end": self.q_end,
            "x_a1": self.x_a1,
            "rot_b1": self.rot_b1,
            "g1_coef": self.g1_coef,
            "demo_t": self.demo_t,
            "demo_positions": self.demo_positions,
            "demo_quaternions": self.demo_quaternions,
            "dt": self.dt,
            "n_samples": self.n_samples,
            "duration": self.duration,
            "settings": asdict(self.settings),
            "stats": self.stats,
            "force_values": None if self.force is None else self.force.values,
            "force_raw": None if self.force is None else self.force.raw,
            "force_lam": None if self.force is None else self.force.lam,
            "g1_maps": None if self.g1_maps is None else self.g1_maps.maps,
            "g2_maps": None if self.g2_maps is None else self.g2_maps.maps,
        }

    def save(self, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
        """Write the model file (kind ``model-ds``, version 1)."""
        return write_model_file(path, ds_to_file(self.fields(), meta or {}))

    @classmethod
    def from_model_file(cls, model: ModelFile) -> PoseDSModel:
        """Rebuild from a loaded ``model-ds``/1 file.

        Raises
        ------
        DataError
            If the file's structure is not a ``model-ds``/1 one (see
            :func:`posedyn_cli.io.model_codecs.ds_from_file`).
        ValueError
            If its content is inconsistent (array shapes, sample times, quaternions) or a
            setting is outside its declared range (the message names the header key).
        """
        f = ds_from_file(model)
        settings = settings_from_header(f["settings"])
        force = None
        if f["force_values"] is not None:
            force = ForceProfile(values=f["force_values"], raw=f["force_raw"], lam=f["force_lam"])
        g1_coef = f["g1_coef"]
        n = int(f["demo_t"].shape[0])
        if g1_coef.shape != (4, n - 1, 3):
            raise ValueError(f"g1_coef has shape {g1_coef.shape}, expected (4, {n - 1}, 3)")
        dt = check_dt(f["dt"], "header dt")
        check_demo_times(f["demo_t"])
        check_unit_quaternions(f["q_end"], "q_end")
        check_unit_quaternions(f["demo_quaternions"], "demo_quaternions")
        h1 = Diffeomorphism.from_arrays(f, DS_MAP_PREFIX)
        iterative = settings.orientation_maps == "iterative"
        g_maps: list[RotationMaps | None] = []
        for name in ("g1_maps", "g2_maps"):
            if (f[name] is not None) != iterative:
                raise ValueError(
                    f"array {name} is {'missing' if iterative else 'present'}, but header "
                    f"settings.orientation_maps is {settings.orientation_maps!r}"
                )
            g_maps.append(None if f[name] is None else RotationMaps(f[name], h1.scale))
        return cls(
            h1=h1,
            x_end=f["x_end"],
            q_end=f["q_end"],
            x_a1=f["x_a1"],
            rot_b1=f["rot_b1"],
            g1_coef=g1_coef,
            demo_t=f["demo_t"],
            demo_positions=f["demo_positions"],
            demo_quaternions=f["demo_quaternions"],
            dt=dt,
            force=force,
            settings=settings,
            stats=f["stats"],
            g1_maps=g_maps[0],
            g2_maps=g_maps[1],
        )

    def planner(self, **options: Any) -> PoseDSPlanner:
        """A :class:`PoseDSPlanner` on this model (options as its constructor)."""
        return PoseDSPlanner(self, **options)


def settings_from_header(table: Any) -> PoseDSSettings:
    """The :class:`PoseDSSettings` of a ``model-ds`` header's ``settings`` table.

    Every number is checked against the range its field declares, by its header key
    (Python's json reads ``Infinity`` and ``NaN``; both are refused); keys missing from an
    older file take the defaults.

    Raises
    ------
    ValueError
        ``"header settings.<key> is <value>, expected …"``, or an unknown key.
    """
    s = check_header(table, field_ranges(PoseDSSettings), "settings")
    matching = s.pop("matching", {})
    if not isinstance(matching, dict):
        raise ValueError(f"header settings.matching is {matching!r}, expected a table")
    m = check_header(matching, field_ranges(FitSettings), "settings.matching")
    for cls, keys, where in (
        (FitSettings, m, "settings.matching"),
        (PoseDSSettings, s, "settings"),
    ):
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(keys) - known)
        if unknown:
            raise ValueError(f"header {where} has an unknown key {unknown[0]!r}")
    return PoseDSSettings(matching=FitSettings(**m), **s)


def _rotvec_continuous(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of hemisphere-continuous quaternions without the w ≥ 0 fold."""
    n = np.linalg.norm(q[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(n, q[:, 0])
    fac = np.where(n > 1e-12, ang / np.maximum(n, 1e-12), 2.0)
    return q[:, 1:] * fac[:, None]


def fit_pose_ds(
    t: np.ndarray,
    positions: np.ndarray,
    quaternions: np.ndarray,
    normal_force: np.ndarray | None = None,
    settings: PoseDSSettings | None = None,
) -> PoseDSModel:
    """Fit the pose DS to one demonstration.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Strictly increasing sample times, s.
    positions : ndarray, shape (N, 3)
        Tool-tip positions in {B}, m.
    quaternions : ndarray, shape (N, 4)
        Tool orientations in {B}, unit ``(w, x, y, z)``.
    normal_force : ndarray, shape (N,), optional
        Contact normal force ``F_e,z`` (N, positive pressing); smoothed and stored.
    settings : PoseDSSettings, optional

    Returns
    -------
    PoseDSModel
        ``stats`` holds ``fit_time`` (s, total), ``h1_fit_time``, ``position_rms``/
        ``position_max`` (m) and ``orientation_rms``/``orientation_max`` (rad) of the
        matching at the samples: SI throughout.

    Raises
    ------
    ValueError
        If the demo starts where it ends (the latent line would be a point).
    """
    settings = settings or PoseDSSettings()
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(positions, dtype=np.float64)
    q = make_continuous(np.asarray(quaternions, dtype=np.float64))
    n = t.shape[0]
    t0 = time.perf_counter()
    x_end = x[-1].copy()
    q_end = q[-1].copy()
    xb = x - x_end
    qb = make_continuous(quat_mul(quat_conj(q_end), q))
    if np.linalg.norm(xb[0]) <= 0.0:
        raise ValueError("the demo starts where it ends")
    ti = (n - 1 - np.arange(n)) / (n - 1)
    xa = ti[:, None] * xb[0]
    pin = (0, -1) if settings.start_pin else (-1,)
    h1 = fit_diffeomorphism(xa, xb, settings.matching, pin=pin)
    qa = quat_power(qb[0], ti)
    g1q = make_continuous(quat_mul(qb, quat_conj(qa)))
    g1_maps = g2_maps = None
    if settings.orientation_maps == "iterative":
        g2_maps = fit_rotation_maps(xa, qa, h1.scale, settings.matching)
        g1_maps = fit_rotation_maps(xa, g1q, h1.scale, settings.matching)
    rv = _rotvec_continuous(g1q)
    spline = CubicSpline(np.arange(n, dtype=np.float64), rv, axis=0, bc_type="not-a-knot")
    g1_coef = np.ascontiguousarray(spline.c, dtype=np.float64)
    force = None
    if normal_force is not None:
        force = ForceProfile.fit(t, normal_force, lam=settings.force_lam)
    fit_time = time.perf_counter() - t0
    model = PoseDSModel(
        h1=h1,
        x_end=x_end,
        q_end=q_end,
        x_a1=xb[0].copy(),
        rot_b1=rotvec_from_quat(qb[0]),
        g1_coef=g1_coef,
        demo_t=t.copy(),
        demo_positions=x.copy(),
        demo_quaternions=q.copy(),
        dt=float((t[-1] - t[0]) / (n - 1)),
        force=force,
        settings=settings,
        g1_maps=g1_maps,
        g2_maps=g2_maps,
    )
    # h1's errors over every sample were measured by fit_diffeomorphism (pins: start, end)
    h1s = h1.stats
    if g1_maps is not None and g2_maps is not None:
        q_fit = quat_mul(g1_maps.at(xa), g2_maps.at(xa))
    else:
        q_fit = quat_mul(model.g1(ti), quat_power(qb[0], ti))
    ang = angular_distance(q_fit, qb)
    if settings.start_pin:
        start_error, end_error = h1s["pin_errors"][0], h1s["pin_errors"][1]
    else:
        start_error = float(np.linalg.norm(h1.forward(xa[0]) - xb[0]))
        end_error = h1s["pin_errors"][0]
    model.stats = {
        "fit_time": fit_time,
        "h1_fit_time": h1.stats["fit_time"],
        "n_maps": h1.n_maps,
        "matched_samples": h1s["matched_samples"],
        "position_rms": h1s["rms_error"],
        "position_max": h1s["max_error"],
        "start_error": start_error,
        "end_error": end_error,
        "orientation_rms": float(np.sqrt(np.mean(ang**2))),
        "orientation_max": float(ang.max()),
        "demo_peak_speed": float(np.max(np.linalg.norm(np.diff(x, axis=0), axis=1) / np.diff(t))),
        "demo_peak_angular_speed": float(np.max(angular_distance(q[1:], q[:-1]) / np.diff(t))),
    }
    if g1_maps is not None and g2_maps is not None:
        model.stats.update(
            g1_maps=g1_maps.n_maps,
            g2_maps=g2_maps.n_maps,
            g1_rms=g1_maps.stats["rms_error"],
            g2_rms=g2_maps.stats["rms_error"],
            orientation_maps_fit_time=g1_maps.stats["fit_time"] + g2_maps.stats["fit_time"],
        )
    return model


class PoseDSPlanner:
    """Closed-loop online planner on a :class:`PoseDSModel` (the Planner protocol).

    Parameters
    ----------
    model : PoseDSModel
    max_linear_speed : float
        Cap on the commanded tool-tip speed, m/s.
    max_angular_speed : float
        Cap on the commanded angular speed, rad/s.
    done_tolerance : float
        ``done`` once the measured position is this close to the end point, m ...
    done_angle : float
        ... and the measured orientation this close to the end orientation, rad.
    resume_gate : float or None
        Resume gate d0, m (0 disables it); None: the model's ``settings.resume_gate``.
    max_rate : float
        Bound on the DS's feedback rate, 1/s (0: none, the paper's DS). Evaluated on the
        measured pose, the DS is the outer position loop of the arm; its rate of
        convergence onto the demo path is ``a γ1 = a v0 / ‖x‖`` off the line (and
        ``1/Δt`` within a sample of the end), which grows without bound towards the
        attractor. On an arm that answers a command tens of ms late that loop loses its
        phase margin near the end and oscillates around the path. With ``max_rate`` no
        latent component shrinks faster than ``exp(−max_rate · dt)`` per step, i.e. the
        loop gain stays below ``max_rate`` (choose it from the loop delay; see
        docs/realistic-cell.md). The DS stays time-invariant and convergent (every
        component still shrinks monotonically), only more slowly where it was faster.
    """

    name = "ds"

    def __init__(
        self,
        model: PoseDSModel,
        max_linear_speed: float = DEFAULT_MAX_LINEAR_SPEED,
        max_angular_speed: float = DEFAULT_MAX_ANGULAR_SPEED,
        done_tolerance: float = DONE_TOLERANCE,
        done_angle: float = DONE_ANGLE,
        resume_gate: float | None = None,
        max_rate: float = 0.0,
    ) -> None:
        if not (math.isfinite(max_rate) and max_rate >= 0.0):
            raise ValueError(f"max_rate must be finite and >= 0, got {max_rate}")
        self.max_rate = float(max_rate)
        if not (
            max_linear_speed > 0.0
            and max_angular_speed > 0.0
            and done_tolerance > 0.0
            and done_angle > 0.0
        ):
            raise ValueError("speed caps and done tolerances must be positive")
        gate = model.settings.resume_gate if resume_gate is None else float(resume_gate)
        if not (math.isfinite(gate) and gate >= 0.0):
            raise ValueError(f"resume_gate must be finite and >= 0, got {resume_gate}")
        self.resume_gate = gate
        self.done_angle = float(done_angle)
        self.model = model
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        self.done_tolerance = float(done_tolerance)
        h = model.h1
        self._centers = np.ascontiguousarray(h.centers)
        self._vectors = np.ascontiguousarray(h.vectors)
        self._rhos = np.ascontiguousarray(h.rhos)
        self._lam = np.zeros(h.n_maps)
        self._scale = float(h.scale)
        self._x_end = np.ascontiguousarray(model.x_end)
        self._q_end = np.ascontiguousarray(model.q_end)
        x1 = model.x_a1 / self._scale
        self._x1_norm = float(np.linalg.norm(x1))
        self._u = np.ascontiguousarray(x1 / self._x1_norm)
        n = model.n_samples
        # eq. 12's count: N − 1 latent spacings (the project's) or the paper's N
        n_div = n - 1 if model.settings.gamma1_divisor == "N-1" else n
        self._v0 = self._x1_norm / (n_div * model.dt)
        self._rot_b1 = np.ascontiguousarray(model.rot_b1)
        self._g1 = model.g1_coef
        self._gate = gate / self._scale
        self._out = np.zeros(PLANNER_OUT_SIZE)
        # the model's constants of the step, packed once (the model does not change)
        consts = np.empty(C_SIZE)
        consts[C_X_END] = self._x_end
        consts[C_Q_END] = self._q_end
        consts[C_U] = self._u
        consts[C_ROT_B1] = self._rot_b1
        consts[C_SCALE] = self._scale
        consts[C_X1_NORM] = self._x1_norm
        consts[C_P_RATIO] = float(model.settings.p_ratio)
        consts[C_V0] = self._v0
        consts[C_DEMO_DT] = float(model.dt)
        consts[C_BETA] = float(model.settings.beta)
        consts[C_GATE] = self._gate
        consts[C_N_DIV] = float(n_div)
        consts[C_N_PIECES] = float(n - 1)
        consts[C_G_MODE] = 0.0 if model.g1_maps is None else 1.0
        self._consts = consts
        empty = np.zeros((0, 7))
        self._g1_maps = empty if model.g1_maps is None else np.ascontiguousarray(model.g1_maps.maps)
        self._g2_maps = empty if model.g2_maps is None else np.ascontiguousarray(model.g2_maps.maps)
        self.last_capped = 0

    @property
    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo start pose (position m, quaternion) in {B}."""
        return self.model.demo_positions[0].copy(), self.model.demo_quaternions[0].copy()

    @property
    def end_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo end pose (the attractor) in {B}."""
        return self.model.x_end.copy(), self.model.q_end.copy()

    @property
    def duration(self) -> float:
        """Demo duration, s."""
        return self.model.duration

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Forget the inverse-map warm starts (the DS itself has no state)."""
        self._lam[:] = 0.0

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """One step from the measured pose.

        Parameters
        ----------
        position : ndarray, shape (3,)
            Measured tool-tip position in {B}, m.
        quaternion : ndarray, shape (4,)
            Measured orientation in {B}, unit ``(w, x, y, z)``.
        dt : float
            Planning period, s (need not equal the demo's Δt).

        Returns
        -------
        PlannerStep
            Desired linear (m/s) and angular (rad/s, world frame) velocity in {B}, capped;
            the pose one period ahead; ``demo_index`` from the latent line parameter of the
            measured pose; ``done`` within ``done_tolerance`` and ``done_angle`` of the end
            pose.
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        out = planner_step(
            np.ascontiguousarray(position, dtype=np.float64),
            np.ascontiguousarray(quaternion, dtype=np.float64),
            float(dt),
            math.exp(-self.max_rate * float(dt)) if self.max_rate else 0.0,
            self._centers,
            self._vectors,
            self._rhos,
            self._lam,
            self._g1,
            self._consts,
            self.max_linear_speed,
            self.max_angular_speed,
            self.done_tolerance,
            self.done_angle,
            self._g1_maps,
            self._g2_maps,
        )
        # a new array each step: the step's fields are views of it, not copies
        self._out = out
        self.last_capped = int(out[OUT_CAPPED])
        return PlannerStep(
            out[OUT_V],
            out[OUT_W],
            out[OUT_POS],
            out[OUT_QUAT],
            float(out[OUT_INDEX]),
            bool(out[OUT_DONE]),
        )

    @property
    def latent(self) -> dict[str, float]:
        """Latent state of the last measured pose: ``x_A`` (m) and ``q_A`` (columns for plans)."""
        o = self._out
        xa = o[OUT_XA]
        qa = o[OUT_QA]
        return {
            "latent_x": float(xa[0]),
            "latent_y": float(xa[1]),
            "latent_z": float(xa[2]),
            "latent_qw": float(qa[0]),
            "latent_qx": float(qa[1]),
            "latent_qy": float(qa[2]),
            "latent_qz": float(qa[3]),
        }

    @property
    def has_force(self) -> bool:
        """Whether a smoothed demo force is available for :meth:`desired_force`."""
        return self.model.force is not None

    def desired_force(self, demo_index: float) -> float:
        """Smoothed demo normal force (N) at the sample nearest ``demo_index`` (0 if none)."""
        if self.model.force is None:
            return 0.0
        return self.model.force.at_index(demo_index)
