"""``register``: the mold's pose in {B} from a recording's contact samples and the STL.

The contact samples (normal force ``fz`` of F_e at least ``contact_force``; every sample
if the demo has no wrench) are fitted to the mesh by
:func:`posedyn_cli.geometry.registration.register_mold`: their positions, and the contact
force's direction as the evidence of the surface normal (a press pins the tilt by it). A
fit whose RMS residual is over ``max_residual`` is refused: the recording does not lie on
this mold (another STL, the TCP not at the tip, a tool offset missing, millimetres). The
result is written as a small JSON file (``mold-pose/1``) that ``reproduce --mold-pose``
and ``init-pipeline`` read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.mold import MoldSurface
from posedyn_cli.geometry.quaternion import matrix_from_quat
from posedyn_cli.geometry.registration import (
    ForceEvidence,
    Registration,
    path_evidence,
    register_mold,
)
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.workspace import parse_pose

MOLD_POSE_SCHEMA = "mold-pose/1"
#: Fewest contact samples a registration uses.
MIN_POINTS = 20
#: Standard deviations beyond which the pose is reported as poorly pinned (m, rad).
WEAK_POSITION = 1e-3
WEAK_ROTATION = np.deg2rad(0.5)


@dataclass(frozen=True)
class RegisterResult:
    """The registration, the samples used and the warnings."""

    registration: Registration
    stl: Path
    sha256: str
    warnings: tuple[str, ...]

    def lines(self) -> list[str]:
        """The result as the command prints it."""
        r = self.registration
        p = ", ".join(f"{v:.5f}" for v in r.position)
        rv = ", ".join(f"{v:.6f}" for v in r.rotation)
        out = [
            f"mold pose in {{B}}: position [{p}] m, rotation vector [{rv}] rad "
            f"({np.rad2deg(np.linalg.norm(r.rotation)):.3f} deg)",
            f"residual: RMS {r.rms * 1e3:.3f} mm, max {r.max_abs * 1e3:.3f} mm over "
            f"{r.n_points} contact samples; pinned to {r.sd_position * 1e3:.3f} mm and "
            f"{np.rad2deg(r.sd_rotation):.3f} deg (1 sd)",
        ]
        if r.unconstrained:
            out.append(
                "not constrained by the points (kept at the start): " + ", ".join(r.unconstrained)
            )
        return out


def contact_samples(
    path: str | Path, contact_force: float = 3.0
) -> tuple[np.ndarray, ForceEvidence | None]:
    """The contact samples' tool-tip positions ({B}) and their forces' evidence of the normal.

    The evidence (:func:`~posedyn_cli.geometry.registration.path_evidence`) is None when
    the demo has no wrench (then every sample counts as a contact sample). Samples that
    read a contact force while moving along its line (the end of the approach, a retreat)
    are not on the surface yet and are left out.
    """
    tr = read_trajectory(path)
    if not tr.has_wrench:
        return tr.positions, None
    if tr.wrench_frame not in ("E", None):
        raise DataError(
            f"the wrench is in {{{tr.wrench_frame}}}, expected the contact wrench "
            "in {E} (import-rtde writes it so)",
            path,
        )
    contact = tr.wrench[:, 2] >= contact_force
    force_b = np.einsum("nij,nj->ni", matrix_from_quat(tr.quaternions), tr.wrench[:, :3])
    evidence = path_evidence(tr.t, tr.positions, force_b, contact)
    keep = evidence.on_surface
    return tr.positions[contact][keep], evidence.subset(keep)


@writes_outputs("output")
def run_register(
    demo: str | Path,
    stl: str | Path,
    output: str | Path | None = None,
    guess: np.ndarray | None = None,
    contact_force: float = 3.0,
    max_residual: float = 2e-3,
    offset: float = 0.0,
) -> RegisterResult:
    """Register the mold to the demo's contact samples; write the pose if ``output``.

    Raises
    ------
    DataError
        If the demo or the STL cannot be read, has fewer than ``MIN_POINTS`` contact
        samples, or the fit's RMS residual is over ``max_residual``.
    """
    if not max_residual > 0:
        raise ConfigError(f"--max-residual: expected a positive distance in m, got {max_residual}")
    if output is not None:
        check_output_file(output, (demo, stl))
    pts, evidence = contact_samples(demo, contact_force)
    if len(pts) < MIN_POINTS:
        raise DataError(
            f"{len(pts)} contact samples (normal force >= {contact_force:g} N), "
            f"expected at least {MIN_POINTS} to register the mold",
            demo,
        )
    mold = MoldSurface.from_stl(stl)
    reg = register_mold(mold, pts, guess=guess, offset=offset, evidence=evidence)
    if not reg.rms <= max_residual:
        raise DataError(
            f"the contact samples do not fit the mold {Path(stl).name}: RMS "
            f"residual {reg.rms * 1e3:.2f} mm (max {reg.max_abs * 1e3:.1f} mm), "
            f"accepted up to {max_residual * 1e3:g} mm (another mold, the TCP not "
            "at the tip, or a missing --tool-offset?)",
            demo,
        )
    warnings = []
    flat = _is_flat_where_touched(mold, pts, reg)
    if reg.sd_position > WEAK_POSITION or reg.sd_rotation > WEAK_ROTATION:
        why = (
            "on a plane the points pin only the height and the tilt"
            if flat
            else "a short path over a gently curved surface leaves it sliding"
        )
        warnings.append(
            f"the contact path pins the mold pose only to "
            f"{reg.sd_position * 1e3:.1f} mm / {np.rad2deg(reg.sd_rotation):.2f} deg "
            f"(1 sd): {why}; record a sweep over the mold for the registration"
        )
    if reg.unconstrained:
        warnings.append(
            f"the evidence leaves {', '.join(reg.unconstrained)} free "
            f"({'a plane' if flat else 'a symmetric surface where touched'}): they were kept "
            "at the start (level, the footprint centred under the points, or --guess)"
        )
    res = RegisterResult(reg, Path(stl), mold.sha256 or "", tuple(warnings))
    if output is not None:
        doc = {
            "schema": MOLD_POSE_SCHEMA,
            "stl": str(Path(stl)),
            "stl_sha256": mold.sha256,
            "position": reg.position.tolist(),
            "rotation": reg.rotation.tolist(),
            "rms_m": reg.rms,
            "max_abs_m": reg.max_abs,
            "n_points": reg.n_points,
            "sd_position_m": reg.sd_position,
            "sd_rotation_rad": reg.sd_rotation,
            "unconstrained": list(reg.unconstrained),
            "demo": str(demo),
        }
        with atomic_path(output) as tmp:
            tmp.write_text(json.dumps(doc, indent=2) + "\n")
    return res


def _is_flat_where_touched(mold: MoldSurface, pts: np.ndarray, reg: Registration) -> bool:
    """Whether the mesh's normals where the points touch it agree within 1 degree."""
    q = mold.nearest((pts - reg.position) @ reg.matrix)
    mean = q.normal.mean(axis=0)
    mean /= np.linalg.norm(mean)
    return bool(np.min(q.normal @ mean) >= np.cos(np.deg2rad(1.0)))


