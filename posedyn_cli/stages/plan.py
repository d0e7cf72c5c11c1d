"""``posedyn plan``: a kinematic closed-loop rollout of a planner (paper §3.1, Fig. 7).

The robot follows each command exactly: the next measured pose is the planner's next pose,
except while a perturbation is active. ``stop:T0-T1`` holds the robot still over
[T0, T1) (the planner keeps being stepped with the held pose); ``push:T0-T1:dx,dy,dz[,rx,ry,rz]``
moves it away from where it was at T0 by the offset (m in {B}; rotation vector in rad, {B})
linearly over [T0, T1), ignoring the planner. The rollout ends when the planner reports
``done`` (DS: within 3 mm of the end point) or at ``max_time``; it is ``completed``
(``outcome`` in the plan's metadata) only if it moved before it was done
(:func:`posedyn_cli.outcome.decide_plan_outcome`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from posedyn_cli import planners
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.interfaces.planner import MAX_STEPS, steps_for
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import pose_frame, write_trajectory
from posedyn_cli.learning.models import load_model_meta, load_planner
from posedyn_cli.learning.rollout import Perturbation, RolloutError, rollout
from posedyn_cli.learning.settings import PLAN_RANGES
from posedyn_cli.outcome import decide_plan_outcome

__all__ = ["PlanResult", "Perturbation", "parse_perturbation", "parse_start", "rollout", "run_plan"]


def parse_perturbation(text: str) -> Perturbation:
    """Parse ``stop:T0-T1`` or ``push:T0-T1:dx,dy,dz[,rx,ry,rz]`` (raises ConfigError).

    A push's offset and speed must lie within :data:`~posedyn_cli.learning.settings.PLAN_RANGES`
    (what a human push can be).
    """
    parts = text.split(":")
    kind = parts[0].strip().lower()
    expected = "expected stop:T0-T1 or push:T0-T1:dx,dy,dz[,rx,ry,rz]"
    if kind not in ("stop", "push") or len(parts) != (2 if kind == "stop" else 3):
        raise ConfigError(f"option --perturb: {text!r}: {expected}")
    try:
        a, b = (float(v) for v in parts[1].split("-"))
    except ValueError:
        raise ConfigError(f"option --perturb: {text!r}: interval must be T0-T1 in s") from None
    if not (0.0 <= a < b) or not np.isfinite(b):
        raise ConfigError(f"option --perturb: {text!r}: need 0 <= T0 < T1")
    offset = np.zeros(6)
    if kind == "push":
        try:
            vals = [float(v) for v in parts[2].split(",")]
        except ValueError:
            raise ConfigError(f"option --perturb: {text!r}: offset must be numbers") from None
        if len(vals) not in (3, 6) or not np.all(np.isfinite(vals)):
            raise ConfigError(f"option --perturb: {text!r}: offset needs 3 or 6 finite numbers")
        offset[: len(vals)] = vals
        _check_push(text, offset, b - a)
    return Perturbation(kind, a, b, offset)


def _check_push(text: str, offset: np.ndarray, duration: float) -> None:
    """A push within what a human hand can do (:data:`PLAN_RANGES`; raises ConfigError)."""
    names = ("dx", "dy", "dz", "rx", "ry", "rz")
    for i, v in enumerate(offset):
        rng = PLAN_RANGES["push_offset" if i < 3 else "push_rotation"]
        problem = rng.problem(float(v))
        if problem is not None:
            raise ConfigError(f"option --perturb: {text!r}: {names[i]} {problem}")
    for key, part in (("push_speed", offset[:3]), ("push_angular_speed", offset[3:])):
        speed = float(np.linalg.norm(part)) / duration
        problem = PLAN_RANGES[key].problem(speed)
        if problem is not None:
            what = key.replace("_", " ")
            raise ConfigError(f"option --perturb: {text!r}: {what} (offset / (T1-T0)) {problem}")


def parse_start(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Parse ``x,y,z,qw,qx,qy,qz`` (m, unit quaternion within 1e-3; raises ConfigError).

    The position must lie within ``PLAN_RANGES["start_position"]`` (the arm's reach in {B}).
    """
    try:
        vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ConfigError(f"option --start: {text!r}: expected x,y,z,qw,qx,qy,qz") from None
    if vals.shape != (7,) or not np.all(np.isfinite(vals)):
        raise ConfigError(f"option --start: {text!r}: expected 7 finite numbers x,y,z,qw,qx,qy,qz")
    for name, v in zip("xyz", vals[:3], strict=True):
        problem = PLAN_RANGES["start_position"].problem(float(v))
        if problem is not None:
            raise ConfigError(f"option --start: {name} {problem}")
    norm = float(np.linalg.norm(vals[3:]))
    if abs(norm - 1.0) > 1e-3:
        raise ConfigError(
            f"option --start: quaternion qw,qx,qy,qz has norm {norm:.6g}, expected a unit "
            "quaternion (norm 1 within 1e-3)"
        )
    return vals[:3], vals[3:] / norm


@dataclass(frozen=True)
class PlanResult:
    """Summary of a ``plan`` run."""

    path: Path
    n_steps: int
    duration: float
    done: bool
    median_step_time: float
    final_distance: float
    outcome: str = "incomplete"
    outcome_reason: str = ""

    @property
    def completed(self) -> bool:
        """Whether the plan completed (:func:`posedyn_cli.outcome.decide_plan_outcome`)."""
        return self.outcome == "completed"


