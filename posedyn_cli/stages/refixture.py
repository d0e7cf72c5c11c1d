"""A re-fixtured mold in ``reproduce``: the taught task moved with the mold frame {M}.

The pipeline's ``[mold]`` (``position``, ``rotation``) is where the mold stood for the
demonstrations; ``reproduce --mold-pose`` gives where it stands now (a ``mold-pose/1``
file from ``posedyn register``, or ``x,y,z[,rx,ry,rz]`` in m and rad). The cell's mold is
placed at the new pose, the planner is wrapped in
:class:`~posedyn_cli.learning.refixture.MovedMoldPlanner` and demo 2 (the metrics'
reference and the start pose) is moved by the same ``T = T_new ∘ T_demo⁻¹``.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.geometry.rigid import RigidTransform, refixture_transform
from posedyn_cli.io.trajectory import (
    POSITION_COLUMNS,
    QUATERNION_COLUMNS,
    WRENCH_COLUMNS,
    Trajectory,
)
from posedyn_cli.stages.register import read_mold_pose

#: A mold pose: position (m) and rotation vector (rad), as plain tuples (picklable).
MoldPose = tuple[tuple[float, float, float], tuple[float, float, float]]


def parse_mold_pose(text: str | Path) -> MoldPose:
    """A ``--mold-pose`` value: a ``mold-pose/1`` file or ``x,y,z[,rx,ry,rz]``.

    Raises
    ------
    ConfigError
        If it is neither, or a number is out of its range (a point near the UR5e, a
        rotation vector of at most pi rad; see
        :func:`posedyn_cli.stages.register.read_mold_pose`).
    """
    try:
        pos, rot = read_mold_pose(str(text))
    except ConfigError as exc:
        raise ConfigError(f"--mold-pose: {exc}") from None
    return (tuple(float(v) for v in pos), tuple(float(v) for v in rot))  # type: ignore[return-value]


def check_pose_mold(text: str | Path, stl: Path) -> None:
    """Refuse a ``mold-pose/1`` file registered for another STL than the pipeline's mold.

    Raises
    ------
    ConfigError
        If it is not a ``mold-pose/1`` file.
    DataError
        If the file names an ``stl_sha256`` that is not ``stl``'s.
    """
    path = Path(str(text))
    if not path.is_file():
        return
    read_mold_pose(path)  # a readable mold-pose/1 file (ConfigError otherwise)
    sha = json.loads(path.read_text(encoding="utf-8")).get("stl_sha256")
    if (
        isinstance(sha, str)
        and sha
        and stl.is_file()
        and sha != hashlib.sha256(stl.read_bytes()).hexdigest()
    ):
        raise DataError(
            f"the mold pose was registered for another mold (sha256 {sha[:12]}…) "
            f"than the pipeline's {stl.name}",
            path,
        )


def mold_move(pipeline: PipelineFile, pose: MoldPose | None) -> RigidTransform | None:
    """``T_new ∘ T_demo⁻¹`` from the pipeline's ``[mold]`` to ``pose``; None without one."""
    if pose is None:
        return None
    return refixture_transform(section(pipeline, "mold", MoldConfig).pose, pose)


def moved_demo(demo: Trajectory, move: RigidTransform) -> Trajectory:
    """Demo 2 moved with the mold: poses by ``move``; a wrench in {E} unchanged, in {B} turned."""
    data = demo.data.copy()
    data[list(POSITION_COLUMNS)] = move.points(demo.positions)
    data[list(QUATERNION_COLUMNS)] = move.orientations(demo.quaternions)
    if demo.has_wrench and demo.wrench_frame == "B":
        w = demo.wrench
        data[list(WRENCH_COLUMNS)] = np.c_[w[:, :3] @ move.rotation.T, w[:, 3:] @ move.rotation.T]
    return Trajectory(data, demo.kind, dict(demo.meta), dict(demo.fields))


def mold_pose_facts(pipeline: PipelineFile, pose: MoldPose, move: RigidTransform) -> dict[str, Any]:
    """What ``metrics.json`` records of a re-fixtured run (``extra.mold_pose``)."""
    taught = section(pipeline, "mold", MoldConfig)
    angle = 2.0 * math.atan2(
        float(np.linalg.norm(move.quaternion[1:])), abs(float(move.quaternion[0]))
    )
    return {
        "taught_position_m": list(taught.position),
        "taught_rotation_rad": list(taught.rotation),
        "position_m": list(pose[0]),
        "rotation_rad": list(pose[1]),
        "move_translation_m": move.translation.tolist(),
        "move_angle_deg": math.degrees(angle),
    }
