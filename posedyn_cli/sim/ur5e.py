"""A UR5e with the demonstration tool stack and the mold, built as MJCF in code.

The arm comes from Universal Robots' published DH parameters, link masses and centres of
mass, joint speed and torque limits (docs/architecture.md); links are capsules, nothing is
downloaded. Body ``link{i}`` carries joint ``i`` about its local z axis and sits in DH frame
``i−1``; the next body is placed at ``(a_i, 0, d_i)`` rotated by ``α_i`` about x (standard DH
``Rz(θ) Tz(d) Tx(a) Rx(α)``). The flange {J} is a site at DH frame 6.

Tool stack along the flange z axis (paper Fig. 2): body ``handle`` (origin at S_in, site
``s_in``; its centre of mass is the grip point C0, where the operator's ``xfrc_applied``
acts) → body ``tool`` (origin at S_out, site ``s_out``) with a sphere tip whose lowest point
is the tool tip {E} (site ``tip``, on the rigid tool). The sphere rides on body ``pad``: a
slide joint along the tool axis with a spring and damper, the tool's compliant pad.
The force/torque sensors at ``s_in`` and ``s_out`` read
the wrench between those bodies and their parents. Only the tip collides, and only with the
mold ``hfield`` (a concave mesh would collide as its convex hull).

Every engine setting the contact depends on is written out (:data:`SOLVER_OPTIONS`,
:data:`CONTACT_ATTRIBUTES`), each at the value MuJoCo 4.1.0 defaults to, so that a release
that moves a default does not move the cell. What no attribute fixes is how many contact
points MuJoCo makes where the tip sphere touches the height field: 4.2.0 makes fewer than
4.1.0 on the same surface, and with the soft contact each point adds stiffness and friction
(docs/environment.md measures it; the lock pins the engine for that reason).

Joint servos are position actuators (PD with velocity feed-forward, see
:func:`build_mjcf`); gravity
compensation is routed through the actuators (``actuatorgravcomp``), so it counts against
the torque limits.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.mold_field import MoldField

#: UR5e DH parameters (m, rad): d, a, alpha per joint.
DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
#: Link masses (kg) and centres of mass in DH frame i (m), from UR's published data.
LINK_MASS = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
LINK_COM = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)
#: Capsule radii of the links, m.
LINK_RADIUS = (0.06, 0.055, 0.045, 0.04, 0.04, 0.035)
JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
#: Joint limits (rad), speed limit (rad/s) and torque limits (N·m).
JOINT_RANGE = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
JOINT_SPEED = math.pi
JOINT_TORQUE = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
#: Reflected rotor inertia of the joints, kg·m².
ARMATURE = (0.1, 0.1, 0.1, 0.05, 0.05, 0.05)


def _rx_quat(alpha: float) -> str:
    return f"{math.cos(alpha / 2):.12g} {math.sin(alpha / 2):.12g} 0 0"


def _rx(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _vec(v: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _link_xml(i: int, inner: str) -> str:
    """Body of link i (joint i) in DH frame i−1, holding the next body ``inner``."""
    d, a, alpha = DH_D[i], DH_A[i], DH_ALPHA[i]
    end = np.array([a, 0.0, d])
    # centre of mass: given in DH frame i = Tz(d) Tx(a) Rx(alpha) of this body's frame
    com = end + _rx(alpha) @ np.asarray(LINK_COM[i])
    r = LINK_RADIUS[i]
    length = float(np.linalg.norm(end)) + 2 * r
    inertia = max(LINK_MASS[i] * (3 * r * r + length * length) / 12.0, 1e-3)
    geoms = [f'<geom type="cylinder" size="{r:.4g} {r:.4g}" rgba="0.3 0.5 0.8 1"/>']
    if np.linalg.norm(end) > 1e-9:
        geoms.append(
            f'<geom type="capsule" fromto="0 0 0 {_vec(end)}" size="{0.8 * r:.4g}" '
            'rgba="0.7 0.7 0.75 1"/>'
        )
    lim = JOINT_RANGE[i]
    return (
        f'<body name="link{i + 1}" gravcomp="1">'
        f'<joint name="{JOINT_NAMES[i]}" axis="0 0 1" range="{-lim:.12g} {lim:.12g}" '
        f'armature="{ARMATURE[i]}" damping="0.5" actuatorgravcomp="true" '
        f'actuatorfrcrange="{-JOINT_TORQUE[i]} {JOINT_TORQUE[i]}"/>'
        f'<inertial pos="{_vec(com)}" mass="{LINK_MASS[i]}" '
        f'diaginertia="{inertia:.6g} {inertia:.6g} {inertia:.6g}"/>'
        + "".join(geoms)
        + f'<frame pos="{_vec(end)}" quat="{_rx_quat(alpha)}">{inner}</frame>'
        + "</body>"
    )


#: ``<option>`` attributes besides timestep and gravity: the integrator, the friction cone,
#: the constraint solver and its tolerances, the collision iterations and how two geoms'
#: parameters mix (``solmix``: the average of solref/solimp; ``fricmix``: the larger
#: friction). All are MuJoCo 4.1.0's defaults but the integrator and the cone.
SOLVER_OPTIONS = {
    "integrator": "implicitfast",
    "cone": "elliptic",
    "impratio": "1",
    "solver": "Newton",
    "jacobian": "auto",
    "iterations": "100",
    "tolerance": "1e-08",
    "ls_iterations": "50",
    "ls_tolerance": "0.01",
    "noslip_iterations": "0",
    "noslip_tolerance": "1e-06",
    "ccd_iterations": "35",
    "ccd_tolerance": "1e-06",
    "sdf_iterations": "10",
    "sdf_initpoints": "40",
    "solmix": "average",
    "fricmix": "max",
}
#: Contact attributes of the tip and the mold besides friction, solref and solimp's first
#: three values (the pipeline's ``[cell]``): solimp's midpoint and power, no margin or gap,
#: no priority, sliding friction only (condim 3).
CONTACT_ATTRIBUTES = {"margin": "0", "gap": "0", "priority": "0", "condim": "3"}
SOLIMP_MIDPOINT = 0.5
SOLIMP_POWER = 2.0


def mjcf_attributes(values: dict[str, str]) -> str:
    """``key="value"`` pairs of an MJCF element, space-separated."""
    return " ".join(f'{k}="{v}"' for k, v in values.items())


def contact_mjcf(cfg: CellConfig) -> str:
    """Contact attributes of the tip and the mold: the same on both, as MuJoCo mixes them."""
    imp = (*cfg.solimp, SOLIMP_MIDPOINT, SOLIMP_POWER)
    return (
        f'friction="{cfg.friction:.12g} 0.005 0.0001" '
        f'solref="{cfg.solref[0]:.12g} {cfg.solref[1]:.12g}" '
        'solimp="' + " ".join(f"{v:.12g}" for v in imp) + '" ' + mjcf_attributes(CONTACT_ATTRIBUTES)
    )


def mold_mjcf(cfg: CellConfig, mold: MoldField) -> tuple[str, str]:
    """The mold's ``<hfield>`` asset and its ``<geom>`` (heights: :func:`load_mold_heights`)."""
    rx, ry = mold.half_size
    zmax = float(mold.heights.max())
    c = mold.centre
    asset = (
        f'<hfield name="mold" nrow="{len(mold.y)}" ncol="{len(mold.x)}" '
        f'size="{rx:.12g} {ry:.12g} {zmax:.12g} 0.02"/>'
    )
    geom = (
        f'<geom name="mold" type="hfield" hfield="mold" pos="{c[0]:.12g} {c[1]:.12g} 0" '
        f'contype="1" conaffinity="1" {contact_mjcf(cfg)} rgba="0.8 0.75 0.6 1"/>'
    )
    return asset, geom


