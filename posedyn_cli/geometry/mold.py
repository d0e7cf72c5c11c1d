"""The mold surface: exact nearest points, Phong normals and distances on a triangle mesh.

Frames and units
----------------
The STL holds the working surface in the mold frame {M}, in metres. {M}'s axes are parallel
to the robot base frame {B} (paper §2.1), so placing the mold is a translation: a point
``p_M`` of the mesh is ``p_B = p_M + position`` in {B}. Every query and every result of
:class:`MoldSurface` is in {B}.

Orientation
-----------
Face windings are made consistent over each connected part of the mesh; a closed part is
then oriented outward, an open sheet (the usual mold: a height surface over the xy plane)
so that its normals point up (+z). "Outward" normals below always mean this orientation.

Nearest points
--------------
Candidate faces come from a k-d tree over the face centroids, and each candidate's distance
is computed exactly (Ericson's closest point on a triangle). The search is exact: with
``d0`` the best distance among the ``k`` nearest centroids and ``R`` the largest
centroid-to-vertex distance of any face, a face whose centroid is farther than ``d0 + R``
cannot be closer than ``d0``; queries whose ``k``-th centroid is nearer than that are
searched again over every centroid within ``d0 + R``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from posedyn_cli.errors import DataError
from posedyn_cli.workspace import POSITION, ROTATION

#: Numbers of nearest centroids tried in turn for the queries not yet proven complete.
_K_TIERS = (8, 32)
#: Largest number of (query, face) pairs evaluated at once in the exhaustive pass.
_PAIR_CHUNK = 2_000_000


@dataclass(frozen=True)
class MoldConfig:
    """The pipeline's ``[mold]`` table.

    Attributes
    ----------
    stl : str
        Path of the mold STL (relative to the pipeline file), mesh in {M}, m.
    position : tuple of 3 floats
        Origin of {M} in {B}, m.
    rotation : tuple of 3 floats
        Rotation vector of {M}'s axes in {B}, rad (default none: {M}'s axes are parallel
        to {B}'s); ``x_B = R(rotation) x_M + position``.
    """

    stl: str
    position: Annotated[tuple[float, float, float], POSITION] = (0.0, 0.0, 0.0)
    rotation: Annotated[tuple[float, float, float], ROTATION] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not all(np.isfinite(self.position)):
            raise ValueError(f"position must be finite, got {list(self.position)}")
        if not all(np.isfinite(self.rotation)):
            raise ValueError(f"rotation must be finite, got {list(self.rotation)}")
        if not float(np.linalg.norm(self.rotation)) <= np.pi:
            raise ValueError(
                f"rotation must be a rotation vector of at most pi rad, got {list(self.rotation)}"
            )

    @property
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(position, rotation vector)`` of {M} in {B}."""
        return (
            np.asarray(self.position, dtype=np.float64),
            np.asarray(self.rotation, dtype=np.float64),
        )


@dataclass(frozen=True)
class SurfaceQuery:
    """Nearest points on the mold for a batch of query points (all in {B}).

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        The query points, m.
    closest : ndarray, shape (N, 3)
        The nearest point on the surface, m.
    face : ndarray of int, shape (N,)
        Index of the face that holds the nearest point.
    barycentric : ndarray, shape (N, 3)
        Barycentric coordinates of ``closest`` in that face (weights of its three vertices).
    normal : ndarray, shape (N, 3)
        Outward unit normal at ``closest``, Phong-interpolated from the vertex normals.
    distance : ndarray, shape (N,)
        Unsigned distance from the query to the surface, m.
    signed_distance : ndarray, shape (N,)
        ``distance`` with the sign of the outward side: > 0 outside (above the mold),
        < 0 inside (below it), m.
    """

    points: NDArray[np.float64]
    closest: NDArray[np.float64]
    face: NDArray[np.intp]
    barycentric: NDArray[np.float64]
    normal: NDArray[np.float64]
    distance: NDArray[np.float64]
    signed_distance: NDArray[np.float64]


