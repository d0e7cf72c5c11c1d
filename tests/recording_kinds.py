"""UR teach-mode recordings that are not strokes: a press, a hand push in free space, a payload.

Each is written like :mod:`tests.ur_recordings` writes a stroke (irregular 100 Hz
timestamps, the filler columns, UR's ``actual_TCP_force``: the external wrench on the tool
in {B} about the TCP, sensor noise 0.4 N), after the real recordings of issue 19:

- a press: a 24 cm descent onto a level table (z = 0.1 m), 3 s pressing at 52 to 175 N
  while the tip drifts 12 mm along x, a lift;
- a hand push: the operator pushes the tool 30 cm up through free space, 3 to 43 N along
  the motion;
- a payload: a 30 cm motion in free space carrying a weight of 3 to 6 N.

The tool points down (z_E = -z_B) throughout.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from ur_recordings import Recording, _filler, _smoothstep, irregular_times, tool_down_quats

#: The press's drift along the table, m (its span along the surface).
PRESS_DRIFT = 0.012
#: The press's force range, N.
PRESS_FORCE = (52.0, 175.0)
#: The hand's push range, N, and how far it moves the tool up, m.
PUSH_FORCE = (3.0, 43.0)
PUSH_RISE = 0.30
#: The payload's weight range, N.
PAYLOAD = (3.0, 6.0)


def ur_recording(
    ts: np.ndarray, pos: np.ndarray, fe_b: np.ndarray, seed: int, contact: tuple[float, float]
) -> Recording:
    """A recording of tip positions (m, {B}) and the tool's force on its surroundings
    ``fe_b`` (N, {B}; UR records minus it), the tool pointing down."""
    rng = np.random.default_rng(seed)
    n = len(ts)
    quat = tool_down_quats(np.tile([0.0, 1.0, 0.0], (n, 1)))
    tcp_force = np.zeros((n, 6))
    tcp_force[:, :3] = -fe_b + rng.normal(0.0, 0.4, (n, 3))
    tcp_force[:, 3:] = rng.normal(0.0, 0.02, (n, 3))
    pos = pos + rng.normal(0.0, 1e-5, pos.shape)
    tcp_pose = np.hstack([pos, Rotation.from_quat(quat, scalar_first=True).as_rotvec()])
    cols = _filler(ts, rng)
    for i in range(6):
        cols[f"actual_TCP_pose_{i}"] = tcp_pose[:, i]
        cols[f"target_TCP_pose_{i}"] = tcp_pose[:, i]
        cols[f"actual_TCP_force_{i}"] = tcp_force[:, i]
    return Recording(cols, contact, tcp_pose, tcp_force)


def press_recording(seed: int = 0) -> Recording:
    """A 24 cm descent, a 3 s press drifting :data:`PRESS_DRIFT` along x, a lift."""
    rng = np.random.default_rng(seed + 100)
    ts = irregular_times(9.0, rng)
    tr = ts - ts[0]
    t_touch, t_lift = 3.2, 6.2
    table = 0.1
    z = (
        table
        + 0.24 * (1.0 - _smoothstep((tr - 1.0) / 2.2))
        + 0.15 * _smoothstep((tr - t_lift) / 1.5)
    )
    u = np.clip((tr - t_touch) / (t_lift - t_touch), 0.0, 1.0)
    pos = np.column_stack([0.5 + PRESS_DRIFT * _smoothstep(u), np.zeros_like(tr), z])
    lo, hi = PRESS_FORCE
    on = (tr >= t_touch) & (tr <= t_lift)
    fn = np.where(on, lo + (hi - lo) * np.sin(np.pi * u), 0.0)
    drift = np.where(on & (u > 0) & (u < 1), 1.0, 0.0)
    fe_b = np.column_stack([0.2 * fn * drift, np.zeros_like(fn), -fn])  # press down, drag
    return ur_recording(ts, pos, fe_b, seed, (t_touch, t_lift))


def hand_push_recording(seed: int = 0) -> Recording:
    """The hand pushes the tool :data:`PUSH_RISE` up through free space, 3 to 43 N."""
    rng = np.random.default_rng(seed + 200)
    ts = irregular_times(6.0, rng)
    tr = ts - ts[0]
    t0, t1 = 1.0, 4.0
    u = np.clip((tr - t0) / (t1 - t0), 0.0, 1.0)
    pos = np.column_stack(
        [np.full_like(tr, 0.45), np.full_like(tr, 0.05), 0.2 + PUSH_RISE * _smoothstep(u)]
    )
    lo, hi = PUSH_FORCE
    moving = (tr >= t0) & (tr <= t1)
    push = np.where(moving, lo + (hi - lo) * np.sin(np.pi * u), 0.0)
    # the hand's push on the tool is up (+z_B): the tool's force on its surroundings is down
    fe_b = np.column_stack([np.zeros_like(push), np.zeros_like(push), -push])
    return ur_recording(ts, pos, fe_b, seed, (t0, t1))


def payload_recording(seed: int = 0) -> Recording:
    """A 30 cm motion in free space carrying a weight of :data:`PAYLOAD` N."""
    rng = np.random.default_rng(seed + 300)
    ts = irregular_times(6.0, rng)
    tr = ts - ts[0]
    u = _smoothstep((tr - 1.0) / 3.0)
    pos = np.column_stack([0.35 + 0.25 * u, 0.1 * u, 0.25 + 0.12 * np.sin(np.pi * u)])
    lo, hi = PAYLOAD
    weight = lo + (hi - lo) * (0.5 + 0.5 * np.sin(2 * np.pi * 0.3 * tr))
    # the weight pulls the tool down: the tool's force on its surroundings is up (+z_B)
    fe_b = np.column_stack([np.zeros_like(weight), np.zeros_like(weight), weight])
    return ur_recording(ts, pos, fe_b, seed, (0.0, 0.0))
