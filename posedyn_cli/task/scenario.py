"""A scenario's set-up: the start pose, the variations a seed draws, the hand's pulls and
the operator's touch-off (``[scenarios.*]``, ``[reproduce.variations]``,
``[realism.operator]``).

Everything here is drawn from the seed alone (its own generators, ``[seed, 7919]`` and
``[seed, 7920]``), so a run's scenario does not depend on the order things are built in.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.control.sensing import contact_wrench
from posedyn_cli.errors import DataError, SimulationError
from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul, rotation_matrix
from posedyn_cli.interfaces.robot import SimulatedRobot
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.task.config import InteractionSpec, ReproduceSettings, ScenarioConfig

__all__ = [
    "TOUCH_OFF_TRAVEL",
    "draw_variations",
    "pull_directions",
    "start_pose",
    "touch_off",
]

#: Longest guarded move of the touch-off, m (backed off half of it from the first pose).
TOUCH_OFF_TRAVEL = 0.02


def start_pose(demo: Trajectory, scenario: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's start pose: the demo's first pose moved back along its tool axis by
    ``start_offset``, shifted by ``start_shift`` and turned by ``start_rotation`` (both in
    the first pose's tool axes); position m and unit quaternion ``(w, x, y, z)`` in {B}."""
    p0, q0 = demo.positions[0], demo.quaternions[0]
    r = rotation_matrix(q0)
    p = p0 - scenario.start_offset * r[:, 2] + r @ np.asarray(scenario.start_shift, float)
    q = quat_mul(q0, quat_from_rotvec(np.asarray(scenario.start_rotation, float)))
    return p, q / np.linalg.norm(q)


def draw_variations(
    settings: ReproduceSettings,
    noise_force: float,
    noise_torque: float,
    friction: float,
    duration: float,
    seed: int,
    vary: bool,
) -> tuple[dict[str, float], list[InteractionSpec]]:
    """The run's sensor noise, friction and interactions.

    Parameters
    ----------
    settings : ReproduceSettings
        The scenario (its interactions, scaled to the demo's ``duration`` s) and the
        ``[reproduce.variations]``.
    noise_force, noise_torque, friction : float
        The cell's values (N, N·m, 1).
    seed : int
        The repeat's seed.
    vary : bool
        Draw the variations (repeats); False keeps the cell's values and the scenario's
        pulls.

    Returns
    -------
    facts : dict
        ``noise_force``, ``noise_torque``, ``friction`` and, when varied, each
        interaction's ``interaction_K_time_shift_s`` and ``interaction_K_pull_scale``.
    specs : list of InteractionSpec
        The interactions, their pulls scaled.
    """
    specs = settings.scenario.interactions_for(duration)
    facts = {"noise_force": noise_force, "noise_torque": noise_torque, "friction": friction}
    if not vary:
        return facts, specs
    v = settings.reproduce.variations
    rng = np.random.default_rng([seed, 7919])
    k = 1.0 + v.noise_scale * rng.uniform(-1, 1)
    facts["noise_force"] *= k
    facts["noise_torque"] *= k
    facts["friction"] *= 1.0 + v.friction_scale * rng.uniform(-1, 1)
    varied = []
    for spec in specs:
        shift = v.timing_jitter * rng.uniform(-1, 1)
        scale = 1.0 + v.pull_scale * rng.uniform(-1, 1)
        varied.append(dataclasses.replace(spec, pull=tuple(scale * np.asarray(spec.pull))))
        facts_key = f"interaction_{len(varied)}"
        facts[f"{facts_key}_time_shift_s"] = shift
        facts[f"{facts_key}_pull_scale"] = scale
    return facts, varied


def pull_directions(
    specs: list[InteractionSpec], directions_deg: list[float], seed: int, facts: dict[str, Any]
) -> list[InteractionSpec]:
    """Turn each interaction's pull to an azimuth drawn from ``directions_deg`` (a
    ``[realism.operator]`` setting; 0 = ahead along +y of the tool, 180 = back, ±90 =
    sideways): the tangential length and the lift are kept. Empty: unchanged."""
    if not directions_deg:
        return specs
    rng = np.random.default_rng([seed, 7920])
    out = []
    for i, spec in enumerate(specs, start=1):
        az = float(directions_deg[int(rng.integers(len(directions_deg)))])
        x, y, z = spec.pull
        length = math.hypot(x, y)
        a = math.radians(az)
        out.append(dataclasses.replace(spec, pull=(length * math.sin(a), length * math.cos(a), z)))
        facts[f"interaction_{i}_azimuth_deg"] = az
    return out


def touch_off(
    robot: SimulatedRobot,
    start_p: np.ndarray,
    start_q: np.ndarray,
    speed: float,
    contact_force: float,
    period: float,
    source: str | Path | None = None,
    max_travel: float = TOUCH_OFF_TRAVEL,
) -> np.ndarray:
    """The operator's guarded move before a run that starts in contact.

    From the demo's first pose, backed off ``max_travel / 2`` along the tool axis, the
    tool is jogged along +z_E at ``speed`` (m/s) until the contact force read from S_out
    reaches ``contact_force`` (N); returns the commanded position at that moment (the
    run's start). The robot (a simulated one: it is reset to the backed-off pose) is
    reset again afterwards by the caller.

    Raises
    ------
    DataError
        If no contact is found within ``max_travel`` (m), naming ``source`` (the demo).
    """
    z_axis = rotation_matrix(start_q)[:, 2]
    p = np.asarray(start_p, float) - 0.5 * max_travel * z_axis
    try:
        robot.reset(p, start_q)
        for _ in range(int(math.ceil(max_travel / (speed * period)))):
            state = robot.read()
            if float(contact_wrench(state, robot.tool)[2]) >= contact_force:
                return p
            p = p + speed * period * z_axis
            robot.command(p, start_q)
    except SimulationError as exc:
        raise DataError(f"touch-off at the demo's first pose failed ({exc})", source) from None
    raise DataError(
        f"touch-off found no contact within {1000 * max_travel:g} mm of the demo's first pose",
        source,
    )