@dataclass(frozen=True)
class HeightSurfaceReport:
    """Whether a mesh is a single-valued height surface ``z = h(x, y)``.

    Attributes
    ----------
    is_height_surface : bool
        True if every (oriented) face faces up and no two faces lie above one another.
    reason : str
        Why not, in one line (empty when it is a height surface).
    min_normal_z : float
        Smallest z component of the oriented unit face normals (1 for a flat mold).
    max_layers : int
        Most faces found above a single xy point (checked at every face's projected
        centroid); 1 for a height surface.
    n_faces : int
        Number of (non-degenerate) faces.
    xy_bounds : tuple of 4 floats
        ``(xmin, ymin, xmax, ymax)`` of the mesh in the frame it was given in, m.
    """

    is_height_surface: bool
    reason: str
    min_normal_z: float
    max_layers: int
    n_faces: int
    xy_bounds: tuple[float, float, float, float]

    def __bool__(self) -> bool:
        return self.is_height_surface


class MoldSurface:
    """A triangle-mesh mold placed in {B} by a translation of its frame {M}.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Vertex positions in {M}, m.
    faces : array_like of int, shape (F, 3)
        Vertex indices of each triangle; windings need not be consistent.
    position : array_like, shape (3,)
        Origin of {M} in {B}, m.
    source : path-like, optional
        The file the mesh came from (for messages and metadata).
    sha256 : str, optional
        Hex digest of that file.
    rotation : array_like, shape (3,), optional
        Rotation vector of {M}'s axes in {B}, rad (default: parallel to {B}'s).

    Raises
    ------
    DataError
        If the mesh has no non-degenerate triangle or a non-finite vertex.
    """

    def __init__(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        position: ArrayLike = (0.0, 0.0, 0.0),
        source: str | Path | None = None,
        sha256: str | None = None,
        rotation: ArrayLike | None = None,
    ) -> None:
        self.source = None if source is None else Path(source)
        self.sha256 = sha256
        self.position = np.asarray(position, dtype=np.float64).reshape(3)
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.intp).reshape(-1, 3)
        if not np.all(np.isfinite(v)):
            raise DataError("mesh has non-finite vertex coordinates", self.source)
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise DataError("mesh faces index missing vertices", self.source)
        if len(f):
            tri = v[f]
            area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            scale = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
            f = f[area2 > 1e-12 * max(scale, 1e-12) ** 2]
        if len(f) == 0:
            raise DataError("mesh has no (non-degenerate) triangles", self.source)
        self.vertices_m = v
        self.faces = _orient_faces(v, f)
        self.rotation = (
            np.zeros(3) if rotation is None else np.asarray(rotation, dtype=np.float64).reshape(3)
        )
        if np.any(self.rotation):
            rot = Rotation.from_rotvec(self.rotation).as_matrix()
            self.vertices = v @ rot.T + self.position
        else:  # the translation alone, as before rotations were supported (bit-identical)
            self.vertices = v + self.position
        tri = self.vertices[self.faces]
        self._a = tri[:, 0]
        self._ab = tri[:, 1] - tri[:, 0]
        self._ac = tri[:, 2] - tri[:, 0]
        self._ab2 = np.einsum("ij,ij->i", self._ab, self._ab)
        self._abac = np.einsum("ij,ij->i", self._ab, self._ac)
        self._ac2 = np.einsum("ij,ij->i", self._ac, self._ac)
        cross = np.cross(self._ab, self._ac)
        self.face_areas = 0.5 * np.linalg.norm(cross, axis=1)
        self.face_normals = cross / (2.0 * self.face_areas[:, None])
        self.vertex_normals = _angle_weighted_vertex_normals(
            self.vertices, self.faces, self.face_normals
        )
        self.centroids = tri.mean(axis=1)
        # largest centroid-to-vertex distance: the slack of the exact candidate search
        self._max_radius = float(np.linalg.norm(tri - self.centroids[:, None, :], axis=2).max())
        self._tree = cKDTree(self.centroids)
        self._tree2d: cKDTree | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_stl(
        cls,
        path: str | Path,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rotation: ArrayLike | None = None,
    ) -> MoldSurface:
        """Load a (binary or ASCII) STL whose mesh is given in {M}, placed at ``position``
        (and turned by the rotation vector ``rotation``, rad).

        Raises
        ------
        DataError
            If the file is missing, is not an STL mesh, or holds no triangles.
        """
        path = Path(path)
        if not path.is_file():
            raise DataError("no such mold file", path)
        raw = path.read_bytes()
        vertices, faces = _load_stl(raw, path)
        return cls(
            vertices,
            faces,
            position,
            source=path,
            sha256=hashlib.sha256(raw).hexdigest(),
            rotation=rotation,
        )

    # ------------------------------------------------------------------ properties
    @property
    def n_faces(self) -> int:
        """Number of triangles."""
        return len(self.faces)

    @property
    def bounds(self) -> NDArray[np.float64]:
        """Axis-aligned bounds in {B}, ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``, m."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    # ------------------------------------------------------------------ queries
    def nearest(self, points: ArrayLike) -> SurfaceQuery:
        """Exact nearest surface points, Phong normals and distances for query points.

        Parameters
        ----------
        points : array_like, shape (N, 3)
            Query points in {B}, m.

        Returns
        -------
        SurfaceQuery
            Per point: nearest point, face, barycentric coordinates, outward Phong normal
            and unsigned/signed distance (see :class:`SurfaceQuery`).
        """
        q = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(q)):
            raise ValueError("query points must be finite")
        n = len(q)
        face = np.zeros(n, dtype=np.intp)
        dist2 = np.full(n, np.inf)
        todo = np.arange(n)
        for k in _K_TIERS:
            if not len(todo):
                break
            k = min(k, self.n_faces)
            cd, ci = self._tree.query(q[todo], k=k)
            cd = cd.reshape(len(todo), k)
            ci = ci.reshape(len(todo), k)
            fi = ci.ravel()
            qq = np.repeat(q[todo], k, axis=0)
            d2 = self._face_dist2(qq, fi).reshape(len(todo), k)
            best = np.argmin(d2, axis=1)
            rows = np.arange(len(todo))
            better = d2[rows, best] < dist2[todo]
            face[todo[better]] = ci[rows, best][better]
            dist2[todo[better]] = d2[rows, best][better]
            if k == self.n_faces:
                todo = todo[:0]
                break
            # complete when no face beyond the k-th centroid can be closer
            todo = todo[cd[:, -1] < np.sqrt(dist2[todo]) + self._max_radius]
        if len(todo):
            self._exhaustive(q, todo, np.sqrt(dist2[todo]) + self._max_radius, face, dist2)
        bary = _barycentric_of_closest(
            q - self._a[face],
            self._ab[face],
            self._ac[face],
            self._ab2[face],
            self._abac[face],
            self._ac2[face],
        )
        closest = self._a[face] + bary[:, 1:2] * self._ab[face] + bary[:, 2:] * self._ac[face]
        normal = self.phong_normal(face, bary)
        diff = q - closest
        distance = np.linalg.norm(diff, axis=1)
        # interior points: the face normal gives the side exactly; on an edge or a vertex the
        # interpolated (angle-weighted) normal stands in for the pseudo-normal
        interior = np.all(bary > 1e-12, axis=1)
        side_normal = np.where(interior[:, None], self.face_normals[face], normal)
        sign = np.where(np.einsum("ij,ij->i", diff, side_normal) < 0.0, -1.0, 1.0)
        return SurfaceQuery(
            points=q,
            closest=closest,
            face=face,
            barycentric=bary,
            normal=normal,
            distance=distance,
            signed_distance=sign * distance,
        )

    def distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Unsigned distances (m) from points in {B} to the surface."""
        return self.nearest(points).distance

    def signed_distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Signed distances (m) from points in {B}: > 0 on the outward (upper) side."""
        return self.nearest(points).signed_distance

    def distance_lower_bound(self, points: ArrayLike) -> NDArray[np.float64]:
        """A cheap lower bound (m) on each point's distance to the surface.

        The distance to the nearest face centroid minus the largest face radius; useful to
        reject points far from the mold before the exact search.
        """
        q = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cd, _ = self._tree.query(q, k=1)
        return np.maximum(np.asarray(cd, dtype=np.float64) - self._max_radius, 0.0)

    def phong_normal(self, face: ArrayLike, barycentric: ArrayLike) -> NDArray[np.float64]:
        """Outward unit normals interpolated from the vertex normals (Phong shading).

        Parameters
        ----------
        face : array_like of int, shape (N,)
            Face indices.
        barycentric : array_like, shape (N, 3)
            Barycentric coordinates within those faces.
        """
        face = np.asarray(face, dtype=np.intp)
        w = np.asarray(barycentric, dtype=np.float64)
        vn = self.vertex_normals[self.faces[face]]
        n = np.einsum("ij,ijk->ik", w, vn)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        # opposite vertex normals can cancel on a knife edge: fall back to the face normal
        return np.where(norm > 1e-9, n / np.maximum(norm, 1e-300), self.face_normals[face])

    def height_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Height (z in {B}, m) of the top-most surface above points ``(x, y)`` in {B}.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Horizontal positions in {B}, m.

        Returns
        -------
        ndarray, shape (N,)
            The largest z of the surface on the vertical line through each point; NaN where
            the line misses the mesh.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        qi, fi, w = self._vertical_hits(xy, strict=False)
        z = np.einsum("ij,ij->i", w, self.vertices[self.faces[fi], 2])
        out = np.full(len(xy), -np.inf)
        np.maximum.at(out, qi, z)
        out[np.isneginf(out)] = np.nan
        return out

    # ------------------------------------------------------------------ internals
    def _exhaustive(
        self,
        q: NDArray[np.float64],
        todo: NDArray[np.intp],
        radius: NDArray[np.float64],
        face: NDArray[np.intp],
        dist2: NDArray[np.float64],
    ) -> None:
        """Search every face whose centroid lies within ``radius`` of the queries ``todo``."""
        lists = self._tree.query_ball_point(q[todo], radius)
        counts = np.fromiter((len(c) for c in lists), dtype=np.intp, count=len(lists))
        flat = np.concatenate([np.asarray(c, dtype=np.intp) for c in lists])
        starts = np.concatenate([[0], np.cumsum(counts)])
        # chunk by number of pairs to bound memory for queries far from the mold
        begin = 0
        while begin < len(todo):
            end = int(np.searchsorted(starts, starts[begin] + _PAIR_CHUNK, side="right")) - 1
            end = max(end, begin + 1)
            sub = slice(begin, end)
            fi = flat[starts[begin] : starts[end]]
            owner = np.repeat(np.arange(begin, end), counts[sub])
            d2 = self._face_dist2(q[todo[owner]], fi)
            # per owner, the smallest d2 (ties: any)
            order = np.lexsort((d2, owner))
            first = np.concatenate([[True], owner[order][1:] != owner[order][:-1]])
            pick = order[first]
            rows = todo[owner[pick]]
            better = d2[pick] < dist2[rows]
            dist2[rows[better]] = d2[pick][better]
            face[rows[better]] = fi[pick][better]
            begin = end

    def _face_dist2(self, p: NDArray[np.float64], fi: NDArray[np.intp]) -> NDArray[np.float64]:
        """Squared distances from points ``p`` to faces ``fi`` (row by row)."""
        ap = p - self._a[fi]
        ab = self._ab[fi]
        ac = self._ac[fi]
        w = _barycentric_of_closest(ap, ab, ac, self._ab2[fi], self._abac[fi], self._ac2[fi])
        r = ap - w[:, 1:2] * ab - w[:, 2:] * ac
        return np.einsum("ij,ij->i", r, r)

    def _vertical_hits(
        self, xy: NDArray[np.float64], strict: bool
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
        """Faces whose xy projection contains each point: (query index, face, barycentric)."""
        if self._tree2d is None:
            c2 = self.centroids[:, :2]
            self._tree2d = cKDTree(c2)
            tri2 = self.vertices[self.faces][:, :, :2]
            self._radius2d = float(np.linalg.norm(tri2 - c2[:, None, :], axis=2).max())
        lists = self._tree2d.query_ball_point(xy, self._radius2d * (1.0 + 1e-9))
        counts = np.fromiter((len(c) for c in lists), dtype=np.intp, count=len(lists))
        fi = np.concatenate([np.asarray(c, dtype=np.intp) for c in lists] or [np.zeros(0, np.intp)])
        qi = np.repeat(np.arange(len(xy)), counts)
        tri = self.vertices[self.faces[fi]][:, :, :2]
        p = xy[qi]
        e1 = tri[:, 1] - tri[:, 0]
        e2 = tri[:, 2] - tri[:, 0]
        r = p - tri[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        ok = np.abs(det) > 1e-300
        safe = np.where(ok, det, 1.0)
        w1 = (r[:, 0] * e2[:, 1] - r[:, 1] * e2[:, 0]) / safe
        w2 = (e1[:, 0] * r[:, 1] - e1[:, 1] * r[:, 0]) / safe
        w0 = 1.0 - w1 - w2
        w = np.column_stack([w0, w1, w2])
        tol = 1e-9
        inside = ok & (np.all(w > tol, axis=1) if strict else np.all(w >= -tol, axis=1))
        return qi[inside], fi[inside], w[inside]


def closest_point_on_triangles(
    p: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    c: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest points on triangles ``(a, b, c)`` to points ``p`` (row by row).

    Ericson, *Real-Time Collision Detection*, §5.1.5, vectorised: the Voronoi region of the
    point (a vertex, an edge or the interior) decides the closest point.

    Parameters
    ----------
    p, a, b, c : ndarray, shape (N, 3)
        Query points and triangle vertices (any common frame and unit).

    Returns
    -------
    closest : ndarray, shape (N, 3)
        The closest points.
    barycentric : ndarray, shape (N, 3)
        Their weights of ``a``, ``b``, ``c``.
    """
    ab = b - a
    ac = c - a
    w = _barycentric_of_closest(
        p - a,
        ab,
        ac,
        np.einsum("ij,ij->i", ab, ab),
        np.einsum("ij,ij->i", ab, ac),
        np.einsum("ij,ij->i", ac, ac),
    )
    return a + w[:, 1:2] * ab + w[:, 2:] * ac, w


