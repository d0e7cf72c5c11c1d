"""A sequence of pose DSs, one per stroke of a demonstration, and its planner.

A demo that reverses, crosses or comes back over itself (:mod:`posedyn_cli.learning.strokes`)
is cut into strokes that share their boundary samples; each stroke gets its own pose DS
(:func:`posedyn_cli.learning.pose_ds.fit_pose_ds` on its samples), whose attractor is its
own last sample, i.e. the next stroke's first. :class:`StrokePlanner` runs them in order:
the current stroke's DS is stepped from the measured pose, and the planner moves to the
next stroke once the tool is within ``switch_distance`` (1 mm) of the stroke's end in the
end pose's tangent plane (the distance along its tool axis z_E is where the contact force
and the tool's compliance put the tip, as in the supervisor's done rule) and within
``done_angle``, or once that DS reports done and has come to rest (it cannot bring the tool
nearer). A 3 mm switch (the DS's own done tolerance) left about 6 mm of every reversal
untravelled. A perturbed tool stays on its stroke (the DS resumes from any state) unless
it is pushed to within the switch distance of the stroke's end.

The model file is ``model-strokes``/1 (layout in :mod:`posedyn_cli.io.model_codecs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import make_continuous, rotation_matrix
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.model_codecs import (
    STROKES_KIND,
    STROKES_VERSION,
    write_model_file,
)
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.learning.diffeo import Diffeomorphism
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.model_checks import check_demo_times, check_dt, check_unit_quaternions
from posedyn_cli.learning.pose_ds import (
    PoseDSModel,
    PoseDSPlanner,
    fit_pose_ds,
    settings_from_header,
)
from posedyn_cli.learning.settings import FORCE_LAM_RANGE, PoseDSSettings
from posedyn_cli.learning.strokes import (
    DEFAULT_FOOTPRINT,
    DEFAULT_MIN_STROKE,
    MAX_STROKES,
    STROKE_COUNT_RANGE,
    split_strokes,
    strokes_at_times,
)

__all__ = ["MODEL_KIND", "StrokeModel", "StrokePlanner", "fit_strokes"]

MODEL_KIND = STROKES_KIND

#: Distance (m) to a stroke's end, in its tangent plane, that moves the planner on.
SWITCH_DISTANCE = 0.001

#: A DS that is done and commands less than this (m/s) cannot bring the tool nearer.
REST_SPEED = 0.002


@dataclass
class StrokeModel:
    """One pose DS per stroke of a demo.

    Attributes
    ----------
    strokes : list of PoseDSModel
        Stroke ``i``'s DS, fitted to demo samples ``bounds[i] … bounds[i+1]``.
    bounds : ndarray of int, shape (S + 1,)
        Boundary sample indices, 0 … N − 1.
    demo_t, demo_positions, demo_quaternions : ndarray
        The whole demo (s; m and hemisphere-continuous unit quaternions in {B}).
    force : ForceProfile or None
        Smoothed normal force over the whole demo (N).
    settings : PoseDSSettings
        The settings every stroke was fitted with.
    stats : dict
        Per-stroke statistics and the split's settings.
    """

    strokes: list[PoseDSModel]
    bounds: np.ndarray
    demo_t: np.ndarray
    demo_positions: np.ndarray
    demo_quaternions: np.ndarray
    force: ForceProfile | None
    settings: PoseDSSettings
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def n_strokes(self) -> int:
        """S, the number of strokes."""
        return len(self.strokes)

    @property
    def n_samples(self) -> int:
        """N, the demo samples."""
        return int(self.demo_t.shape[0])

    @property
    def duration(self) -> float:
        """Demo duration, s."""
        return float(self.demo_t[-1] - self.demo_t[0])

    @property
    def dt(self) -> float:
        """Mean demo sample period, s."""
        return self.duration / (self.n_samples - 1)

    @property
    def spans(self) -> list[tuple[float, float]]:
        """Each stroke's start and end time, s from the demo's first sample."""
        t = self.demo_t - self.demo_t[0]
        return [
            (float(t[a]), float(t[b]))
            for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)
        ]

    def planner(self, **options: Any) -> StrokePlanner:
        """A :class:`StrokePlanner` on this model (options as :class:`PoseDSPlanner`'s)."""
        return StrokePlanner(self, **options)

    def save(self, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
        """Write the model file (kind ``model-strokes``, version 1)."""
        return write_model_file(path, strokes_to_file(self, meta or {}))

    @classmethod
    def from_model_file(cls, model: ModelFile) -> StrokeModel:
        """Rebuild from a loaded ``model-strokes``/1 file (see :func:`strokes_from_file`)."""
        return strokes_from_file(model)


def fit_strokes(
    t: np.ndarray,
    positions: np.ndarray,
    quaternions: np.ndarray,
    normal_force: np.ndarray | None = None,
    settings: PoseDSSettings | None = None,
    strokes: str | Sequence[float] = "auto",
    min_length: float = DEFAULT_MIN_STROKE,
    footprint: float = DEFAULT_FOOTPRINT,
) -> StrokeModel:
    """Split a demo into strokes and fit one pose DS per stroke.

    Parameters
    ----------
    t, positions, quaternions : ndarray
        The demo: times (s, increasing), tool-tip positions (m) and orientations (unit
        ``(w, x, y, z)``) in {B}.
    normal_force : ndarray, shape (N,), optional
        Contact normal force, N (positive pressing); smoothed over the whole demo.
    settings : PoseDSSettings, optional
        Every stroke's DS settings.
    strokes : "auto" or sequence of float
        ``"auto"``: :func:`~posedyn_cli.learning.strokes.split_strokes`; else the boundary
        times, s from the demo's first sample.
    min_length, footprint : float
        The split's shortest stroke and tool footprint radius, m (``"auto"`` only).

    Returns
    -------
    StrokeModel

    Raises
    ------
    ValueError
        A boundary time outside the demo, too many strokes, or a stroke that ends where it
        starts (a pose DS needs its end away from its start).
    """
    settings = settings or PoseDSSettings()
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(positions, dtype=np.float64)
    q = make_continuous(np.asarray(quaternions, dtype=np.float64))
    if isinstance(strokes, str):
        if strokes != "auto":
            raise ValueError(f"strokes is {strokes!r}, expected 'auto' or boundary times")
        bounds = split_strokes(t, p, q, min_length, footprint)
    else:
        bounds = strokes_at_times(t, list(strokes))
    if len(bounds) - 1 > MAX_STROKES:
        raise ValueError(f"{len(bounds) - 1} strokes, at most {MAX_STROKES} in one model")
    models = []
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        try:
            models.append(fit_pose_ds(t[a : b + 1], p[a : b + 1], q[a : b + 1], None, settings))
        except ValueError as exc:
            raise ValueError(f"stroke {i} ({t[a] - t[0]:.2f}-{t[b] - t[0]:.2f} s): {exc}") from None
    force = None
    if normal_force is not None:
        force = ForceProfile.fit(t, normal_force, lam=settings.force_lam)
    return StrokeModel(
        strokes=models,
        bounds=np.asarray(bounds, dtype=int),
        demo_t=t.copy(),
        demo_positions=p.copy(),
        demo_quaternions=q,
        force=force,
        settings=settings,
        stats={
            "split": "auto" if isinstance(strokes, str) else "times",
            "min_length": float(min_length),
            "footprint": float(footprint),
            "fit_time": float(sum(m.stats["fit_time"] for m in models)),
        },
    )


class StrokePlanner:
    """Runs a :class:`StrokeModel`'s DSs in order (the Planner protocol).

    Parameters
    ----------
    model : StrokeModel
    switch_distance : float
        Distance (m) to a stroke's end, in its end pose's tangent plane, at which the
        planner moves to the next stroke (see the module docstring).
    **options
        Every stroke's :class:`PoseDSPlanner` options (``max_linear_speed`` m/s,
        ``max_angular_speed`` rad/s, ``done_tolerance`` m, ``done_angle`` rad,
        ``resume_gate`` m, ``max_rate`` 1/s).

    Attributes
    ----------
    stroke : int
        The stroke being run, 0 … S − 1.
    """

    name = "ds"

    def __init__(
        self, model: StrokeModel, switch_distance: float = SWITCH_DISTANCE, **options: Any
    ) -> None:
        if not (math.isfinite(switch_distance) and switch_distance > 0):
            raise ValueError(f"switch_distance must be a number of m > 0, got {switch_distance!r}")
        self.model = model
        self.switch_distance = float(switch_distance)
        self._planners = [PoseDSPlanner(m, **options) for m in model.strokes]
        self.stroke = 0
        # each stroke's end position and tool axis z_E there
        self._ends = []
        for p in self._planners:
            pos, quat = p.end_pose
            self._ends.append((np.asarray(pos, float), rotation_matrix(quat)[:, 2], quat))

    @property
    def n_strokes(self) -> int:
        """S, the number of strokes."""
        return len(self._planners)

    @property
    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo start pose (position m, quaternion) in {B}."""
        return self._planners[0].start_pose

    @property
    def end_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The last stroke's end pose (the final attractor) in {B}."""
        return self._planners[-1].end_pose

    @property
    def duration(self) -> float:
        """Demo duration, s."""
        return self.model.duration

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Start again at the first stroke."""
        self.stroke = 0
        for p in self._planners:
            p.reset(position, quaternion)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """One step of the current stroke's DS from the measured pose.

        When that DS reports done and a stroke follows, the planner moves to it and steps
        it from the same pose (its start is the finished stroke's end). ``demo_index``
        counts over the whole demo (the stroke's first sample plus the DS's index);
        ``done`` only at the last stroke's end.
        """
        out = self._planners[self.stroke].step(position, quaternion, dt)
        while self.stroke < self.n_strokes - 1 and self._stroke_ended(position, quaternion, out):
            self.stroke += 1
            out = self._planners[self.stroke].step(position, quaternion, dt)
        return PlannerStep(
            out.linear_velocity,
            out.angular_velocity,
            out.position,
            out.quaternion,
            float(self.model.bounds[self.stroke]) + out.demo_index,
            out.done and self.stroke == self.n_strokes - 1,
            stroke=self.stroke,
        )

    def _stroke_ended(self, position: np.ndarray, quaternion: np.ndarray, out: PlannerStep) -> bool:
        """Whether the current stroke is over (the switch rule of the module docstring)."""
        end, axis, end_q = self._ends[self.stroke]
        gap = np.asarray(position, float) - end
        tangent = gap - float(gap @ axis) * axis
        if math.sqrt(float(tangent @ tangent)) < self.switch_distance:
            c = min(1.0, abs(float(np.dot(quaternion, end_q))))
            if 2.0 * math.acos(c) < self._planners[self.stroke].done_angle:
                return True
        v = out.linear_velocity
        return bool(out.done and math.sqrt(float(v @ v)) < REST_SPEED)

    @property
    def latent(self) -> dict[str, float]:
        """The current stroke's DS latent state, and the stroke index (plan columns)."""
        return {**self._planners[self.stroke].latent, "stroke": float(self.stroke)}

    @property
    def has_force(self) -> bool:
        """Whether the model holds the demo's smoothed force."""
        return self.model.force is not None

    def desired_force(self, demo_index: float) -> float:
        """Smoothed demo normal force (N) at the sample nearest ``demo_index`` (0 if none)."""
        if self.model.force is None:
            return 0.0
        return self.model.force.at_index(demo_index)


# ---------------------------------------------------------------- the model file


def strokes_to_file(model: StrokeModel, meta: dict[str, Any]) -> ModelFile:
    """The ``model-strokes``/1 content of a fitted :class:`StrokeModel`."""
    arrays: dict[str, np.ndarray] = {
        "demo_t": model.demo_t,
        "demo_positions": model.demo_positions,
        "demo_quaternions": model.demo_quaternions,
    }
    if model.force is not None:
        arrays["force_smoothed"] = model.force.values
        arrays["force_raw"] = model.force.raw
    table = []
    for i, (m, (t0, t1)) in enumerate(zip(model.strokes, model.spans, strict=True)):
        h = m.h1
        arrays[f"s{i}_h1"] = np.column_stack([h.centers, h.vectors, h.rhos])
        arrays[f"s{i}_g1_coef"] = m.g1_coef
        arrays[f"s{i}_frame"] = np.array([*m.rot_b1, h.scale])
        table.append(
            {
                "start": int(model.bounds[i]),
                "end": int(model.bounds[i + 1]),
                "t0": t0,
                "t1": t1,
                "stats": m.stats,
            }
        )
    header = {
        **meta,
        "method": "ds",
        "dt": model.dt,
        "n_samples": model.n_samples,
        "duration": model.duration,
        "n_strokes": model.n_strokes,
        "strokes": table,
        "settings": asdict(model.settings),
        "stats": model.stats,
        "force_lam": None if model.force is None else model.force.lam,
    }
    return ModelFile(kind=STROKES_KIND, version=STROKES_VERSION, arrays=arrays, meta=header)


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"header {what} is {value!r}, expected an integer")
    return value


def strokes_from_file(model: ModelFile) -> StrokeModel:
    """Rebuild a :class:`StrokeModel` from a loaded ``model-strokes``/1 file.

    Raises
    ------
    DataError
        Another kind or version; a stroke count outside
        :data:`~posedyn_cli.learning.strokes.STROKE_COUNT_RANGE`; stroke arrays missing,
        left over or of the wrong length for their span; spans that do not tile the demo;
        bad settings, sample times, period or quaternions (one line naming the key).
    """
    if model.kind != STROKES_KIND or model.version != STROKES_VERSION:
        raise DataError(
            f"model is {model.kind!r} version {model.version}, expected "
            f"{STROKES_KIND!r} version {STROKES_VERSION}"
        )
    try:
        return _rebuild(model)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{STROKES_KIND} file: {exc}") from None


def _rebuild(model: ModelFile) -> StrokeModel:
    a, meta = model.arrays, model.meta
    n_strokes = STROKE_COUNT_RANGE.check(meta.get("n_strokes"), "header n_strokes")
    n_strokes = int(n_strokes)
    table = meta.get("strokes")
    if not isinstance(table, list) or len(table) != n_strokes:
        raise ValueError(f"header strokes does not list {n_strokes} strokes")
    present = {k.split("_", 1)[0] for k in a if k.startswith("s") and k[1:2].isdigit()}
    extra = sorted(present - {f"s{i}" for i in range(n_strokes)})
    if extra:
        raise ValueError(f"arrays {extra[0]}_* belong to no stroke of the {n_strokes} listed")
    settings = settings_from_header(meta.get("settings", {}))
    check_dt(meta.get("dt"), "header dt")
    t = np.asarray(a["demo_t"], dtype=np.float64)
    p = np.asarray(a["demo_positions"], dtype=np.float64)
    q = np.asarray(a["demo_quaternions"], dtype=np.float64)
    check_demo_times(t)
    check_unit_quaternions(q, "demo_quaternions")
    n = len(t)
    force = None
    if "force_smoothed" in a:
        lam = meta.get("force_lam")
        lam_value = math.nan if lam is None else FORCE_LAM_RANGE.check(lam, "header force_lam")
        values = np.asarray(a["force_smoothed"], dtype=np.float64)
        force = ForceProfile(values, np.asarray(a.get("force_raw", values)), lam_value)
    bounds = [0]
    strokes = []
    for i, row in enumerate(table):
        if not isinstance(row, dict):
            raise ValueError(f"header strokes[{i}] is not a table")
        start = _int(row.get("start"), f"strokes[{i}].start")
        end = _int(row.get("end"), f"strokes[{i}].end")
        if start != bounds[-1] or not start < end <= n - 1:
            raise ValueError(
                f"header strokes[{i}] spans samples {start}-{end}, expected a span from "
                f"{bounds[-1]} to at most {n - 1}"
            )
        bounds.append(end)
        missing = [k for k in (f"s{i}_h1", f"s{i}_g1_coef", f"s{i}_frame") if k not in a]
        if missing:
            raise ValueError(f"stroke {i} lacks array(s) {', '.join(missing)}")
        h1 = np.asarray(a[f"s{i}_h1"], dtype=np.float64)
        g1 = np.ascontiguousarray(a[f"s{i}_g1_coef"], dtype=np.float64)
        frame = np.asarray(a[f"s{i}_frame"], dtype=np.float64)
        if g1.shape[1] != end - start:
            raise ValueError(
                f"array s{i}_g1_coef has {g1.shape[1]} pieces, expected {end - start} "
                f"for stroke {i}'s samples {start}-{end}"
            )
        if not frame[3] > 0.0:
            raise ValueError(f"array s{i}_frame holds a map scale {frame[3]!r}, expected > 0")
        h = Diffeomorphism(
            np.ascontiguousarray(h1[:, :3]),
            np.ascontiguousarray(h1[:, 3:6]),
            np.ascontiguousarray(h1[:, 6]),
            float(frame[3]),
        )
        sl = slice(start, end + 1)
        x, qs = p[sl], q[sl]
        sub_force = None
        if force is not None:
            sub_force = ForceProfile(force.values[sl], force.raw[sl], force.lam)
        stats = row.get("stats", {})
        strokes.append(
            PoseDSModel(
                h1=h,
                x_end=x[-1].copy(),
                q_end=qs[-1].copy(),
                x_a1=x[0] - x[-1],
                rot_b1=frame[:3].copy(),
                g1_coef=g1,
                demo_t=t[sl].copy(),
                demo_positions=x.copy(),
                demo_quaternions=qs.copy(),
                dt=float((t[end] - t[start]) / (end - start)),
                force=sub_force,
                settings=settings,
                stats=dict(stats) if isinstance(stats, dict) else {},
            )
        )
    if bounds[-1] != n - 1:
        raise ValueError(f"the strokes end at sample {bounds[-1]}, the demo at {n - 1}")
    return StrokeModel(
        strokes=strokes,
        bounds=np.asarray(bounds, dtype=int),
        demo_t=t,
        demo_positions=p,
        demo_quaternions=q,
        force=force,
        settings=settings,
        stats=dict(meta.get("stats", {})) if isinstance(meta.get("stats"), dict) else {},
    )
