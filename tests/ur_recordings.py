"""Realistic UR e-series teach-mode recordings, written by the tests in the real layouts.

The layouts: UR's RTDE client ``examples/record.py`` (``csv_writer.CSVWriter``: one header
line, a single space between columns, one column per scalar, recipe order, values as
Python writes floats) and ur_rtde's ``startFileRecording`` (comma-separated, its own column
order). Both hold ~118 columns; only ``timestamp``, ``actual_TCP_pose_*`` and
``actual_TCP_force_*`` matter to posedyn, the rest are plausible filler.

The recording has what real ones have (measured on UR5e teach-mode recordings): 100 Hz
with irregular periods (3.4 to 22 ms), a free-space approach of 20+ cm, an impact spike of
135–260 N at touch-down, sliding at 15–60 N, a bounce or two off the surface, a retreat
and a motionless tail. The contact path is a flat-table stroke (:func:`table_stroke`) or
any demo path (:func:`recording_from_path`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

#: The RTDE outputs a typical recipe asks for, with their sizes (record.py order).
RECIPE: tuple[tuple[str, int], ...] = (
    ("timestamp", 1),
    ("target_q", 6),
    ("target_qd", 6),
    ("target_qdd", 6),
    ("target_current", 6),
    ("target_moment", 6),
    ("actual_q", 6),
    ("actual_qd", 6),
    ("actual_current", 6),
    ("joint_control_output", 6),
    ("actual_TCP_force", 6),
    ("actual_TCP_pose", 6),
    ("actual_TCP_speed", 6),
    ("target_TCP_pose", 6),
    ("target_TCP_speed", 6),
    ("actual_digital_input_bits", 1),
    ("joint_temperatures", 6),
    ("actual_execution_time", 1),
    ("robot_mode", 1),
    ("joint_mode", 6),
    ("safety_mode", 1),
    ("actual_tool_accelerometer", 3),
    ("speed_scaling", 1),
    ("target_speed_fraction", 1),
    ("actual_momentum", 1),
    ("actual_main_voltage", 1),
    ("actual_robot_voltage", 1),
    ("actual_robot_current", 1),
    ("actual_joint_voltage", 6),
    ("actual_digital_output_bits", 1),
    ("runtime_state", 1),
)
#: ur_rtde writes its variables in its own fixed order: the pose before the force, the
#: TCP targets first.
UR_RTDE_ORDER = (
    "timestamp",
    "target_TCP_pose",
    "target_TCP_speed",
    "actual_TCP_pose",
    "actual_TCP_speed",
    "actual_TCP_force",
)


def header_names(order: tuple[str, ...] | None = None) -> list[str]:
    """Column names ``name`` or ``name_i`` as both tools expand the vector outputs."""
    sizes = dict(RECIPE)
    names = [n for n, _ in RECIPE]
    if order is not None:
        names = list(order) + [n for n in names if n not in order]
    out = []
    for n in names:
        out += [n] if sizes[n] == 1 else [f"{n}_{i}" for i in range(sizes[n])]
    return out


@dataclass
class Recording:
    """Samples of a recording: controller timestamps and the columns by name."""

    columns: dict[str, np.ndarray]
    #: ground truth for the tests: contact start/end (s from the first sample)
    contact: tuple[float, float]
    tcp_pose: np.ndarray
    tcp_force: np.ndarray

    @property
    def t(self) -> np.ndarray:
        return self.columns["timestamp"]


def irregular_times(
    duration: float, rng: np.random.Generator, start: float = 5234.118, period: float = 0.010
) -> np.ndarray:
    """Timestamps at ~100 Hz with periods from 3.4 to 22 ms (a PC-side client)."""
    n = int(duration / period) + 1
    dt = np.clip(rng.normal(period, 0.0012, n), 0.0034, 0.022)
    # late packets followed by catch-up ones, as a loaded PC delivers them
    for k in rng.choice(np.arange(5, n - 5), size=max(2, n // 300), replace=False):
        dt[k], dt[k + 1] = 0.022, 0.0034
    t = start + np.concatenate([[0.0], np.cumsum(dt)])
    return t[t <= start + duration]


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6 * u - 15) + 10)


def table_stroke(
    n: int = 400,
    length: float = 0.22,
    height: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A gentle S stroke on a flat table in {M} (m): positions (n, 3) and tangents (n, 3)."""
    s = np.linspace(0.0, 1.0, n)
    x = -0.02 + 0.04 * np.sin(np.pi * s)
    y = -0.5 * length + length * s
    p = np.column_stack([x, y, np.full(n, height)])
    tan = np.gradient(p, axis=0)
    return p, tan / np.linalg.norm(tan, axis=1, keepdims=True)


