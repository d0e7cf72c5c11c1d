"""The arm's moves before the task: to a pose in a straight line, and onto the mold.

Both stream the same checked commands as the task (:meth:`UrRobot.command
<posedyn_cli.robot.ur_robot.UrRobot.command>`), so the workspace, speed and force limits and
every stop rule hold from the first motion on. A move follows a cubic time scaling
``s(τ) = 3τ² − 2τ³`` (rest to rest) whose peak speed, 1.5 × the mean, is the given speed;
orientations by slerp.
"""

from __future__ import annotations

import math

import numpy as np

from posedyn_cli.geometry.quaternion import angular_distance, quat_slerp, rotation_matrix
from posedyn_cli.robot.ur_robot import RobotStopError, UrRobot

__all__ = ["hold", "move_to", "touch_down"]


def move_to(
    robot: UrRobot,
    position: np.ndarray,
    quaternion: np.ndarray,
    speed: float,
    angular_speed: float,
) -> int:
    """Move the tip in a straight line to a pose, at most ``speed`` m/s and
    ``angular_speed`` rad/s; returns the number of periods streamed."""
    state = robot.read()
    p0, q0 = state.position, state.quaternion
    p1 = np.asarray(position, dtype=np.float64)
    q1 = np.asarray(quaternion, dtype=np.float64)
    if float(q0 @ q1) < 0:
        q1 = -q1
    dist = float(np.linalg.norm(p1 - p0))
    turn = float(angular_distance(q0, q1))
    dt = robot.control_period
    duration = max(1.5 * dist / speed, 1.5 * turn / angular_speed, dt)
    n = int(math.ceil(duration / dt))
    for k in range(1, n + 1):
        tau = k / n
        s = tau * tau * (3.0 - 2.0 * tau)
        q = quat_slerp(q0, q1, s)
        robot.command(p0 + s * (p1 - p0), q / np.linalg.norm(q))
        robot.read()
    return n


def hold(robot: UrRobot, position: np.ndarray, quaternion: np.ndarray, duration: float) -> None:
    """Command the same pose for ``duration`` s (the servo settles on it)."""
    for _ in range(int(math.ceil(duration / robot.control_period))):
        robot.command(position, quaternion)
        robot.read()


def touch_down(
    robot: UrRobot,
    position: np.ndarray,
    quaternion: np.ndarray,
    speed: float,
    contact_force: float,
    max_travel: float,
) -> np.ndarray:
    """From ``position``, move along the tool axis +z_E at ``speed`` m/s until the contact
    force F_e,z (−S_out along z_E) reaches ``contact_force`` N; returns the commanded
    position at that moment (the run's start).

    Raises
    ------
    RobotStopError
        No contact within ``max_travel`` m.
    """
    z_axis = rotation_matrix(np.asarray(quaternion, dtype=np.float64))[:, 2]
    p = np.asarray(position, dtype=np.float64).copy()
    step = speed * robot.control_period
    for _ in range(int(math.ceil(max_travel / step))):
        state = robot.read()
        if -float(state.wrench_outer[2]) >= contact_force:
            return p
        p = p + step * z_axis
        robot.command(p, quaternion)
    raise RobotStopError(
        f"touch-down found no contact of {contact_force:g} N within {1000 * max_travel:g} mm "
        "along the tool axis"
    )
