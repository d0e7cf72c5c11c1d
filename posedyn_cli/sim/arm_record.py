"""What a viewer needs to draw the simulated arm and hand, taken from the MuJoCo model.

:func:`arm_model` describes the arm's bodies and primitive shapes as a
:class:`~posedyn_cli.geometry.arm.ArmModel` (the mold and the world are left out);
:class:`ArmRecorder` samples, once per control period, the joint values (columns ``q_<joint>``,
rad or m), the handle's grip point C0 (``grip_x grip_y grip_z``, {B}, m), whether the
operator's hand holds the handle (``hand_holds``, 1 or 0) and where it holds C0 (``hand_x
hand_y hand_z``, {B}, m: the hand's target; C0 itself while the hand is off).
``reproduce`` stores both in ``run.parquet`` (docs/file-contracts.md).
"""

from __future__ import annotations

import mujoco
import numpy as np

from posedyn_cli.geometry.arm import ArmBody, ArmGeom, ArmModel
from posedyn_cli.io.run_dir import GRIP_COLUMNS, HAND_COLUMNS, HOLDS_COLUMN
from posedyn_cli.sim.operator import Grip

_SHAPES = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
}
_JOINTS = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}
#: The root body of the arm in the cell's model.
ARM_ROOT = "base"


def _name(m: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(m, kind, i) or f"{i}"


def _arm_bodies(m: mujoco.MjModel) -> list[int]:
    """The root body and its subtree, parents first (MuJoCo numbers them so)."""
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ARM_ROOT)
    if root < 0:
        raise ValueError(f"the model has no body {ARM_ROOT!r}")
    out = [root]
    for b in range(root + 1, m.nbody):
        if int(m.body_parentid[b]) in out:
            out.append(b)
    return out


def arm_model(m: mujoco.MjModel) -> ArmModel:
    """The arm's bodies and shapes (capsules, cylinders, spheres) of a compiled model.

    Raises
    ------
    ValueError
        If the model has no arm root body, a body has more than one joint, or a joint's
        reference position is not zero.
    """
    ids = _arm_bodies(m)
    index = {b: i for i, b in enumerate(ids)}
    bodies = []
    for b in ids:
        parent = index.get(int(m.body_parentid[b]), -1)
        n_j = int(m.body_jntnum[b])
        if n_j > 1:
            raise ValueError(f"body {_name(m, mujoco.mjtObj.mjOBJ_BODY, b)!r} has {n_j} joints")
        joint = axis = anchor = column = None
        if n_j == 1:
            j = int(m.body_jntadr[b])
            if int(m.jnt_type[j]) not in _JOINTS or m.qpos0[m.jnt_qposadr[j]] != 0.0:
                raise ValueError(
                    f"joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r}: only "
                    "hinge/slide joints with a zero reference are drawn"
                )
            joint = _JOINTS[int(m.jnt_type[j])]
            axis, anchor = tuple(m.jnt_axis[j].tolist()), tuple(m.jnt_pos[j].tolist())
            column = f"q_{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)}"
        bodies.append(
            ArmBody(
                _name(m, mujoco.mjtObj.mjOBJ_BODY, b),
                parent,
                tuple(m.body_pos[b].tolist()),
                tuple(m.body_quat[b].tolist()),
                joint,
                axis or (0.0, 0.0, 1.0),
                anchor or (0.0, 0.0, 0.0),
                column,
            )
        )
    geoms = []
    for g in range(m.ngeom):
        body, shape = int(m.geom_bodyid[g]), _SHAPES.get(int(m.geom_type[g]))
        if body not in index or shape is None:
            continue
        size = m.geom_size[g]
        geoms.append(
            ArmGeom(
                index[body],
                shape,
                float(size[0]),
                0.0 if shape == "sphere" else float(size[1]),
                tuple(m.geom_pos[g].tolist()),
                tuple(m.geom_quat[g].tolist()),
                tuple(m.geom_rgba[g].tolist()),
            )
        )
    return ArmModel(tuple(bodies), tuple(geoms))


class ArmRecorder:
    """Sample the joint values, the grip point and the hand once per control period.

    Parameters
    ----------
    m : mujoco.MjModel
        The cell's model (with a site ``grip``).
    hand : Grip or None
        The operator's hand (its last target is where it holds the grip point).
    """

    def __init__(self, m: mujoco.MjModel, hand: Grip | None) -> None:
        self.model = arm_model(m)
        ids = _arm_bodies(m)
        self._qadr = np.array(
            [int(m.jnt_qposadr[int(m.body_jntadr[b])]) for b in ids if int(m.body_jntnum[b]) == 1],
            dtype=np.int64,
        )
        self._grip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grip")
        if self._grip < 0:
            raise ValueError("the model has no site 'grip'")
        self._hand = hand
        nq = len(self._qadr)
        # the joints' qpos entries as a slice where they are contiguous (a view, no gather)
        first = int(self._qadr[0]) if nq else 0
        contiguous = nq > 0 and np.array_equal(self._qadr, np.arange(first, first + nq))
        self._qsel: slice | np.ndarray = slice(first, first + nq) if contiguous else self._qadr
        self._nq = nq
        self._rows = np.empty((256, nq + 7))  # grown by doubling; _n rows in use
        self._n = 0

    def record(self, d: mujoco.MjData) -> None:
        """Append the current sample."""
        if self._n == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        row = self._rows[self._n]
        nq = self._nq
        tg = None if self._hand is None else self._hand.last_target
        grip = d.site_xpos[self._grip]
        holds = tg is not None and tg.engaged and tg.position is not None
        row[:nq] = d.qpos[self._qsel]
        row[nq : nq + 3] = grip
        row[nq + 3 : nq + 6] = tg.position if holds and tg is not None else grip
        row[nq + 6] = float(holds)
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def columns(self) -> dict[str, np.ndarray]:
        """The recorded columns, one value per sample."""
        names = [*self.model.columns, *GRIP_COLUMNS, *HAND_COLUMNS, HOLDS_COLUMN]
        a = self._rows[: self._n]
        out = {n: a[:, i].copy() for i, n in enumerate(names)}
        out[HOLDS_COLUMN] = out[HOLDS_COLUMN].astype(np.int64)
        return out