def tool_down_quats(tangents: np.ndarray) -> np.ndarray:
    """Tool z down (-z), y along the horizontal tangent, x = y × z: scalar-first quats."""
    z = np.tile([0.0, 0.0, -1.0], (len(tangents), 1))
    y = tangents - np.einsum("ij,ij->i", tangents, z)[:, None] * z
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    x = np.cross(y, z)
    m = np.stack([x, y, z], axis=-1)
    return Rotation.from_matrix(m).as_quat(scalar_first=True)


def recording_from_path(
    path_t: np.ndarray,
    path_p: np.ndarray,
    path_q: np.ndarray,
    normal: np.ndarray,
    seed: int = 0,
    force: tuple[float, float] = (15, 60),
    approach: float = 0.22,
    spike: tuple[float, float] = (135, 260),
    bounces: int = 2,
    tail: float = 3.0,
    friction: float = 0.2,
    with_force: bool = True,
) -> Recording:
    """Wrap a contact path with the characteristics of a real teach-mode recording.

    Parameters
    ----------
    path_t, path_p, path_q : ndarray
        The contact part: times (s, from 0), tip positions in {B} (m), orientations
        (scalar-first unit quaternions; the TCP is the tip).
    normal : ndarray, shape (N, 3)
        The surface's outward normal along the path, {B}.
    force : (lo, hi)
        Range of the sliding normal force, N.
    """
    rng = np.random.default_rng(seed)
    t_pre, t_app, t_press = 1.0, 2.2, 0.6  # still, approach, pressing before sliding
    t_lift = 1.5
    dur_c = float(path_t[-1])
    t_touch = t_pre + t_app
    t_slide0 = t_touch + t_press
    t_slide1 = t_slide0 + dur_c
    t_end = t_slide1 + t_lift + tail
    ts = irregular_times(t_end, rng)
    tr = ts - ts[0]
    n = len(tr)
    n0 = normal[0] / np.linalg.norm(normal[0])
    n1 = normal[-1] / np.linalg.norm(normal[-1])
    # positions: still above the start, approach along the normal, press, slide, lift
    pos = np.empty((n, 3))
    quat = np.empty((n, 4))
    u_app = _smoothstep((tr - t_pre) / t_app)
    u_lift = _smoothstep((tr - t_slide1) / t_lift)
    s_path = np.clip(tr - t_slide0, 0.0, dur_c)
    for k in range(3):
        pos[:, k] = np.interp(s_path, path_t, path_p[:, k])
    before = tr < t_touch
    pos[before] += (approach * (1.0 - u_app[before]))[:, None] * n0
    after = tr > t_slide1
    pos[after] += (0.15 * u_lift[after])[:, None] * n1
    key = Rotation.from_quat(path_q, scalar_first=True)
    from scipy.spatial.transform import Slerp

    quat[:] = Slerp(path_t, key)(s_path).as_quat(scalar_first=True)
    # a hand-held tool wobbles by a degree or so
    wob = 0.015 * np.column_stack(
        [np.sin(2 * np.pi * 0.31 * tr + 0.3), np.sin(2 * np.pi * 0.23 * tr + 1.1), np.zeros(n)]
    )
    quat = (Rotation.from_quat(quat, scalar_first=True) * Rotation.from_rotvec(wob)).as_quat(
        scalar_first=True
    )
    # normal force: spike at the touch-down, then a slow 15-60 N profile, bounces
    lo, hi = force
    phase = rng.uniform(0, 2 * np.pi, 2)
    u = np.clip((tr - t_touch) / (t_slide1 - t_touch), 0, 1)
    slide = lo + (hi - lo) * (
        0.5
        + 0.35 * np.sin(2 * np.pi * 0.9 * u + phase[0])
        + 0.15 * np.sin(2 * np.pi * 2.1 * u + phase[1])
    )
    fn = np.where((tr >= t_touch) & (tr <= t_slide1), slide, 0.0)
    ramp = np.clip((tr - t_touch) / 0.15, 0, 1)
    fn = np.where(tr >= t_touch, fn * ramp, fn)
    peak = rng.uniform(*spike)
    dt_spike = tr - t_touch
    fn += np.where((dt_spike >= 0) & (dt_spike < 0.03), peak * np.sin(np.pi * dt_spike / 0.03), 0.0)
    bounce_at = np.sort(rng.uniform(t_slide0 + 0.2 * dur_c, t_slide1 - 0.2 * dur_c, bounces))
    for tb in bounce_at:
        inb = (tr >= tb) & (tr < tb + 0.06)
        fn[inb] = 0.0
        lift = 0.0015 * np.sin(np.pi * (tr[inb] - tb) / 0.06)
        pos[inb] += lift[:, None] * np.interp(tr[inb], [0, 1e9], [1, 1])[:, None] * n0
    # the contact wrench F_e (tool on surface) in {B}: press along the local -n, drag along
    # the motion
    n_loc = np.column_stack([np.interp(s_path, path_t, normal[:, k]) for k in range(3)])
    n_loc /= np.linalg.norm(n_loc, axis=1, keepdims=True)
    vel = np.gradient(pos, tr, axis=0)
    vel -= np.einsum("ij,ij->i", vel, n_loc)[:, None] * n_loc
    sp = np.linalg.norm(vel, axis=1, keepdims=True)
    drag = np.where(sp > 1e-3, vel / np.maximum(sp, 1e-12), 0.0)
    fe_b = -fn[:, None] * n_loc + friction * fn[:, None] * drag
    tcp_force = np.zeros((n, 6))
    tcp_force[:, :3] = -fe_b + rng.normal(0, 0.4, (n, 3))
    tcp_force[:, 3:] = rng.normal(0, 0.02, (n, 3))
    pos += rng.normal(0, 1e-5, pos.shape)  # encoder noise, ~10 µm
    rv = Rotation.from_quat(quat, scalar_first=True).as_rotvec()
    tcp_pose = np.hstack([pos, rv])
    cols = _filler(ts, rng)
    for i in range(6):
        cols[f"actual_TCP_pose_{i}"] = tcp_pose[:, i]
        cols[f"target_TCP_pose_{i}"] = tcp_pose[:, i] + rng.normal(0, 1e-5, n)
        cols[f"actual_TCP_force_{i}"] = tcp_force[:, i]
    if not with_force:
        for i in range(6):
            del cols[f"actual_TCP_force_{i}"]
    return Recording(cols, (t_touch, t_slide1), tcp_pose, tcp_force)


