"""The mold surface and the ``normals`` stage on analytic surfaces, the default mold, the CLI."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from surface_fixtures import (
    REPO,
    AnalyticSurface,
    cylinder,
    demo_samples,
    mold_height_function,
    plane,
    sphere,
    write_demo,
)

from posedyn_cli import __version__
from posedyn_cli.cli import cli
from posedyn_cli.errors import DataError
from posedyn_cli.geometry.mold import (
    MoldSurface,
    closest_point_on_triangles,
    height_surface_check,
)
from posedyn_cli.geometry.quaternion import matrix_from_quat
from posedyn_cli.io.trajectory import Trajectory, pose_frame, read_trajectory
from posedyn_cli.stages.normals import NormalsSettings, compute_reference, local_velocity

MOLD_STL = REPO / "datasets" / "mold.stl"
PIPELINE = REPO / "pipelines" / "layup.toml"
PLACEMENT = np.array([0.3, -0.1, 0.05])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))


def _brute_force(mold: MoldSurface, q: np.ndarray) -> np.ndarray:
    tri = mold.vertices[mold.faces]
    out = np.empty(len(q))
    for i, p in enumerate(q):
        cp, _ = closest_point_on_triangles(
            np.tile(p, (len(tri), 1)), tri[:, 0], tri[:, 1], tri[:, 2]
        )
        out[i] = np.linalg.norm(cp - p, axis=1).min()
    return out


# ---------------------------------------------------------------- analytic surfaces via the CLI
@pytest.mark.parametrize("make", [plane, cylinder, sphere], ids=["plane", "cylinder", "sphere"])
def test_analytic_surface_end_to_end(make, tmp_path: Path) -> None:
    surf: AnalyticSurface = make()
    stl = surf.write_stl(tmp_path / f"{surf.name}.stl", flip_every=7)  # windings mixed
    offset = 0.002  # 2 mm above the surface, along the normal
    samples = demo_samples(surf.path, start_rest=0.4, pauses=((4.0, 0.8),))
    on_surface = samples.positions
    positions = on_surface + offset * surf.normal(on_surface) + PLACEMENT
    demo = write_demo(tmp_path / "demo1.parquet", positions)
    out = tmp_path / "ref.parquet"
    position_arg = ",".join(str(v) for v in PLACEMENT)
    result = CliRunner().invoke(
        cli,
        ["normals", str(demo), "--mold", str(stl), "-o", str(out), "--mold-position", position_arg],
    )
    assert result.exit_code == 0, result.output
    ref = read_trajectory(out, kinds=["reference"])
    n_file = ref.data[["nx", "ny", "nz"]].to_numpy()
    n_true = surf.normal(on_surface)
    assert _angle_deg(n_file, n_true).max() < 0.5
    assert np.allclose(ref.positions, positions, atol=1e-12)  # positions stay the demo's
    assert np.abs(ref.data["surface_distance"].to_numpy() - offset).max() < 1e-4
    rot = matrix_from_quat(ref.quaternions)
    eye = np.einsum("nji,njk->nik", rot, rot)
    assert np.abs(eye - np.eye(3)).max() < 1e-9
    assert np.abs(np.linalg.det(rot) - 1.0).max() < 1e-9
    x_axis, y_axis, z_axis = rot[:, :, 0], rot[:, :, 1], rot[:, :, 2]
    assert np.abs(np.cross(x_axis, y_axis) - z_axis).max() < 1e-9  # right-handed
    assert np.abs(z_axis + n_file).max() < 1e-9  # z into the surface
    true_y = samples.tangents - np.sum(samples.tangents * n_true, axis=1)[:, None] * n_true
    assert _angle_deg(y_axis, true_y).max() < 1.0  # held and leading samples included
    assert ref.meta["stats"]["held_rows"] >= 60


def test_winding_and_orientation_rules(tmp_path: Path) -> None:
    surf = sphere()
    consistent = MoldSurface(surf.vertices, surf.faces)
    mixed = MoldSurface.from_stl(surf.write_stl(tmp_path / "s.stl", flip_every=3))
    assert (mixed.face_normals[:, 2] > 0).all()
    assert np.allclose(
        np.sort(mixed.vertex_normals[:, 2]), np.sort(consistent.vertex_normals[:, 2]), atol=1e-6
    )
    # a closed mesh is oriented outward, whatever its windings
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    faces = ball.faces.copy()
    faces[::2] = faces[::2, ::-1]
    closed = MoldSurface(ball.vertices, faces)
    assert (np.sum(closed.face_normals * closed.centroids, axis=1) > 0).all()


def test_nearest_is_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    mold = MoldSurface(sphere().vertices, sphere().faces, position=PLACEMENT)
    q = rng.uniform(mold.bounds[0] - 0.03, mold.bounds[1] + 0.03, size=(150, 3))
    ours = mold.nearest(q)
    assert np.allclose(ours.distance, _brute_force(mold, q), atol=1e-12, rtol=0)
    tm = trimesh.Trimesh(mold.vertices, mold.faces, process=False)
    _, d_tm, _ = trimesh.proximity.closest_point(tm, q)
    assert (ours.distance <= d_tm + 1e-12).all()
    # the closest point is on the reported face and at the reported distance
    assert np.allclose(np.linalg.norm(ours.closest - q, axis=1), ours.distance)
    assert np.allclose(ours.barycentric.sum(axis=1), 1.0)
    assert (ours.barycentric >= -1e-12).all()


def test_default_mold_nearest_exact_and_signed() -> None:
    mold = MoldSurface.from_stl(MOLD_STL, (0.5, 0.0, 0.0))
    height = mold_height_function()
    rng = np.random.default_rng(5)
    xy = rng.uniform([-0.18, -0.28], [0.18, 0.28], size=(60, 2))
    dz = rng.uniform(-0.01, 0.01, size=60)
    q = np.column_stack([xy[:, 0] + 0.5, xy[:, 1], height(xy[:, 0], xy[:, 1]) + dz])
    hit = mold.nearest(q)
    assert np.allclose(hit.distance, _brute_force(mold, q), atol=1e-12, rtol=0)
    assert (np.sign(hit.signed_distance) == np.sign(dz)).all()
    assert np.allclose(mold.signed_distance(q), hit.signed_distance)
    assert (mold.distance_lower_bound(q) <= hit.distance + 1e-15).all()


def test_default_mold_gives_analytic_normals(tmp_path: Path) -> None:
    height = mold_height_function()
    mold = MoldSurface.from_stl(MOLD_STL, (0.5, 0.0, 0.0))
    s = np.linspace(0, 1, 500)
    x = -0.15 + 0.3 * s
    y = 0.22 * np.sin(2 * np.pi * s)
    pos = np.column_stack([x + 0.5, y, height(x, y)])
    demo = read_trajectory(write_demo(tmp_path / "d.parquet", pos))
    df = compute_reference(demo, mold)
    h = 1e-6
    hx = (height(x + h, y) - height(x - h, y)) / (2 * h)
    hy = (height(x, y + h) - height(x, y - h)) / (2 * h)
    n_true = np.column_stack([-hx, -hy, np.ones_like(x)])
    assert _angle_deg(df[["nx", "ny", "nz"]].to_numpy(), n_true).max() < 0.5
    assert np.abs(df["surface_distance"]).max() < 1e-4
    rot = matrix_from_quat(df[["qw", "qx", "qy", "qz"]].to_numpy())
    tangent = np.column_stack(
        [
            np.full_like(s, 0.3),
            0.22 * 2 * np.pi * np.cos(2 * np.pi * s),
            0.3 * hx + 0.22 * 2 * np.pi * np.cos(2 * np.pi * s) * hy,
        ]
    )
    assert _angle_deg(rot[:, :, 1], tangent).max() < 1.0  # y follows the stroke
    assert (rot[:, 2, 2] < -0.95).all()  # tool z points down into the mold


def test_height_surface_check_and_height_at() -> None:
    report = height_surface_check(MOLD_STL)
    assert report and report.max_layers == 1 and report.n_faces == 19200
    assert report.min_normal_z > 0.9
    mold = MoldSurface.from_stl(MOLD_STL, (0.5, 0.0, 0.0))
    height = mold_height_function()
    xy = np.random.default_rng(2).uniform([-0.19, -0.29], [0.19, 0.29], size=(500, 2))
    z = mold.height_at(xy + [0.5, 0.0])
    assert np.abs(z - height(xy[:, 0], xy[:, 1])).max() < 5e-5
    assert np.isnan(mold.height_at([[2.0, 2.0]])).all()
    # two stacked sheets and a closed ball are not height surfaces
    p = plane()
    stacked = MoldSurface(
        np.vstack([p.vertices, p.vertices + [0.003, 0.002, 0.05]]),
        np.vstack([p.faces, p.faces + len(p.vertices)]),
    )
    layered = height_surface_check(stacked)
    assert not layered and layered.max_layers == 2 and "layers" in layered.reason
    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.1)
    closed = height_surface_check(MoldSurface(ball.vertices, ball.faces))
    assert not closed and "overhangs" in closed.reason


def test_direction_smoothing_and_velocity() -> None:
    t = np.cumsum(np.random.default_rng(1).uniform(0.01, 0.03, 300))  # uneven sampling
    pos = np.column_stack([np.sin(t), t**2, 0.5 * t])
    v = local_velocity(t, pos, 0.2)
    true = np.column_stack([np.cos(t), 2 * t, np.full_like(t, 0.5)])
    assert np.abs(v[:, 1:] - true[:, 1:]).max() < 1e-9  # a quadratic fit is exact for t², t
    assert np.abs(v[10:-10] - true[10:-10]).max() < 1.5e-3  # bias ≈ x''' a²/10, a = 0.1 s
    assert np.abs(v - true).max() < 5e-3  # the window slides inwards at the ends
    assert np.allclose(local_velocity(t[:2], pos[:2], 0.2), (pos[1] - pos[0]) / (t[1] - t[0]))
    # sensor jitter: the smoothed direction stays close to the tangent, the raw one does not
    surf = plane()
    samples = demo_samples(surf.path, noise=5e-5, seed=4)
    mold = MoldSurface(surf.vertices, surf.faces)
    demo = demo_in_memory(samples.positions)
    n = surf.normal(samples.positions)
    true_y = samples.tangents - np.sum(samples.tangents * n, axis=1)[:, None] * n
    errors = {}
    for window in (0.0, NormalsSettings().smoothing):
        df = compute_reference(demo, mold, NormalsSettings(smoothing=window))
        y_axis = matrix_from_quat(df[["qw", "qx", "qy", "qz"]].to_numpy())[:, :, 1]
        errors[window] = _angle_deg(y_axis, true_y)
    raw, smooth = errors[0.0], errors[NormalsSettings().smoothing]
    assert np.median(smooth) < 0.4 and smooth.max() < 2.5
    assert np.median(raw) > 3 * np.median(smooth) and raw.max() > 5.0


def demo_in_memory(positions: np.ndarray) -> Trajectory:
    """A demo Trajectory in memory (no file), for compute_reference."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(positions), 1))
    return Trajectory(pose_frame(np.arange(len(positions)) * 0.02, positions, q), kind="demo")


