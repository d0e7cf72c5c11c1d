"""What a demonstration is, from its motion and its contact force: stroke, press, free, payload.

The pose DS learns a stroke: the tool moving *along* a surface while it presses on it. A
recording may be something else, and ``import-rtde``, ``import-table``, ``fit`` and
``init-pipeline`` say which (one line) and go on only with a stroke unless told otherwise
(``--accept KIND``). The kinds:

``stroke``
    In contact (normal force ``fz`` of F_e in {E} at least the contact force) over at
    least :data:`MIN_CONTACT_SAMPLES` samples, the contact trace spans at least
    :data:`MIN_STROKE` along the surface. A free-space approach and retreat around it are
    part of a stroke (the contact span is what counts).
``press``
    In contact against a surface, but the trace spans less than :data:`MIN_STROKE` along
    it: a press at one spot, nothing for the DS to follow.
``free``
    Free-space motion: no sustained contact force, or a force that lies *along* the motion
    (the operator's hand pushing the tool through free space) rather than against a
    surface the tool slides on.
``payload``
    No contact, and a steady ``fz`` of the wrong sign (at most −:data:`PAYLOAD_FORCE` on
    most samples): a carried weight pulling on the tool.

The force's direction against the motion tells a surface from a hand. In contact with a
surface the force is along its normal (tilted by friction, ``atan(mu)``: 11° at mu = 0.2)
and the motion is tangent to it, so the tool moves *across* the force's line; a hand
pushing in free space moves the tool *along* it. The contact trace is decimated to points
:data:`STEP` apart (the samples' jitter does not add up), and each step is split into its
part along the force's line at that sample (the force of F_e turned into {B}) and the part
across it. The trace's span along the surface is its extent along its principal direction
in the plane normal to the mean contact force (the surface's tangent plane), the measure
``mold --from-recording`` uses for "a press at one spot".

Frames and units: positions in {B}, m; orientations unit ``(w, x, y, z)`` of {E} in {B};
forces of F_e (the tool's action on the surface, ``fz > 0`` pressing) in {E}, N; times s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from posedyn_cli.geometry.quaternion import quat_rotate
from posedyn_cli.io.trajectory import Trajectory

#: The kinds, the one the DS learns first.
KINDS = ("stroke", "press", "free", "payload")
#: Fewest contact samples that make a contact (``register`` and ``mold`` use as many).
MIN_CONTACT_SAMPLES = 20
#: Shortest span along the surface of a stroke, m: the real UR presses of issue 19 wandered
#: 3-19 mm along the table; a stroke covers centimetres (``mold --from-recording``'s
#: ``MIN_SPAN``, the same number).
MIN_STROKE = 0.03
#: A loaded tool travelling at least this far along the force's line, and farther than
#: across it, is pushed through free space, m (a compliant tip sinks millimetres).
MIN_PUSH = 0.03
#: A steady pull of at least this (fz <= -PAYLOAD_FORCE on most samples) is a payload, N.
PAYLOAD_FORCE = 2.0
#: Spacing of the trace's points the steps are measured between, m.
STEP = 0.002
#: A step longer than this between consecutive contact points is a jump between two
#: contacts (a lift-off and a touch-down elsewhere), left out, m.
MAX_STEP = 0.01


@dataclass(frozen=True)
class RecordingKind:
    """The kind of a recording and the figures it was told from.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    samples, contact_samples : int
        Samples of the recording; samples with ``fz >= contact_force``.
    contact_force : float
        The contact threshold, N.
    fz_range : tuple of 2 floats
        Smallest and largest ``fz`` of F_e in {E}, N.
    contact_fz : tuple of 2 floats or None
        Smallest and largest ``fz`` in contact, N (None without contact).
    span : float
        Extent of the contact trace along the surface, m (0 without contact).
    along, across : float
        Contact path length along the force's line and across it, m.
    approach, retreat : float
        Path length of the tip before the first and after the last contact sample, m.
    fz_median : float
        Median ``fz`` of the recording, N.
    """

    kind: str
    samples: int
    contact_samples: int
    contact_force: float
    fz_range: tuple[float, float]
    contact_fz: tuple[float, float] | None
    span: float
    along: float
    across: float
    approach: float
    retreat: float
    fz_median: float

    @property
    def is_stroke(self) -> bool:
        """Whether the DS can learn it as it is."""
        return self.kind == "stroke"

    def describe(self) -> str:
        """What the recording is, in words, with the figures that say so."""
        if self.kind == "stroke":
            lo, hi = self.contact_fz or (0.0, 0.0)
            text = (
                f"a stroke along a surface ({self.span * 1e3:.0f} mm along it in contact, "
                f"fz {lo:.1f} to {hi:.1f} N"
            )
            around = [
                f"{name} {d * 1e3:.0f} mm"
                for name, d in (("approach", self.approach), ("retreat", self.retreat))
                if d >= MIN_STROKE
            ]
            return text + (f"; free-space {' and '.join(around)}" if around else "") + ")"
        if self.kind == "press":
            return f"a press at one spot ({self.span * 1e3:.0f} mm along the surface)"
        if self.kind == "payload":
            return (
                f"a payload (a steady fz of {self.fz_median:.1f} N, of the wrong sign: a "
                "carried weight pulling on the tool, no contact)"
            )
        if self.contact_samples >= MIN_CONTACT_SAMPLES:
            lo, hi = self.contact_fz or (0.0, 0.0)
            return (
                f"free-space motion pushed by the hand (fz {lo:.1f} to {hi:.1f} N along the "
                f"motion: {self.along * 1e3:.0f} mm along the force's line, "
                f"{self.across * 1e3:.0f} mm across it)"
            )
        return (
            f"free-space motion ({self.contact_samples} samples reach fz "
            f"{self.contact_force:g} N; fz {self.fz_range[0]:.1f} to {self.fz_range[1]:.1f} N)"
        )

    def line(self) -> str:
        """The one line a stage prints: the kind and, for any other, why it is not a stroke."""
        if self.is_stroke:
            return f"recording: {self.describe()}"
        why = (
            "the DS needs motion along the surface"
            if self.kind == "press"
            else "the DS needs contact along a surface"
        )
        return f"recording: {self.describe()}, not a stroke: {why}"

    def refusal(self) -> str:
        """The one-line refusal of a stage that goes on only with strokes."""
        return (
            f"{self.line().removeprefix('recording: ')} (give --accept {self.kind} to use it "
            "anyway)"
        )

    def meta(self, accepted: bool) -> dict[str, object]:
        """What the output's metadata records (lengths m, forces N)."""
        return {
            "kind": self.kind,
            "accepted": accepted,
            "description": self.describe(),
            "contact_force": self.contact_force,
            "contact_samples": self.contact_samples,
            "span_along_surface": self.span,
            "along_force": self.along,
            "across_force": self.across,
        }