@writes_outputs("out_path")
def run_plan(
    model_path: str | Path,
    out_path: str | Path,
    start: str | None = None,
    dt: float | None = None,
    perturb: tuple[str, ...] = (),
    max_time: float | None = None,
    max_linear_speed: float | None = None,
    max_angular_speed: float | None = None,
    resume_gate: float | None = None,
    announce: Callable[[str], None] | None = None,
) -> PlanResult:
    """Load a model, roll it out and write the plan Parquet (kind ``plan``).

    Columns: ``t x y z qw qx qy qz`` (measured pose), ``vx vy vz`` (m/s) and ``wx wy wz``
    (rad/s) commanded in {B}, ``demo_index``, ``step_time`` (s of compute), ``perturbation``
    (0 none, 1 stop, 2 push) and the planner's latent state (DS: ``latent_x …``, ``latent_qw …``).
    ``step_time`` excludes the JIT compile: the rollout steps once, untimed, before it
    starts (``announce`` is told first when that step compiles).

    Raises
    ------
    DataError
        Missing or unreadable model file, model of another kind or version.
    ConfigError
        Bad ``--start``, ``--perturb``, ``--dt`` or ``--max-time``.
    """
    perturbations = tuple(parse_perturbation(p) for p in perturb)
    meta = load_model_meta(model_path)
    check_output_file(out_path, (model_path,))
    options = {}
    if max_linear_speed is not None:
        options["max_linear_speed"] = max_linear_speed
    if max_angular_speed is not None:
        options["max_angular_speed"] = max_angular_speed
    for name, val in options.items():
        if not 0.0 < val < np.inf:
            raise ConfigError(
                f"option --{name.replace('_', '-')}: must be a finite number > 0, got {val}"
            )
    if resume_gate is not None:
        if not (np.isfinite(resume_gate) and resume_gate >= 0.0):
            raise ConfigError(
                f"option --resume-gate: must be a finite distance >= 0 m, got {resume_gate}"
            )
        if "resume_gate" not in planners.for_model_kind(meta["kind"]).fit_options:
            raise ConfigError("option --resume-gate: only a model-ds has a resume gate")
        options["resume_gate"] = resume_gate
    if dt is None:
        dt = float(meta.get("dt", 0.02))
    if not 0.0 < dt < np.inf:
        raise ConfigError(f"option --dt: must be a finite period > 0 s, got {dt}")
    planner = load_planner(model_path, **options)
    if start is None:
        sp, sq = meta["start_position"], meta["start_quaternion"]
    else:
        sp, sq = parse_start(start)
    if max_time is None:
        extra = sum(p.t1 - p.t0 for p in perturbations)
        max_time = 3.0 * float(meta.get("duration", 60.0)) + extra + 10.0
    if not 0.0 < max_time < np.inf:
        raise ConfigError(f"option --max-time: must be a finite time > 0 s, got {max_time}")
    n_steps = steps_for(max_time, dt)
    if n_steps > MAX_STEPS:
        raise ConfigError(
            f"options --dt/--max-time: a rollout of {max_time:g} s at dt = {dt:g} s is "
            f"{n_steps:,} steps, above the limit of {MAX_STEPS:,}: raise --dt or lower "
            f"--max-time"
        )
    note = planners.for_model_kind(meta["kind"]).step_compile_note()
    if announce is not None and note is not None:
        announce(note)
    try:
        # the first (untimed) step compiles or loads the planner's kernels
        ro = rollout(planner, sp, sq, dt, perturbations, max_time, warm_up=True)
    except RolloutError as exc:
        raise DataError(str(exc), model_path) from None
    df = pose_frame(
        ro.t,
        ro.positions,
        ro.quaternions,
        vx=ro.linear_velocity[:, 0],
        vy=ro.linear_velocity[:, 1],
        vz=ro.linear_velocity[:, 2],
        wx=ro.angular_velocity[:, 0],
        wy=ro.angular_velocity[:, 1],
        wz=ro.angular_velocity[:, 2],
        demo_index=ro.demo_index,
        step_time=ro.step_time,
        perturbation=ro.perturbation,
        **ro.latent,
    )
    values = df.select_dtypes("number").to_numpy(np.float64)
    if not np.all(np.isfinite(values)):
        col = df.select_dtypes("number").columns[int(np.nonzero(~np.isfinite(values))[1][0])]
        raise DataError(f"the rollout holds a non-finite {col!r}; nothing written", model_path)
    fields = {c: {"unit": "m/s", "frame": "B"} for c in ("vx", "vy", "vz")}
    fields.update({c: {"unit": "rad/s", "frame": "B"} for c in ("wx", "wy", "wz")})
    fields["demo_index"] = {"unit": "1"}
    fields["perturbation"] = {"unit": "1"}
    for c in ro.latent:
        if c == "stroke":  # a model-strokes planner's stroke index
            fields[c] = {"unit": "1"}
            continue
        fields[c] = {
            "unit": "m" if c in ("latent_x", "latent_y", "latent_z") else "1",
            "frame": "A",
        }
    end_pos = meta["end_position"]
    final_distance = float(np.linalg.norm(ro.positions[-1] - np.asarray(end_pos)))
    outcome = decide_plan_outcome(ro.done, len(ro.t), final_distance)
    plan_meta = {
        "command": "plan",
        "model": str(model_path),
        "planner": planner.name,
        "dt": dt,
        "perturbations": [p for p in perturb],
        "done": ro.done,
        "outcome": outcome.kind,
        "outcome_reason": outcome.reason,
        "completed": outcome.completed,
        "max_time": max_time,
    }
    path = write_trajectory(out_path, df, kind="plan", meta=plan_meta, fields=fields)
    return PlanResult(
        path=Path(path),
        n_steps=len(ro.t),
        duration=float(ro.t[-1]),
        done=ro.done,
        median_step_time=float(np.median(ro.step_time)),
        final_distance=final_distance,
        outcome=outcome.kind,
        outcome_reason=outcome.reason,
    )
