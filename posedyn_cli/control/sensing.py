"""Wrenches the controllers read, derived from the two sensor readings (eqs. 2 and 7).

Sign convention: see :mod:`posedyn_cli.interfaces.robot`. Both readings are the external
wrench on the parts below the sensor, in the sensor's frame about its origin; S_in, {F}
and {E} share the tool orientation and sit on the tool axis at the offsets of
:class:`~posedyn_cli.interfaces.robot.ToolGeometry`.

* The operator's wrench is ``S_in − S_out`` once both are moved to the same point and
  frame: S_in sees operator + contact, S_out sees contact only.
* The contact force ``F_e`` (the tool's action on the mold, eq. 7) is ``−S_out``; its z_E
  component is positive when the tool presses on the surface.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from posedyn_cli.control.kernels import (
    TIP_CONTACT,
    TIP_OPERATOR_B,
    TIP_OPERATOR_E,
    tip_wrenches_kernel,
)
from posedyn_cli.geometry.quaternion import rotation_matrix
from posedyn_cli.interfaces.robot import RobotState, ToolGeometry


def _tool_wrench(wrench: np.ndarray, origin: float, tip: float) -> list[float]:
    """A reading moved from its sensor origin to the tip (eqs. 2/7), in tool axes.

    The sensor origin sits at ``origin − tip`` along the tool z axis from the tip, so in
    tool axes the lever is ``[0, 0, d]`` and ``τ_tip = τ + [0, 0, d] × f``; written out in
    plain floats (no ``np.cross``: this runs every control period).
    """
    d = origin - tip
    f0, f1, f2, t0, t1, t2 = np.asarray(wrench, float).tolist()
    return [f0, f1, f2, t0 - d * f1, t1 + d * f0, t2]


def _about_tip(
    wrench: np.ndarray, origin: float, tip: float, rotation: np.ndarray | None
) -> np.ndarray:
    """Move a reading from its sensor origin to the tip and rotate it by ``rotation``."""
    tool = _tool_wrench(wrench, origin, tip)
    if rotation is None:
        return np.array(tool)
    # one batched matrix-vector product: the same BLAS gemv (and rounding) per 3-vector as
    # ``rotation @ v`` for the force and the torque
    return (rotation @ np.array(tool).reshape(2, 3, 1)).reshape(6)


def operator_wrench(state: RobotState, tool: ToolGeometry, frame: str = "B") -> np.ndarray:
    """The operator's wrench ``S_in − S_out`` about the tool tip {E}.

    Parameters
    ----------
    state : RobotState
        The reading.
    tool : ToolGeometry
        Sensor and tip offsets along the flange z axis.
    frame : {"B", "E"}
        Express the result in base axes ({B}) or tool axes ({E}).

    Returns
    -------
    ndarray, shape (6,)
        ``[f, τ]``, N and N·m: the push of the hand on the tool (a hand pulling along +x_B
        gives ``f_x > 0`` in frame ``"B"``).
    """
    if frame not in ("B", "E"):
        raise ValueError(f"frame must be 'B' or 'E', got {frame!r}")
    w_in = _tool_wrench(state.wrench_inner, tool.inner_sensor, tool.tip)
    w_out = _tool_wrench(state.wrench_outer, tool.outer_sensor, tool.tip)
    if frame == "B":
        w_in, w_out = _rotated_pair(rotation_matrix(state.quaternion), w_in, w_out)
    return _difference(w_in, w_out)


def tip_wrenches(state: RobotState, tool: ToolGeometry) -> TipWrenches:
    """The wrenches the control loop reads each period, from one pass over the readings.

    The same values as :func:`contact_wrench`, ``operator_wrench(state, tool, "B")`` and
    ``operator_wrench(state, tool, "E")``, computed once in one compiled call
    (:func:`~posedyn_cli.control.kernels.tip_wrenches_kernel`, the same rounding).
    """
    out = tip_wrenches_kernel(
        np.ascontiguousarray(state.wrench_inner, dtype=float),
        np.ascontiguousarray(state.wrench_outer, dtype=float),
        np.ascontiguousarray(state.quaternion, dtype=float),
        float(tool.inner_sensor - tool.tip),
        float(tool.outer_sensor - tool.tip),
    )
    return TipWrenches(out[TIP_CONTACT], out[TIP_OPERATOR_B], out[TIP_OPERATOR_E])


class TipWrenches(NamedTuple):
    """The result of :func:`tip_wrenches` (each ndarray, shape (6,), ``[f, τ]`` about the tip)."""

    contact: np.ndarray
    """``F_e`` in {E} (:func:`contact_wrench`)."""
    operator_b: np.ndarray
    """The operator's wrench in {B} axes."""
    operator_e: np.ndarray
    """The operator's wrench in {E} axes."""


def _rotated_pair(
    rotation: np.ndarray, w_in: list[float], w_out: list[float]
) -> tuple[list[float], list[float]]:
    """Both tool-axes wrenches rotated by ``rotation``, force and torque each on its own.

    Each reading is rotated, then the two are subtracted by the caller (``R a − R b``, not
    ``R (a − b)``): four 3-vectors in one batched matrix-vector product, the same BLAS gemv
    (and rounding) per vector as ``rotation @ v``.
    """
    rot = (rotation @ np.array([w_in, w_out]).reshape(4, 3, 1)).reshape(2, 6).tolist()
    return rot[0], rot[1]


def _difference(a: list[float], b: list[float]) -> np.ndarray:
    """``a − b`` of two 6-vectors of floats."""
    return np.array([x - y for x, y in zip(a, b, strict=True)])


def inner_wrench(state: RobotState, tool: ToolGeometry, frame: str = "B") -> np.ndarray:
    """The S_in reading alone about the tool tip (operator + contact), in {B} or {E} axes."""
    if frame not in ("B", "E"):
        raise ValueError(f"frame must be 'B' or 'E', got {frame!r}")
    rot = rotation_matrix(state.quaternion) if frame == "B" else None
    return _about_tip(state.wrench_inner, tool.inner_sensor, tool.tip, rot)


def contact_wrench(state: RobotState, tool: ToolGeometry) -> np.ndarray:
    """The contact wrench ``F_e`` of eq. 7 in {E} about the tip: ``−S_out`` moved to {E}.

    ``F_e[2] > 0`` when the tool presses on the surface along +z_E.
    """
    return np.array([-v for v in _tool_wrench(state.wrench_outer, tool.outer_sensor, tool.tip)])