def _barycentric_of_closest(
    ap: NDArray[np.float64],
    ab: NDArray[np.float64],
    ac: NDArray[np.float64],
    ab2: NDArray[np.float64],
    abac: NDArray[np.float64],
    ac2: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Weights of ``a, b, c`` of the closest point (Ericson's regions), shape (N, 3).

    ``ap = p − a``, ``ab``, ``ac`` are the edge vectors and ``ab2 = ab·ab``,
    ``abac = ab·ac``, ``ac2 = ac·ac``; Ericson's six dot products follow from two of them.
    """
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    d3 = d1 - ab2
    d4 = d2 - abac
    d5 = d1 - abac
    d6 = d2 - ac2
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    n = len(ap)
    w = np.empty((n, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        # interior (the last case of Ericson's sequence)
        s = va + vb + vc
        w[:, 1] = vb / s
        w[:, 2] = vc / s
        w[:, 0] = 1.0 - w[:, 1] - w[:, 2]
        # the earlier cases take precedence: assign them in reverse order
        e43 = d4 - d3
        e56 = d5 - d6
        m = (va <= 0) & (e43 >= 0) & (e56 >= 0)  # edge bc
        if m.any():
            t = e43[m] / (e43[m] + e56[m])
            w[m] = np.column_stack([np.zeros_like(t), 1.0 - t, t])
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)  # edge ac
        if m.any():
            t = d2[m] / (d2[m] - d6[m])
            w[m] = np.column_stack([1.0 - t, np.zeros_like(t), t])
        w[(d6 >= 0) & (d5 <= d6)] = (0.0, 0.0, 1.0)  # vertex c
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)  # edge ab
        if m.any():
            t = d1[m] / (d1[m] - d3[m])
            w[m] = np.column_stack([1.0 - t, t, np.zeros_like(t)])
        w[(d3 >= 0) & (d4 <= d3)] = (0.0, 1.0, 0.0)  # vertex b
        w[(d1 <= 0) & (d2 <= 0)] = (1.0, 0.0, 0.0)  # vertex a
    return w


def height_surface_check(
    source: str | Path | MoldSurface, min_normal_z: float = 1e-6
) -> HeightSurfaceReport:
    """Tell whether a mesh is a single-valued height surface over the xy plane.

    A height surface ``z = h(x, y)`` is what a MuJoCo ``hfield`` can represent. The mesh
    passes if every face, after the orientation described in the module docstring, has a
    unit normal with z ≥ ``min_normal_z`` (no vertical or overhanging faces) and no face's
    projected centroid lies inside the projection of another face (no two layers).

    Parameters
    ----------
    source : path-like or MoldSurface
        An STL file (mesh in {M}) or a loaded mold.
    min_normal_z : float
        Smallest accepted z component of a face normal.

    Returns
    -------
    HeightSurfaceReport
        Truthy when the mesh is a height surface; ``reason`` says why not otherwise.

    Raises
    ------
    DataError
        If ``source`` is a file that is not a usable STL mesh.
    """
    mold = source if isinstance(source, MoldSurface) else MoldSurface.from_stl(source)
    nz = mold.face_normals[:, 2]
    c2 = mold.centroids[:, :2]
    qi, fi, _ = mold._vertical_hits(c2, strict=True)
    layers = np.bincount(qi, minlength=mold.n_faces)
    max_layers = int(layers.max()) if len(layers) else 0
    lo = mold.vertices.min(axis=0)
    hi = mold.vertices.max(axis=0)
    reason = ""
    if float(nz.min()) < min_normal_z:
        i = int(np.argmin(nz))
        reason = (
            f"face {i} has normal z {nz[i]:.3g} (< {min_normal_z:g}): the surface is "
            "vertical or overhangs there"
        )
    elif max_layers > 1:
        i = int(np.argmax(layers))
        reason = f"{max_layers} faces lie above the centroid of face {i}: the surface has layers"
    return HeightSurfaceReport(
        is_height_surface=not reason,
        reason=reason,
        min_normal_z=float(nz.min()),
        max_layers=max_layers,
        n_faces=mold.n_faces,
        xy_bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
    )


# ---------------------------------------------------------------------- helpers
def _load_stl(raw: bytes, path: Path) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Parse STL bytes into merged vertices and faces; raise DataError if that fails.

    The layout is decided here, not by trimesh's guess: a file whose size matches its
    binary header's triangle count is binary; anything else must be ASCII text starting
    with ``solid`` (trimesh would otherwise try to guess a text encoding of a truncated
    binary file). Every vertex must be finite and within :data:`MESH_EXTENT` of {M}'s
    origin.
    """
    import io

    if not raw:
        raise DataError("mold file is empty, expected an STL mesh", path)
    _check_stl_layout(raw, path)
    try:
        # unprocessed first: processing drops the faces of a NaN vertex without a word
        mesh = trimesh.load_mesh(io.BytesIO(raw), file_type="stl", process=False)
    except Exception as exc:  # trimesh raises many types for a malformed file
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"not an STL mesh ({first})", path) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError("holds no triangles: not an STL mesh, or an empty one", path)
    raw_vertices = np.asarray(mesh.vertices, dtype=np.float64)
    bad = ~(np.abs(raw_vertices) <= MESH_EXTENT).all(axis=1)  # NaN compares false
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"vertex {raw_vertices[i].tolist()} of triangle {i // 3} ({int(bad.sum())} of "
            f"{len(raw_vertices)} vertices so), expected finite coordinates within "
            f"{MESH_EXTENT:g} m of {{M}}'s origin (a mesh in metres; in millimetres?)",
            path,
        )
    mesh.process()  # as trimesh.load_mesh(..., process=True): merged vertices
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.intp)


