"""A smooth height field ``z = h(x, y)`` fitted to scattered surface points, and its mesh.

The field lives on a regular grid of nodes; between nodes it is bilinear. It is the
minimiser of a penalised least-squares objective (a discrete thin-plate smoothing spline,
as "gridfit" does it):

- every surface point's height misfit, over its height noise ``height_sd``;
- optionally every point's *slope* misfit along a given horizontal direction (the slope
  measured from a surface normal), over ``slope_sd``; posedyn gives the direction across
  the tool's path, where the heights along one stroke say nothing and where friction,
  which tilts the contact force along the motion, does not bias the normal;
- ``stiffness`` times the bending energy ``∫ h_xx² + 2 h_xy² + h_yy² dA`` and a small
  ``tension`` times ``∫ |∇h|² dA`` (the terms are dimensionless: curvature² · area).

Far from the points the bending term continues the surface with its slope at the trace,
and the tension term slowly levels it off, so the border beyond the trace is an
extrapolation, not data. Each point is weighted by one over the number of points in its
grid cell, so a recording sampled ten times faster does not fit ten times tighter.

Frames and units: whatever frame the points are in (posedyn: {B} or a mold frame {M} with
{B}'s axes), metres; the grid is axis-aligned in that frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.sparse.linalg import spsolve

#: Most grid nodes a fit solves for (a 1 mm grid over 1 m x 1 m).
MAX_NODES = 1_000_000


@dataclass(frozen=True)
class HeightField:
    """Heights on a regular grid, bilinear between the nodes.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Node x coordinates, m, increasing with constant spacing ``cell``.
    y : ndarray, shape (ny,)
        Node y coordinates, m, same spacing.
    heights : ndarray, shape (nx, ny)
        Height z at node ``(x[i], y[j])``, m.
    """

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    heights: NDArray[np.float64]

    @property
    def cell(self) -> float:
        """Grid spacing, m."""
        return float(self.x[1] - self.x[0])

    @property
    def footprint(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the grid, m."""
        return float(self.x[0]), float(self.y[0]), float(self.x[-1]), float(self.y[-1])

    def nodes(self) -> NDArray[np.float64]:
        """The nodes' xy, shape (nx * ny, 2), in the order of ``heights.ravel()``."""
        gx, gy = np.meshgrid(self.x, self.y, indexing="ij")
        return np.column_stack([gx.ravel(), gy.ravel()])

    def height(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Bilinear height (m) at points ``xy`` of shape (N, 2) (m; clamped to the grid)."""
        idx, w, _, _ = _bilinear(self.x, self.y, np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        return np.einsum("ij,ij->i", w, self.heights.ravel()[idx])

    def mesh(self) -> trimesh.Trimesh:
        """The field as an open triangle sheet, two triangles per cell, normals up (+z).

        The same layout as ``datasets/mold.stl`` (``datasets/make_mold.py``): a single
        height surface over a rectangle, which the simulator's height field can sample.
        """
        verts = np.column_stack([self.nodes(), self.heights.ravel()])
        return trimesh.Trimesh(vertices=verts, faces=grid_faces(*self.heights.shape), process=False)


def grid_faces(nx: int, ny: int) -> NDArray[np.intp]:
    """The triangles of an ``nx × ny`` vertex grid numbered x-major (vertex ``i * ny + j``
    at x index i, y index j): two per cell, counter-clockwise seen from above, so the
    normals of a height surface point up (+z)."""
    idx = np.arange(nx * ny).reshape(nx, ny)
    a = idx[:-1, :-1].ravel()
    b = idx[1:, :-1].ravel()
    c = idx[1:, 1:].ravel()
    d = idx[:-1, 1:].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def grid_over(
    xy: ArrayLike, cell: float, margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Node coordinates of a grid of spacing ``cell`` covering ``xy`` plus ``margin`` (m).

    Raises
    ------
    ValueError
        If the grid would have more than :data:`MAX_NODES` nodes.
    """
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    n = np.maximum(np.ceil((hi - lo) / cell - 1e-9).astype(int) + 1, 2)
    if int(n[0]) * int(n[1]) > MAX_NODES:
        raise ValueError(
            f"a {cell * 1e3:g} mm grid over {(hi - lo)[0]:.3f} x {(hi - lo)[1]:.3f} m has "
            f"{int(n[0]) * int(n[1])} nodes, more than {MAX_NODES}"
        )
    # centred on the points' extent, so the margin is the same on both sides
    mid = 0.5 * (lo + hi)
    half = 0.5 * cell * (n - 1)
    return mid[0] - half[0] + cell * np.arange(n[0]), mid[1] - half[1] + cell * np.arange(n[1])


def fit_height_field(
    points: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    *,
    height_sd: float,
    stiffness: float,
    tension: float,
    slopes: ArrayLike | None = None,
    slope_directions: ArrayLike | None = None,
    slope_sd: float = 1.0,
) -> HeightField:
    """Fit the smoothing height field to surface points on the grid ``x`` × ``y``.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Surface points, m (inside the grid's footprint).
    x, y : array_like
        Node coordinates with one constant spacing (from :func:`grid_over`), m.
    height_sd : float
        Height noise of a point, m (the scale of its misfit).
    stiffness : float
        Weight of the bending energy (dimensionless; larger is smoother).
    tension : float
        Weight of the slope energy (dimensionless; levels the far border off).
    slopes : array_like, shape (N,), optional
        Measured slope ``dz/ds`` of the surface along ``slope_directions`` at each point.
    slope_directions : array_like, shape (N, 2), optional
        Unit horizontal directions of those slopes.
    slope_sd : float
        Slope noise (dimensionless, a tangent).

    Returns
    -------
    HeightField
    """
    xs = np.asarray(x, dtype=np.float64)
    ys = np.asarray(y, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    h = float(xs[1] - xs[0])
    nx, ny = len(xs), len(ys)
    n_nodes = nx * ny
    idx, w, gx, gy = _bilinear(xs, ys, p[:, :2])
    # one unit of weight per occupied grid cell (see the module docstring)
    _, cell_of, per_cell = np.unique(idx[:, 0], return_inverse=True, return_counts=True)
    share = np.sqrt(1.0 / per_cell[cell_of])
    m = len(p)
    row = np.repeat(np.arange(m), 4)
    blocks = [
        sparse.csr_matrix(
            ((w * (share / height_sd)[:, None]).ravel(), (row, idx.ravel())), shape=(m, n_nodes)
        )
    ]
    rhs = [p[:, 2] * share / height_sd]
    if slopes is not None and slope_directions is not None:
        d = np.asarray(slope_directions, dtype=np.float64).reshape(-1, 2)
        g = gx * d[:, :1] + gy * d[:, 1:]
        blocks.append(
            sparse.csr_matrix(
                ((g * (share / slope_sd)[:, None]).ravel(), (row, idx.ravel())),
                shape=(m, n_nodes),
            )
        )
        rhs.append(np.asarray(slopes, dtype=np.float64) * share / slope_sd)
    node = np.arange(n_nodes).reshape(nx, ny)
    # ∫ f² dA over cells of area h²: each difference quotient times h (its sqrt)
    bend = np.sqrt(stiffness) * h / h**2
    blocks += [
        bend * _stencil(n_nodes, [node[:-2], node[1:-1], node[2:]], [1.0, -2.0, 1.0]),
        bend * _stencil(n_nodes, [node[:, :-2], node[:, 1:-1], node[:, 2:]], [1.0, -2.0, 1.0]),
        bend
        * np.sqrt(2.0)
        * _stencil(
            n_nodes,
            [node[:-1, :-1], node[1:, :-1], node[:-1, 1:], node[1:, 1:]],
            [1.0, -1.0, -1.0, 1.0],
        ),
    ]
    if tension > 0:
        pull = np.sqrt(tension) * h / h
        blocks += [
            pull * _stencil(n_nodes, [node[:-1], node[1:]], [-1.0, 1.0]),
            pull * _stencil(n_nodes, [node[:, :-1], node[:, 1:]], [-1.0, 1.0]),
        ]
    rhs += [np.zeros(b.shape[0]) for b in blocks[len(rhs) :]]
    a = sparse.vstack(blocks).tocsr()
    b = np.concatenate(rhs)
    # the mean height is subtracted so the normal equations stay well scaled
    z0 = float(np.average(p[:, 2], weights=share**2))
    b = b - a @ np.full(n_nodes, z0)
    sol = spsolve((a.T @ a).tocsc(), a.T @ b)
    return HeightField(x=xs, y=ys, heights=(np.asarray(sol) + z0).reshape(nx, ny))


def _stencil(n_nodes: int, nodes: list[NDArray[np.intp]], coeffs: list[float]) -> sparse.csr_matrix:
    """Rows ``Σ_k coeffs[k] · h[nodes[k]]``, one per element of the (equal-shape) arrays."""
    cols = np.stack([a.ravel() for a in nodes], axis=1)
    n = len(cols)
    return sparse.csr_matrix(
        (np.tile(coeffs, n), (np.repeat(np.arange(n), len(coeffs)), cols.ravel())),
        shape=(n, n_nodes),
    )


def _bilinear(
    xs: NDArray[np.float64], ys: NDArray[np.float64], xy: NDArray[np.float64]
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Corner nodes, bilinear weights and their x / y derivatives (1/m) at points ``xy``.

    The first corner of each row is the cell's lower-left node (it names the cell).
    """
    h = float(xs[1] - xs[0])
    fx = np.clip((xy[:, 0] - xs[0]) / h, 0.0, len(xs) - 1.0)
    fy = np.clip((xy[:, 1] - ys[0]) / h, 0.0, len(ys) - 1.0)
    i = np.minimum(fx.astype(np.intp), len(xs) - 2)
    j = np.minimum(fy.astype(np.intp), len(ys) - 2)
    u = fx - i
    v = fy - j
    ny = len(ys)
    idx = np.stack([i * ny + j, (i + 1) * ny + j, i * ny + j + 1, (i + 1) * ny + j + 1], axis=1)
    w = np.stack([(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v], axis=1)
    gx = np.stack([-(1 - v), 1 - v, -v, v], axis=1) / h
    gy = np.stack([-(1 - u), -u, 1 - u, u], axis=1) / h
    return idx, w, gx, gy