def _decimate(p: NDArray[np.float64], step: float) -> NDArray[np.intp]:
    """Indices of the points of a path at least ``step`` (m) from the previous kept one."""
    kept = [0]
    for i in range(1, len(p)):
        if np.linalg.norm(p[i] - p[kept[-1]]) >= step:
            kept.append(i)
    return np.asarray(kept, dtype=np.intp)


def _path_length(p: NDArray[np.float64]) -> float:
    """Length of a path measured between points :data:`STEP` apart, m."""
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p[_decimate(p, STEP)], axis=0), axis=1).sum())


def classify(
    positions: NDArray[np.float64],
    quaternions: NDArray[np.float64],
    forces: NDArray[np.float64],
    contact_force: float = 3.0,
) -> RecordingKind:
    """Tell a recording's kind from its tip path and contact force.

    Parameters
    ----------
    positions : ndarray, shape (N, 3)
        Tool-tip positions in {B}, m, in time order.
    quaternions : ndarray, shape (N, 4)
        Orientations of {E} in {B}, unit ``(w, x, y, z)``.
    forces : ndarray, shape (N, 3)
        ``fx fy fz`` of the contact wrench F_e in {E}, N (``fz > 0`` pressing).
    contact_force : float
        ``fz`` that counts as contact, N.
    """
    p = np.asarray(positions, dtype=np.float64)
    f_e = np.asarray(forces, dtype=np.float64)
    fz = f_e[:, 2]
    touching = fz >= contact_force
    idx = np.nonzero(touching)[0]
    n_contact = len(idx)
    span = along = across = approach = retreat = 0.0
    contact_fz = None
    if n_contact:
        contact_fz = (float(fz[idx].min()), float(fz[idx].max()))
        approach = _path_length(p[: idx[0] + 1])
        retreat = _path_length(p[idx[-1] :])
    kind = "free"
    if n_contact >= MIN_CONTACT_SAMPLES:
        f_b = quat_rotate(np.asarray(quaternions, dtype=np.float64)[idx], f_e[idx])
        line = f_b / np.linalg.norm(f_b, axis=1, keepdims=True)  # |f| >= fz > 0
        pc = p[idx]
        keep = _decimate(pc, STEP)
        steps = np.diff(pc[keep], axis=0)
        lines = line[keep[1:]]
        a = np.abs(np.einsum("ij,ij->i", steps, lines))
        c = np.linalg.norm(steps - np.einsum("ij,ij->i", steps, lines)[:, None] * lines, axis=1)
        ok = np.linalg.norm(steps, axis=1) <= MAX_STEP
        along, across = float(a[ok].sum()), float(c[ok].sum())
        normal = line.mean(axis=0)
        normal /= np.linalg.norm(normal)
        flat = pc - pc.mean(axis=0)
        flat -= (flat @ normal)[:, None] * normal
        axis = np.linalg.svd(flat, full_matrices=False)[2][0]
        along_axis = flat @ axis
        span = float(along_axis.max() - along_axis.min())
        if along >= MIN_PUSH and along >= across:
            kind = "free"  # pushed along the force's line: a hand, not a surface
        else:
            kind = "stroke" if span >= MIN_STROKE else "press"
    elif np.mean(fz <= -PAYLOAD_FORCE) > 0.5:
        kind = "payload"
    return RecordingKind(
        kind=kind,
        samples=len(p),
        contact_samples=n_contact,
        contact_force=float(contact_force),
        fz_range=(float(fz.min()), float(fz.max())),
        contact_fz=contact_fz,
        span=span,
        along=along,
        across=across,
        approach=approach,
        retreat=retreat,
        fz_median=float(np.median(fz)),
    )