#: Largest coordinate of a mold mesh in {M}, m: a mold on the UR5e's table (reach 0.85 m).
MESH_EXTENT = 100.0
#: Bytes of a binary STL's header (80 bytes of text, the uint32 triangle count) and of
#: one triangle record (normal, three vertices: 12 float32; a uint16 attribute).
_STL_HEADER, _STL_TRIANGLE = 84, 50


def _check_stl_layout(raw: bytes, path: Path) -> None:
    """Refuse bytes that are neither a consistent binary STL nor ASCII STL text."""
    if len(raw) >= _STL_HEADER:
        count = int.from_bytes(raw[80:84], "little")
        expected = _STL_HEADER + _STL_TRIANGLE * count
        if expected == len(raw):
            return
        binary_problem = (
            f"its binary header declares {count} triangles ({expected} bytes) but the file "
            f"has {len(raw)} bytes"
        )
    else:
        binary_problem = f"it has {len(raw)} bytes, fewer than a binary STL's 84-byte header"
    if not raw.lstrip().lower().startswith(b"solid"):
        raise DataError(f"not an STL mesh: {binary_problem} (truncated or corrupt?)", path)
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(
            f"not an STL mesh: {binary_problem}, and it is not ASCII STL text (UTF-8) either "
            f"(byte {exc.start} is 0x{raw[exc.start]:02x})",
            path,
        ) from None


