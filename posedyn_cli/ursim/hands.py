"""The simulated operator of the emulator and the arm's start pose.

``--hand`` choices:

* ``none``: nobody touches the tool.
* ``demo1``: the demonstrator of ``demo-record --stage 1``
  (:class:`~posedyn_cli.sim.operator.StrokeScript` under the ``[operator]`` hand): lands
  on the mold and drives the tool tip along the ``[stroke]`` path; the arm follows only
  where it is backdrivable (``teachMode``) or where the client's own admittance lets it.
* ``demo2``: the demonstrator of ``demo-record --stage 2``
  (:class:`~posedyn_cli.sim.operator.PushScript`): pushes along the tool axis with the
  ``[demo2]`` profile over the duration of the reference trajectory (``--reference``).
* a scenario of the pipeline (``nominal``, ``interaction``, …): the hand that
  :func:`posedyn_cli.task.plan_task` draws for that scenario from ``--seed`` (its grabs,
  pulls and holds), for the demo given with ``--demo`` (the grab times are fractions of
  its duration). A scenario without interactions has no hand.

Every hand's clock starts (t = 0) when the client's control script first starts; until
then it applies nothing.

The start pose (``--start``): ``demo1`` (the stroke's first point, ``[stroke].start_height``
above the real surface, tool down; the default when no other applies), ``demo2`` (the
reference's first pose moved ``[demo2].start_gap`` back along its tool axis), or a
scenario name (its start pose from ``--demo``, as ``reproduce`` computes it; for a scenario
that starts in contact with ``[realism.operator].touch_off_speed > 0``, backed off half of
the touch-off travel, 10 mm, along the tool axis, where ``reproduce`` starts its guarded
touch-off: the client touches off itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.errors import ConfigError
from posedyn_cli.geometry.quaternion import matrix_from_quat, quat_from_matrix, rotation_matrix
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.sim.cell import Cell, HandModel
from posedyn_cli.sim.config import CellConfig, Demo2Config, OperatorConfig, StrokeConfig
from posedyn_cli.sim.mold_field import MoldField
from posedyn_cli.sim.operator import Grip, PushScript, StrokeScript, force_profile, smooth_path
from posedyn_cli.task import plan_task
from posedyn_cli.task.scenario import TOUCH_OFF_TRAVEL, start_pose
from posedyn_cli.task.setup import task_settings_of

DEMO_HANDS = ("none", "demo1", "demo2")


def scenario_names(pipeline: PipelineFile) -> list[str]:
    """The pipeline's ``[scenarios.NAME]`` tables."""
    sc = pipeline.data.get("scenarios", {})
    return sorted(sc) if isinstance(sc, dict) else []


class HandClock:
    """A hand whose time starts at :meth:`start` (before that it applies no wrench)."""

    def __init__(self, hand: HandModel) -> None:
        self.hand = hand
        self.t0: float | None = None

    def start(self, t: float) -> None:
        """Start the hand's clock at cell time ``t`` (only the first call counts)."""
        if self.t0 is None:
            self.t0 = float(t)

    def wrench(
        self,
        t: float,
        position: np.ndarray,
        quaternion: np.ndarray,
        linear_velocity: np.ndarray,
        angular_velocity: np.ndarray,
    ) -> np.ndarray:
        """The hand's wrench at cell time ``t`` ({B}, at the grip point)."""
        if self.t0 is None:
            return np.zeros(6)
        return self.hand.wrench(
            t - self.t0, position, quaternion, linear_velocity, angular_velocity
        )


@dataclass
class Operator:
    """The hand (or None) and the start pose of the tool tip in {B}."""

    hand: HandClock | None
    start: tuple[np.ndarray, np.ndarray]
    description: str


def _demo1(
    pipeline: PipelineFile, cell: Cell, nominal: MoldField, seed: int, with_hand: bool
) -> tuple[HandModel | None, tuple[np.ndarray, np.ndarray]]:
    stroke = section(pipeline, "stroke", StrokeConfig)
    op = section(pipeline, "operator", OperatorConfig)
    mold = np.asarray(pipeline.data["mold"]["position"], dtype=np.float64)
    path = smooth_path(np.asarray(stroke.waypoints, dtype=np.float64) + mold[:2])
    d0 = path[min(5, len(path) - 1)] - path[0]
    y = np.array([d0[0], d0[1], 0.0]) / np.linalg.norm(d0)
    z = np.array([0.0, 0.0, -1.0])
    q0 = quat_from_matrix(np.column_stack([np.cross(y, z), y, z]))
    h0 = float(cell.mold.height(path[0]))
    start = (np.array([path[0, 0], path[0, 1], h0 + stroke.start_height]), q0)
    if not with_hand:
        return None, start
    tool = cell.tool
    script = StrokeScript(
        path,
        nominal.height,
        q0,
        tool.tip - tool.handle,
        stroke.speed,
        stroke.press_force,
        stroke.settle_time,
        op,
        np.random.default_rng(seed),
        stroke.turn_acceleration,
    )
    return Grip(op, script), start