def read_mold_pose(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(position, rotation vector)`` from a ``mold-pose/1`` file or ``x,y,z[,rx,ry,rz]``.

    Every number must lie in its range of :data:`posedyn_cli.workspace.POSE_RANGES` (a
    point near the UR5e, a rotation vector of at most pi rad), the file's as the text's.

    Raises
    ------
    ConfigError
        If the text is neither a readable pose file nor 3 or 6 numbers in range.
    """
    text = str(path)
    p = Path(text)
    if not p.is_file():
        try:
            pos, rot = parse_pose(text)
        except ValueError as exc:
            raise ConfigError(f"mold pose: {exc}") from None
        return np.asarray(pos, float), np.asarray(rot, float)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not a {MOLD_POSE_SCHEMA} file (not JSON: {exc})", p) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", p) from None
    if not isinstance(doc, dict):
        raise ConfigError(
            f"not a {MOLD_POSE_SCHEMA} file (a JSON {type(doc).__name__}, expected an object)", p
        )
    if doc.get("schema") != MOLD_POSE_SCHEMA:
        raise ConfigError(f"not a {MOLD_POSE_SCHEMA} file (schema {doc.get('schema')!r})", p)
    values = []
    for key in ("position", "rotation"):
        v = doc.get(key)
        if not (
            isinstance(v, list)
            and len(v) == 3
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        ):
            raise ConfigError(
                f"{MOLD_POSE_SCHEMA} key {key!r} is {v!r}, expected a list of 3 numbers", p
            )
        values += v
    try:
        pos, rot = parse_pose(",".join(str(x) for x in values))
    except ValueError as exc:
        raise ConfigError(f"mold pose: {exc}", p) from None
    return np.asarray(pos, float), np.asarray(rot, float)