def load_mold_heights(model: mujoco.MjModel, mold: MoldField) -> None:
    """Fill the compiled ``mold`` hfield with the mold's heights.

    MuJoCo's hfield stores rows along y and columns along x, elevations normalised to the
    hfield's z size, over ``[-rx, rx] × [-ry, ry]`` around the geom.
    """
    zmax = float(mold.heights.max())
    data = np.clip(mold.heights / zmax, 0.0, 1.0)  # (nx, ny)
    model.hfield_data[:] = data.T.ravel()  # row-major (y, x)


def _tool_xml(cfg: CellConfig) -> str:
    """The flange site and the handle/tool bodies (in DH frame 6 = {J})."""
    r = cfg.tip_radius
    h = cfg.handle - cfg.inner_sensor
    o = cfg.outer_sensor - cfg.inner_sensor
    tip = cfg.tip - cfg.outer_sensor
    i_h = cfg.handle_mass * 0.02**2
    i_t = cfg.tool_mass * 0.015**2
    return (
        '<site name="flange" size="0.01" rgba="1 0 0 1"/>'
        f'<body name="handle" pos="0 0 {cfg.inner_sensor:.12g}" gravcomp="1">'
        '<site name="s_in" size="0.012" rgba="0 1 0 1"/>'
        f'<site name="grip" pos="0 0 {h:.12g}" size="0.008"/>'
        f'<inertial pos="0 0 {h:.12g}" mass="{cfg.handle_mass}" '
        f'diaginertia="{i_h:.6g} {i_h:.6g} {i_h:.6g}"/>'
        f'<geom type="capsule" fromto="0 0 0 0 0 {o:.12g}" size="0.02" rgba="0.9 0.6 0.2 1"/>'
        f'<body name="tool" pos="0 0 {o:.12g}" gravcomp="1">'
        '<site name="s_out" size="0.012" rgba="0 0 1 1"/>'
        f'<inertial pos="0 0 {0.5 * tip:.12g}" mass="{cfg.tool_mass}" '
        f'diaginertia="{i_t:.6g} {i_t:.6g} {i_t:.6g}"/>'
        f'<geom type="capsule" fromto="0 0 0 0 0 {tip - 2 * r - cfg.pad_travel:.12g}" '
        f'size="{0.6 * r:.4g}" rgba="0.5 0.5 0.5 1"/>'
        f'<site name="tip" pos="0 0 {tip:.12g}" size="0.004"/>'
        f'<body name="pad" pos="0 0 {tip - r:.12g}" gravcomp="1">'
        f'<joint name="pad" type="slide" axis="0 0 1" range="{-cfg.pad_travel:.12g} 0.001" '
        f'stiffness="{cfg.pad_stiffness:.12g}" damping="{cfg.pad_damping:.12g}"/>'
        f'<inertial pos="0 0 0" mass="{cfg.pad_mass:.12g}" diaginertia="1e-5 1e-5 1e-5"/>'
        f'<geom name="tip" type="sphere" size="{r:.12g}" contype="1" conaffinity="1" '
        f'{contact_mjcf(cfg)} rgba="0.9 0.1 0.1 1"/>'
        "</body></body></body>"
    )