def _demo2(
    pipeline: PipelineFile, reference: Path | None, period: float, seed: int, with_hand: bool
) -> tuple[HandModel | None, tuple[np.ndarray, np.ndarray]]:
    if reference is None:
        raise ConfigError("--hand/--start demo2 needs --reference (normals' output)")
    cfg = section(pipeline, "demo2", Demo2Config)
    ref = read_trajectory(reference, kinds=("reference",), min_rows=2)
    z0 = matrix_from_quat(ref.quaternions[0])[:, 2]
    start = (ref.positions[0] - cfg.start_gap * z0, ref.quaternions[0].copy())
    if not with_hand:
        return None, start
    duration = float(ref.t[-1] - ref.t[0])
    t_settle = cfg.settle_time
    times = np.arange(0.0, t_settle + duration + 2 * period, period)
    run = force_profile(
        cfg.force_knots,
        duration,
        times - t_settle,
        cfg.jitter,
        cfg.jitter_frequency,
        np.random.default_rng(seed),
    )
    ramp = np.clip(times / max(0.6 * t_settle, 1e-9), 0, 1)
    push = np.where(times < t_settle, ramp * run[np.searchsorted(times, t_settle)], run)
    op = section(pipeline, "operator", OperatorConfig)
    return Grip(op, PushScript(times, push)), start


def _scenario(
    pipeline: PipelineFile, name: str, demo_path: Path | None, seed: int, with_hand: bool
) -> tuple[HandModel | None, tuple[np.ndarray, np.ndarray]]:
    if demo_path is None:
        raise ConfigError(f"--hand/--start {name} (a scenario) needs --demo (demo 2's file)")
    settings = task_settings_of(pipeline, name)
    demo: Trajectory = read_trajectory(demo_path, min_rows=2)
    p, q = start_pose(demo, settings.reproduce.scenario)
    if settings.reproduce.scenario.in_contact and settings.touch_off_speed > 0:
        # as reproduce does before its guarded touch-off: on a mis-calibrated mold the
        # demo's first pose may lie inside the real surface (the client touches off)
        p = p - 0.5 * TOUCH_OFF_TRAVEL * rotation_matrix(q)[:, 2]
    start = (p, q)
    if not with_hand:
        return None, start
    plan = plan_task(settings, demo, seed=seed)
    return (plan.hand if plan.specs else None), start


def build_operator(
    pipeline: PipelineFile,
    cell: Cell,
    nominal: MoldField,
    hand: str = "none",
    start: str | None = None,
    demo: Path | None = None,
    reference: Path | None = None,
    seed: int = 0,
) -> Operator:
    """The hand and the start pose of the choices above.

    Raises
    ------
    ConfigError
        An unknown choice, or one whose file (``--demo``, ``--reference``) is missing.
    DataError
        An unreadable demo or reference file.
    """
    choices = [*DEMO_HANDS, *scenario_names(pipeline)]
    if hand not in choices:
        raise ConfigError(f"--hand must be one of {', '.join(choices)}; got {hand!r}")
    where = start or (hand if hand != "none" else "demo1")
    if where == "none" or where not in choices:
        raise ConfigError(
            f"--start must be one of {', '.join(c for c in choices if c != 'none')}; got {where!r}"
        )
    cfg: CellConfig = section(pipeline, "cell", CellConfig)

    def make(name: str, with_hand: bool) -> tuple[Any, tuple[np.ndarray, np.ndarray]]:
        if name == "demo1":
            return _demo1(pipeline, cell, nominal, seed, with_hand)
        if name == "demo2":
            return _demo2(pipeline, reference, cfg.control_period, seed, with_hand)
        return _scenario(pipeline, name, demo, seed, with_hand)

    model, pose = make(where, hand == where)
    if hand not in ("none", where):
        model, _ = make(hand, True)
    clock = HandClock(model) if model is not None else None
    desc = f"hand {hand}, start {where}"
    return Operator(clock, pose, desc)
