"""Registration knows what the data pins: a level table registers level from any recording.

Teach-mode recordings of a press at one spot lie within millimetres: their points fit any
tilt (the arm's compliance under a growing force and the approach's last samples make one
up), while the contact force points along the normal. On a level table (at 3 cm, the
mold frame level in {B}) a press, a straight stroke with friction and a zig-zag sweep must
each register within 0.5°; the free directions (x, y, yaw on a plane) stay at the start.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from ur_recordings import flat_table_stl, recording_from_path, tool_down_quats, write_record_py

from posedyn_cli.cli import cli
from posedyn_cli.geometry.mold import MoldSurface
from posedyn_cli.geometry.registration import (
    force_evidence,
    path_evidence,
    register_mold,
)

TABLE_AT = np.array([0.5, 0.1, 0.03])  # the table's origin in {B}; level
FRICTION = 0.3


def _table() -> MoldSurface:
    xs = np.linspace(-0.3, 0.3, 7)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    idx = np.arange(gx.size).reshape(gx.shape)
    a, b, c, d = (
        idx[:-1, :-1].ravel(),
        idx[1:, :-1].ravel(),
        idx[1:, 1:].ravel(),
        idx[:-1, 1:].ravel(),
    )
    return MoldSurface(v, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])]))


def _forces(fn: np.ndarray, motion: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The tool's action on a level table in {B}: press down, drag along the (true) motion
    by Coulomb friction, sensor noise."""
    speed = np.linalg.norm(motion, axis=1, keepdims=True)
    drag = np.where(speed > 0, motion / np.maximum(speed, 1e-300), 0.0)
    f = -fn[:, None] * np.array([0.0, 0.0, 1.0]) + FRICTION * fn[:, None] * drag
    return f + rng.normal(0.0, 0.5, f.shape)


def _tilt_deg(reg) -> float:
    return float(np.degrees(np.arccos(np.clip(reg.matrix[2, 2], -1.0, 1.0))))


def _press(rng: np.random.Generator):
    """A press at one spot: the last 3 cm of the approach at 25 mm/s with a dynamic 3-8 N
    reading, then 3 s of pressing 20 -> 150 N while the hand drifts 5 mm (1.7 mm/s), the
    arm yielding 3 um/N under the load; 500 Hz, 10 um encoder noise."""
    n_app, n = 60, 1500
    dt = 0.002
    z_app = np.linspace(0.03, 0.0, n_app, endpoint=False)
    fn = np.linspace(20.0, 150.0, n)
    s = np.linspace(0.0, 5e-3, n)
    true = np.vstack(
        [
            np.column_stack([np.zeros(n_app), np.zeros(n_app), z_app]),
            np.column_stack([s, 0.3 * s, -3e-6 * fn]),
        ]
    )
    t = dt * np.arange(len(true))
    motion = np.gradient(true, t, axis=0)
    forces = np.vstack(
        [rng.normal(0.0, 1.0, (n_app, 3)) + [0.0, 0.0, -5.0], _forces(fn, motion[n_app:], rng)]
    )
    return t, true + TABLE_AT + rng.normal(0.0, 1e-5, true.shape), forces