def _orient_faces(v: NDArray[np.float64], f: NDArray[np.intp]) -> NDArray[np.intp]:
    """Consistent windings per connected part; closed parts outward, open sheets up."""
    f = f.copy()
    nf = len(f)
    # directed edges of every face; an undirected edge key groups the faces sharing it
    e_from = f.ravel()
    e_to = np.roll(f, -1, axis=1).ravel()
    e_face = np.repeat(np.arange(nf), 3)
    lo = np.minimum(e_from, e_to)
    hi = np.maximum(e_from, e_to)
    key = lo.astype(np.int64) * (int(v.shape[0]) + 1) + hi
    forward = e_from == lo
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = ks[1:] == ks[:-1]
    i0 = order[:-1][same]
    i1 = order[1:][same]
    fa, fb = e_face[i0], e_face[i1]
    # two faces are consistent if they run their shared edge in opposite directions
    need = forward[i0] == forward[i1]
    keep = fa != fb
    fa, fb, need = fa[keep], fb[keep], need[keep]
    pair = np.minimum(fa, fb).astype(np.int64) * nf + np.maximum(fa, fb)
    porder = np.argsort(pair, kind="stable")
    pair, need = pair[porder], need[porder]
    graph = coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(nf + 1, nf + 1)).tocsr()
    n_comp, labels = connected_components(graph[:nf, :nf], directed=False)
    # one breadth-first walk from a virtual node tied to one face of every part
    roots = np.unique(labels, return_index=True)[1]
    link = coo_matrix(
        (np.ones(len(roots)), (np.full(len(roots), nf), roots)), shape=(nf + 1, nf + 1)
    ).tocsr()
    bfs, pred = breadth_first_order(graph + link, nf, directed=False, return_predecessors=True)
    child = bfs[1:]
    parent = pred[child]
    tree = parent != nf
    flip_edge = np.zeros(len(child), dtype=bool)
    tk = np.minimum(child[tree], parent[tree]).astype(np.int64) * nf + np.maximum(
        child[tree], parent[tree]
    )
    flip_edge[tree] = need[np.searchsorted(pair, tk)]
    flip = np.zeros(nf + 1, dtype=bool)
    for c, p, fe in zip(child.tolist(), parent.tolist(), flip_edge.tolist(), strict=True):
        flip[c] = flip[p] ^ fe
    flip = flip[:nf]
    f[flip] = f[flip][:, ::-1]
    # orientation of each part: closed parts by signed volume, open sheets by mean normal z
    _, inv, counts = np.unique(ks, return_inverse=True, return_counts=True)
    open_face = np.zeros(nf, dtype=bool)
    open_face[e_face[order][counts[inv] == 1]] = True
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vol = np.einsum("ij,ij->i", tri[:, 0], cross)
    comp_open = np.bincount(labels, weights=open_face.astype(float), minlength=n_comp) > 0
    comp_vol = np.bincount(labels, weights=vol, minlength=n_comp)
    comp_up = np.bincount(labels, weights=cross[:, 2], minlength=n_comp)
    invert = np.where(comp_open, comp_up < 0.0, comp_vol < 0.0)
    bad = invert[labels]
    f[bad] = f[bad][:, ::-1]
    return f


def _angle_weighted_vertex_normals(
    v: NDArray[np.float64], f: NDArray[np.intp], face_normals: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Vertex normals as the sum of adjacent face normals weighted by the corner angle."""
    tri = v[f]
    out = np.zeros_like(v)
    for corner in range(3):
        e1 = tri[:, (corner + 1) % 3] - tri[:, corner]
        e2 = tri[:, (corner + 2) % 3] - tri[:, corner]
        cosang = np.einsum("ij,ij->i", e1, e2) / (
            np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
        )
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        for axis in range(3):
            out[:, axis] += np.bincount(
                f[:, corner], weights=ang * face_normals[:, axis], minlength=len(v)
            )
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return out / np.where(norm > 0.0, norm, 1.0)