def build_mjcf(cfg: CellConfig, mold: MoldField) -> str:
    """The cell's MJCF text (the hfield elevation is filled in by :func:`build_model`)."""
    inner = _tool_xml(cfg)
    for i in reversed(range(6)):
        inner = _link_xml(i, inner)
    mold_asset, mold_geom = mold_mjcf(cfg, mold)
    # force = kp·ctrl − kp·q − kv·q̇: with ctrl = q_ref + (kv/kp)·q̇_ref this is a PD with
    # velocity feed-forward whose damping MuJoCo integrates implicitly (stable at stiff kv)
    actuators = "".join(
        f'<general name="{n}" joint="{n}" biastype="affine" gainprm="{kp:.12g}" '
        f'biasprm="0 {-kp:.12g} {-kv:.12g}" forcerange="{-t} {t}"/>'
        for n, t, kp, kv in zip(JOINT_NAMES, JOINT_TORQUE, cfg.kp, cfg.kv, strict=True)
    )
    sensors = (
        '<force name="s_in_force" site="s_in"/><torque name="s_in_torque" site="s_in"/>'
        '<force name="s_out_force" site="s_out"/><torque name="s_out_torque" site="s_out"/>'
    )
    return (
        '<mujoco model="ur5e_layup_cell">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{cfg.timestep:.12g}" gravity="0 0 -9.81" '
        f"{mjcf_attributes(SOLVER_OPTIONS)}/>"
        '<default><geom contype="0" conaffinity="0" friction="1 0.005 0.0001"/></default>'
        f"<asset>{mold_asset}</asset>"
        "<worldbody>"
        '<light pos="0.5 0 2" dir="0 0 -1"/>'
        f"{mold_geom}"
        '<body name="base"><geom type="cylinder" size="0.075 0.04" pos="0 0 0.04" '
        'rgba="0.2 0.2 0.2 1"/>'
        f"{inner}</body>"
        "</worldbody>"
        f"<actuator>{actuators}</actuator>"
        f"<sensor>{sensors}</sensor>"
        "</mujoco>"
    )


def build_model(cfg: CellConfig, mold: MoldField) -> mujoco.MjModel:
    """Compile the cell and load the mold heights into its hfield."""
    model = mujoco.MjModel.from_xml_string(build_mjcf(cfg, mold))
    load_mold_heights(model, mold)
    return model