def test_never_moving_demo_is_an_error() -> None:
    surf = plane()
    mold = MoldSurface(surf.vertices, surf.faces)
    pos = np.tile(surf.path(np.array([0.5])), (10, 1))
    with pytest.raises(DataError, match="never moves faster than --min-speed"):
        compute_reference(demo_in_memory(pos), mold)


# ---------------------------------------------------------------- CLI
@pytest.fixture
def default_demo(tmp_path: Path) -> Path:
    height = mold_height_function()
    s = np.linspace(0, 1, 200)
    x, y = -0.1 + 0.2 * s, 0.1 * np.sin(2 * np.pi * s)
    return write_demo(
        tmp_path / "demo1.parquet", np.column_stack([x + 0.5, y, height(x, y) + 0.001])
    )


def test_cli_with_pipeline_writes_metadata(default_demo: Path, tmp_path: Path) -> None:
    out = tmp_path / "reference.parquet"
    result = CliRunner().invoke(
        cli,
        [
            "normals",
            str(default_demo),
            "--pipeline",
            str(PIPELINE),
            "-o",
            str(out),
            "--smoothing",
            "0.1",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "wrote" in result.output
    ref = read_trajectory(out, kinds=["reference"])
    assert list(ref.data.columns) == [
        "t",
        "x",
        "y",
        "z",
        "qw",
        "qx",
        "qy",
        "qz",
        "nx",
        "ny",
        "nz",
        "surface_distance",
    ]
    meta = ref.meta
    assert meta["mold"]["position"] == [0.5, 0.0, 0.0]
    assert meta["mold"]["sha256"] == __import__("hashlib").sha256(MOLD_STL.read_bytes()).hexdigest()
    assert Path(meta["mold"]["path"]).resolve() == MOLD_STL.resolve()
    assert meta["settings"] == {
        "max_distance": 0.01,
        "min_speed": 0.002,
        "smoothing": 0.1,
        "heading": "motion",
    }
    assert meta["demo"] == {"source": "test"}
    assert ref.fields["nx"]["frame"] == "B" and "outward" in ref.fields["nx"]["description"]
    assert ref.fields["surface_distance"]["unit"] == "m"


def test_cli_far_demo_and_explicit_position_wins(default_demo: Path, tmp_path: Path) -> None:
    out = tmp_path / "reference.parquet"
    result = CliRunner().invoke(
        cli,
        [
            "normals",
            str(default_demo),
            "--pipeline",
            str(PIPELINE),
            "--mold-position",
            "0,0,0",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 1
    assert str(default_demo) in result.output
    assert "from the mold surface" in result.output and "--max-distance 0.01" in result.output
    assert "units" in result.output and "Traceback" not in result.output
    assert not out.exists()
    # a demo slightly beyond the tolerance: the exact distance and the row are named
    result = CliRunner().invoke(
        cli,
        [
            "normals",
            str(default_demo),
            "--mold",
            str(MOLD_STL),
            "--mold-position",
            "0.5,0,-0.004",
            "--max-distance",
            "0.0045",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 1
    assert re.search(r"row \d+ is 0\.00[45]\d* m from the mold surface", result.output)
    assert "0.0045" in result.output
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--mold-position", "1,2"], 2, "x,y,z"),
        (["--max-distance", "-1"], 2, "--max-distance"),
        (["--no-mold"], 2, "no mold"),
        (["--mold-garbage"], 1, "not an STL mesh"),
        (["--mold-missing"], 1, "no such mold file"),
    ],
)
def test_cli_usage_and_mold_errors(
    default_demo: Path, tmp_path: Path, args: list[str], code: int, message: str
) -> None:
    out = tmp_path / "reference.parquet"
    mold = ["--mold", str(MOLD_STL)]
    if args == ["--no-mold"]:
        args, mold = [], []
    elif args == ["--mold-garbage"]:
        bad = tmp_path / "bad.stl"
        bad.write_bytes(b"this is not a mesh\n" * 10)
        args, mold = [], ["--mold", str(bad)]
    elif args == ["--mold-missing"]:
        args, mold = [], ["--mold", str(tmp_path / "nope.stl")]
    result = CliRunner().invoke(cli, ["normals", str(default_demo), *mold, "-o", str(out), *args])
    assert result.exit_code == code, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_cli_help_and_version() -> None:
    runner = CliRunner()
    result = runner.invoke(cli, ["--help"])
    assert result.exit_code == 0 and "normals" in result.output
    result = runner.invoke(cli, ["--version"])
    assert result.exit_code == 0 and __version__ in result.output
    result = runner.invoke(cli, ["normals", "--help"])
    assert result.exit_code == 0
    for text in (
        "--mold",
        "--mold-position",
        "--pipeline",
        "--max-distance",
        "default: 0.01",
        "--min-speed",
        "--smoothing",
    ):
        assert text in result.output
    proc = subprocess.run(
        [sys.executable, "-m", "posedyn_cli", "--help"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert proc.returncode == 0 and "normals" in proc.stdout


def test_cli_pipeline_tables_and_precedence(default_demo: Path, tmp_path: Path) -> None:
    pipe = tmp_path / "p.toml"
    pipe.write_text(
        f'[mold]\nstl = "{MOLD_STL}"\nposition = [0.5, 0.0, 0.0]\n'
        '[normals]\nsmoothing = 0.3\nmin_speed = 0.001\nheading = "fixed"\n'
    )
    out = tmp_path / "ref.parquet"
    runner = CliRunner()
    result = runner.invoke(
        cli, ["normals", str(default_demo), "--pipeline", str(pipe), "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert read_trajectory(out).meta["settings"] == {
        "max_distance": 0.01,
        "min_speed": 0.001,
        "smoothing": 0.3,
        "heading": "fixed",
    }
    result = runner.invoke(
        cli,
        [
            "normals",
            str(default_demo),
            "--pipeline",
            str(pipe),
            "--smoothing",
            "0.15",
            "--heading",
            "motion",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert read_trajectory(out).meta["settings"]["smoothing"] == 0.15
    assert read_trajectory(out).meta["settings"]["heading"] == "motion"
    bad = runner.invoke(
        cli, ["normals", str(default_demo), "--pipeline", str(pipe), "--heading", "x", "-o", "r"]
    )
    assert bad.exit_code == 2 and "'x' is not one of 'motion', 'fixed'" in bad.output
    # --mold wins over [mold].stl: a missing file named on the command line is reported
    result = runner.invoke(
        cli,
        [
            "normals",
            str(default_demo),
            "--pipeline",
            str(pipe),
            "--mold",
            str(tmp_path / "other.stl"),
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 1 and "other.stl: no such mold file" in result.output
    pipe.write_text(f'[mold]\nstl = "{MOLD_STL}"\n[normals]\nsmoothness = 0.3\n')
    out.unlink()
    result = runner.invoke(
        cli, ["normals", str(default_demo), "--pipeline", str(pipe), "-o", str(out)]
    )
    assert result.exit_code == 2
    assert "unknown key normals.smoothness" in result.output and str(pipe) in result.output
    assert not out.exists()


def test_fixed_heading_keeps_the_first_direction_through_a_reversal(tmp_path: Path) -> None:
    """heading = "fixed": y is the first direction of motion carried to each tangent plane,
    through a reversal; "motion" turns y round with the motion."""
    surf = cylinder()
    mold = MoldSurface.from_stl(surf.write_stl(tmp_path / "cyl.stl"), (0.0, 0.0, 0.0))
    t = np.arange(0.0, 4.0, 0.02)
    # 8 cm out diagonally across the cylinder's curvature and back, at about 4 cm/s
    u = np.where(t < 2.0, t / 2.0, 2.0 - t / 2.0)
    phi = -0.2 + 0.3 * u
    pos = np.column_stack([-0.05 + 0.05 * u, 0.2 * np.sin(phi), -0.05 + 0.2 * np.cos(phi) + 1e-4])
    demo = Trajectory(pose_frame(t, pos, np.tile([1.0, 0, 0, 0], (len(t), 1))), "demo", {}, {})
    ys = {}
    for heading in ("motion", "fixed"):
        ref = compute_reference(demo, mold, NormalsSettings(smoothing=0.2, heading=heading))
        r = matrix_from_quat(ref[["qw", "qx", "qy", "qz"]].to_numpy())
        normal = ref[["nx", "ny", "nz"]].to_numpy()
        np.testing.assert_allclose(np.einsum("ij,ij->i", r[:, :, 2], normal), -1.0, atol=1e-9)
        ys[heading] = (r[:, :, 1], normal)
    y_motion, _ = ys["motion"]
    y_fixed, normal = ys["fixed"]
    first = y_motion[0]
    carried = first - np.einsum("ij,j->i", normal, first)[:, None] * normal
    carried /= np.linalg.norm(carried, axis=1, keepdims=True)
    np.testing.assert_allclose(y_fixed, carried, atol=1e-9)
    back = t > 2.5
    assert np.all(np.einsum("ij,ij->i", y_motion[back], carried[back]) < -0.9)
    with pytest.raises(ValueError, match="heading must be one of motion, fixed"):
        NormalsSettings(heading="forward")