def _filler(ts: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    n = len(ts)
    cols: dict[str, np.ndarray] = {}
    for name in header_names():
        if name == "timestamp":
            cols[name] = ts
        elif "mode" in name or "bits" in name or name == "runtime_state":
            cols[name] = np.full(n, 7.0 if name == "robot_mode" else 2.0)
        elif "temperature" in name:
            cols[name] = 31.0 + 0.01 * np.arange(n) / n
        elif "voltage" in name:
            cols[name] = 48.0 + rng.normal(0, 0.05, n)
        else:
            cols[name] = rng.normal(0, 0.01, n)
    return cols


def table_recording(
    mold_position=(0.5, 0.0, 0.1), yaw: float = 0.0, seed: int = 0, duration: float = 6.0, **kw
) -> Recording:
    """A flat-table stroke in {B} (mold {M} at ``mold_position``, turned ``yaw`` rad)."""
    p_m, _ = table_stroke()
    r = Rotation.from_rotvec([0, 0, yaw])
    p = r.apply(p_m) + np.asarray(mold_position, float)
    t = np.linspace(0.0, duration, len(p))
    # an operator keeps the tool's yaw about the same over a stroke (y along the stroke)
    q = tool_down_quats(np.tile(r.apply([0.0, 1.0, 0.0]), (len(p), 1)))
    normal = np.tile([0.0, 0.0, 1.0], (len(p), 1))
    return recording_from_path(t, p, q, normal, seed=seed, **kw)


def write_record_py(path: Path, rec: Recording) -> Path:
    """The file as UR's record.py writes it: space-separated, recipe order."""
    names = [c for c in header_names() if c in rec.columns]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, delimiter=" ")
        w.writerow(names)
        cols = [rec.columns[c] for c in names]
        for row in zip(*cols, strict=True):
            w.writerow([float(v) for v in row])
    return path


def write_ur_rtde(path: Path, rec: Recording) -> Path:
    """The file as ur_rtde's startFileRecording writes it: comma-separated, its order."""
    names = [c for c in header_names(UR_RTDE_ORDER) if c in rec.columns]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, delimiter=",")
        w.writerow(names)
        cols = [rec.columns[c] for c in names]
        for row in zip(*cols, strict=True):
            w.writerow([float(v) for v in row])
    return path


def flat_table_stl(path: Path, half_x: float = 0.22, half_y: float = 0.30, n: int = 12) -> Path:
    """A flat table top in {M} (z = 0), an open sheet of ``2 (n-1)^2`` triangles."""
    xs = np.linspace(-half_x, half_x, n)
    ys = np.linspace(-half_y, half_y, n)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n * n)])
    idx = np.arange(n * n).reshape(n, n)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.Trimesh(v, f, process=False)))
    return path