def _path(xy: np.ndarray, rng: np.random.Generator, speed: float = 0.05):
    """A slide along ``xy`` at ``speed`` with a 30 +- 10 N force, the arm yielding 10 um/N;
    20 um of noise on the positions."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg)]) / speed
    fn = 30.0 + 10.0 * np.sin(t)
    true = np.column_stack([xy, -1e-5 * fn])
    forces = _forces(fn, np.gradient(true, t, axis=0), rng)
    return t, true + TABLE_AT + rng.normal(0.0, 2e-5, true.shape), forces


def _stroke(rng: np.random.Generator):
    return _path(np.column_stack([np.linspace(-0.075, 0.075, 600), np.zeros(600)]), rng)


def _zigzag(rng: np.random.Generator):
    u = np.linspace(0.0, 1.0, 1500)
    return _path(np.column_stack([0.1 * np.sin(2 * np.pi * 3 * u), -0.05 + 0.1 * u]), rng)


CASES = {"press": _press, "stroke": _stroke, "zig-zag": _zigzag}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_level_table_registers_level(case: str) -> None:
    rng = np.random.default_rng(11)
    t, pts, forces = CASES[case](rng)
    ev = path_evidence(t, pts, forces)
    keep = ev.on_surface  # as posedyn register: the approach's samples are left out
    reg = register_mold(_table(), pts[keep], evidence=ev.subset(keep))
    assert _tilt_deg(reg) < 0.5, _tilt_deg(reg)
    assert abs(reg.position[2] - TABLE_AT[2]) < 1e-3, reg.position
    # a plane pins neither x, y nor the yaw: kept at the (level) start
    assert {"x", "y", "rz"} <= set(reg.unconstrained)
    if case == "press":
        # the slope along the drift is the arm yielding under the growing force as much
        # as a tilt: it is reported free and the prior (level) keeps it
        assert set(reg.unconstrained) & {"rx", "ry"}
        assert reg.compliance == pytest.approx(3e-6, rel=0.3)
    else:
        assert not {"rx", "ry"} & set(reg.unconstrained)


def test_a_press_without_its_forces_tilts_the_table() -> None:
    # the failure the forces fix: the points alone fit the arm's yield as a slope
    _, pts, _ = _press(np.random.default_rng(11))
    assert _tilt_deg(register_mold(_table(), pts)) > 2.0


def test_friction_is_not_taken_for_a_tilt() -> None:
    t, pts, forces = _stroke(np.random.default_rng(12))
    ev = path_evidence(t, pts, forces)
    assert ev.sliding.mean() > 0.9  # the stroke slides; its force leans by atan(0.3)
    mean = -ev.force.mean(axis=0)
    assert np.degrees(np.arccos(mean[2] / np.linalg.norm(mean))) > 15.0
    # the plane of force and motion holds the true normal z: the residual is noise
    c = np.cross(ev.force, ev.motion)
    assert abs(float(np.mean(c[:, 2] / np.linalg.norm(c, axis=1)))) < 2e-3
    # the press drifts, so it slides too; the approach moves along the force's line and is
    # neither still nor sliding: it gives no evidence of the normal
    t, pts, forces = _press(np.random.default_rng(12))
    ev = path_evidence(t, pts, forces)
    assert ev.sliding[60:].mean() > 0.95 and not ev.on_surface[:50].any()


def test_force_evidence_refuses_a_zero_force() -> None:
    with pytest.raises(ValueError, match="zero"):
        force_evidence(np.zeros((2, 3)))


def test_register_a_press_recording_on_a_level_table(tmp_path) -> None:
    """End to end: a teach-mode press recording, imported, registers level, and the text
    speaks of a plane."""
    n = 300
    s = np.linspace(0.0, 1.0, n)
    # the hand drifts 4 mm over the 3 s press
    path_p = np.column_stack([0.5 + 0.004 * s, 0.1 + 0.001 * s, np.full(n, 0.03)])
    tangent = np.tile([1.0, 0.25, 0.0], (n, 1))
    path_q = tool_down_quats(tangent / np.linalg.norm(tangent, axis=1, keepdims=True))
    rec = recording_from_path(
        np.linspace(0.0, 3.0, n), path_p, path_q, np.tile([0.0, 0.0, 1.0], (n, 1)), seed=5
    )
    src = write_record_py(tmp_path / "press.txt", rec)
    demo = tmp_path / "press.parquet"
    args = ["import-rtde", str(src), "-o", str(demo), "--contact-only", "--accept", "press"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    table = flat_table_stl(tmp_path / "table.stl")
    res = CliRunner().invoke(cli, ["register", str(demo), "--mold", str(table)])
    assert res.exit_code == 0, res.output
    assert "curved" not in res.output and "a plane" in res.stderr, res.output
    vec = [float(v) for v in res.output.split("rotation vector [")[1].split("]")[0].split(",")]
    tilt = np.degrees(np.hypot(vec[0], vec[1]))  # a level start: rx, ry are the tilt
    assert tilt < 0.5, res.output
