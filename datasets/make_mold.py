"""Generate the default composite-layup mold: ``datasets/mold.stl``.

The mold's working surface is a smooth doubly curved height field over a 0.4 m (x) by
0.6 m (y) footprint, given in the mold frame {M} (axes parallel to the robot base {B};
origin at the centre of the footprint on the table). The surface rises from about 0.125 m
at the corners to about 0.155 m at the crown, with a gentle ridge along y, so a layup tool
has to follow a few centimetres of height and about 10° of tilt. Only the working surface
is meshed (an open sheet, upward normals): it is what the tool touches and what the normals
stage and the simulated cell sample.

Run ``.venv/bin/python datasets/make_mold.py [-o datasets/mold.stl] [--nx 121 --ny 81]``; the
defaults give 19,200 triangles.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from posedyn_cli.geometry.height_field import grid_faces

#: Footprint half-sizes in {M}, m.
HALF_X = 0.20
HALF_Y = 0.30


def mold_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of the working surface above the table (m) at footprint coordinates (m)."""
    crown = 0.022 * np.cos(np.pi * x / 0.5) * np.cos(np.pi * y / 0.8)
    ridge = 0.008 * np.cos(np.pi * x / 0.4) * np.sin(np.pi * y / 0.6 + 0.6)
    return 0.128 + crown + ridge


def build_mold(nx: int = 81, ny: int = 121) -> trimesh.Trimesh:
    """Triangulate the height field on an ``nx × ny`` vertex grid (x by y)."""
    xs = np.linspace(-HALF_X, HALF_X, nx)
    ys = np.linspace(-HALF_Y, HALF_Y, ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([gx.ravel(), gy.ravel(), mold_height(gx, gy).ravel()])
    return trimesh.Trimesh(vertices=verts, faces=grid_faces(nx, ny), process=False)


def main() -> None:
    """Command-line entry: write the STL."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("mold.stl"))
    parser.add_argument("--nx", type=int, default=81, help="vertices along x")
    parser.add_argument("--ny", type=int, default=121, help="vertices along y")
    args = parser.parse_args()
    mesh = build_mold(args.nx, args.ny)
    args.output.write_bytes(trimesh.exchange.stl.export_stl(mesh))
    print(
        f"wrote {args.output}: {len(mesh.faces)} faces, "
        f"z {mesh.vertices[:, 2].min():.4f}..{mesh.vertices[:, 2].max():.4f} m"
    )


if __name__ == "__main__":
    main()