def demo_contact_forces(demo: Trajectory) -> NDArray[np.float64] | None:
    """The contact force F_e in {E} (N, shape (N, 3)) of a demo, or None if it has none.

    The wrench columns if they are F_e in {E} (frame ``E``, or no frame: a foreign file);
    else a simulated demo 1's ``contact_fz`` (F_e,z from S_out) along the tool axis.
    """
    if demo.has_wrench and demo.wrench_frame in ("E", None):
        return demo.wrench[:, :3]
    if "contact_fz" in demo.data.columns:
        fz = demo.data["contact_fz"].to_numpy(np.float64)
        return np.column_stack([np.zeros_like(fz), np.zeros_like(fz), fz])
    return None


def classify_demo(demo: Trajectory, contact_force: float = 3.0) -> RecordingKind | None:
    """:func:`classify` of a demo file's samples (None if it holds no contact force)."""
    forces = demo_contact_forces(demo)
    if forces is None:
        return None
    return classify(demo.positions, demo.quaternions, forces, contact_force)


def check_kind(kind: RecordingKind | None, accept: str | None) -> bool:
    """Whether a stage goes on: a stroke, or the kind ``--accept`` names.

    Returns
    -------
    bool
        True if the recording is not a stroke and was accepted (the output records it).

    Raises
    ------
    ValueError
        With :meth:`RecordingKind.refusal` if it is neither.
    """
    if kind is None or kind.is_stroke:
        return False
    if accept == kind.kind:
        return True
    raise ValueError(kind.refusal())
