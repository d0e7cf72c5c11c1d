"""How the installed MuJoCo makes the cell's tip contact: contact points and penetration.

Run: ``.venv/bin/python scripts/contact_probe.py [--pipeline pipelines/layup.toml]
[--points 200] [--seed 0]``; prints one Markdown table row per press force for the MuJoCo
version that runs it (run it in each environment to compare engines, as
docs/environment.md does).

The probe is the cell's own contact and nothing else: the pipeline's mold sampled as the
cell's height field, and the tool tip (a sphere of ``[cell] tip_radius`` with the cell's
contact attributes and solver options, :mod:`posedyn_cli.sim.ur5e`) on a frictionless
vertical slide of the pad's mass, pressed onto the mold by a constant force at ``--points``
random places over the footprint (gravity off). After 0.5 s it records how many contact
points MuJoCo made and how deep the sphere sits in the surface (the deepest point's
distance). With a soft contact every point adds stiffness: the number of points per touch
sets how far the tip sinks at a given force.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from posedyn_cli.config import load_pipeline, section
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.mold_field import MoldField
from posedyn_cli.sim.setup import mold_field_from_pipeline
from posedyn_cli.sim.ur5e import (
    SOLVER_OPTIONS,
    contact_mjcf,
    load_mold_heights,
    mjcf_attributes,
    mold_mjcf,
)

ROOT = Path(__file__).resolve().parents[1]


def probe_model(cfg: CellConfig, field: MoldField) -> mujoco.MjModel:
    """The cell's mold height field and a pressed tip sphere on a vertical slide."""
    mold_asset, mold_geom = mold_mjcf(cfg, field)
    xml = (
        "<mujoco>"
        f'<option timestep="{cfg.timestep:.12g}" gravity="0 0 0" '
        f"{mjcf_attributes(SOLVER_OPTIONS)}/>"
        f"<asset>{mold_asset}</asset>"
        f"<worldbody>{mold_geom}"
        '<body name="tip" pos="0 0 0"><joint name="z" type="slide" axis="0 0 1"/>'
        f'<inertial pos="0 0 0" mass="{cfg.pad_mass:.12g}" diaginertia="1e-5 1e-5 1e-5"/>'
        f'<geom name="tip" type="sphere" size="{cfg.tip_radius:.12g}" contype="1" '
        f'conaffinity="1" {contact_mjcf(cfg)}/></body>'
        "</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    load_mold_heights(model, field)
    return model


def press(model: mujoco.MjModel, xy: np.ndarray, z0: float, force: float) -> tuple[int, float]:
    """Contact points and penetration (m) of the tip pressed down with ``force`` N at ``xy``."""
    model.body_pos[1] = [xy[0], xy[1], 0.0]
    data = mujoco.MjData(model)
    data.qpos[0] = z0
    data.xfrc_applied[1, 2] = -force
    for _ in range(int(round(0.5 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    if data.ncon == 0:
        return 0, float("nan")
    return int(data.ncon), -min(float(data.contact[i].dist) for i in range(data.ncon))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: print the table rows."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pipeline", type=Path, default=ROOT / "pipelines" / "layup.toml")
    parser.add_argument("--points", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--forces", default="10,34", help="press forces, N (comma-separated)")
    args = parser.parse_args(argv)
    pipeline = load_pipeline(args.pipeline)
    cfg = section(pipeline, "cell", CellConfig)
    field = mold_field_from_pipeline(pipeline, cfg)
    model = probe_model(cfg, field)
    rng = np.random.default_rng(args.seed)
    rx, ry = field.half_size
    c = field.centre
    xy = c[:2] + rng.uniform(-0.8, 0.8, (args.points, 2)) * [rx, ry]
    print(
        "| MuJoCo | press (N) | places | contact points per touch: median (5–95 %) "
        "| share of touches by points | penetration median (mm) | 5–95 % (mm) |"
    )
    print("|---|---:|---:|---|---|---:|---|")
    for force in (float(f) for f in args.forces.split(",")):
        counts, depths = [], []
        for p in xy:
            z0 = float(field.height(p)) + cfg.tip_radius + 0.0005
            n, d = press(model, p, z0, force)
            counts.append(n)
            depths.append(d)
        counts_a, depths_a = np.asarray(counts), np.asarray(depths) * 1e3
        ks, ns = np.unique(counts_a, return_counts=True)
        total = len(counts_a)
        shares = ", ".join(f"{k}: {100 * n / total:.0f} %" for k, n in zip(ks, ns, strict=True))
        c_lo, c_med, c_hi = np.percentile(counts_a, [5, 50, 95])
        lo, hi = np.nanpercentile(depths_a, [5, 95])
        print(
            f"| {mujoco.__version__} | {force:g} | {len(xy)} | {c_med:.0f} ({c_lo:.0f}–{c_hi:.0f})"
            f" | {shares} | {np.nanmedian(depths_a):.3f} | {lo:.3f}–{hi:.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
