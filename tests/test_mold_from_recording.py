"""``posedyn mold --from-recording``: a mold STL from a recording's contact trace.

On the shipped demonstration 2 (a stroke over ``datasets/mold.stl`` placed at
``pipelines/layup.toml`` [mold] position) the built surface lies within 1 mm of the STL
where the tool went, ``normals`` on it gives the reference's normals within a few
degrees, and ``reproduce --planner offline`` completes on it. Synthetic strokes over
known surfaces (a tilted tool, a compliant tip, the TCP at the ball's centre, friction)
are rebuilt within 1 mm; a press at one spot, a motion in free space and a payload are
refused in one line naming the file.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner, Result
from scipy.spatial import cKDTree

from posedyn_cli.cli import cli
from posedyn_cli.geometry.frames import frame_from_z_and_y_hint
from posedyn_cli.geometry.mold import MoldSurface, height_surface_check
from posedyn_cli.geometry.quaternion import quat_from_matrix
from posedyn_cli.geometry.tip_contact import BallTip, contact_surface
from posedyn_cli.io.trajectory import pose_frame, read_trajectory, write_trajectory

REPO = Path(__file__).resolve().parents[1]
DEMO1 = REPO / "datasets" / "demos" / "layup-demo1.parquet"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
CAD = REPO / "datasets" / "mold.stl"
PIPELINE = REPO / "pipelines" / "layup.toml"
#: [mold] position of pipelines/layup.toml: where the CAD stood for the demonstrations.
CAD_POSITION = (0.5, 0.0, 0.0)
#: [cell] tip_radius of pipelines/layup.toml, m: "where the tool went" is this band.
TIP_RADIUS = 0.01


def _run(*args: object) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def _numbers(line: str) -> list[float]:
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", line)]


def _line(out: str, start: str) -> str:
    (line,) = [ln for ln in out.splitlines() if ln.startswith(start)]
    return line


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The mold built from demo 2 in {B} (the cell of pipelines/layup.toml), and stdout."""
    out = tmp_path_factory.mktemp("mold") / "built.stl"
    res = _run("mold", "--from-recording", DEMO2, "--pipeline", PIPELINE, "-o", out)
    assert res.exit_code == 0, res.output
    return out, res.stdout


def _band(trace_xy: np.ndarray, bounds: np.ndarray, step: float = 1e-3) -> np.ndarray:
    """Raster points (xy, m) within TIP_RADIUS of the trace, inside ``bounds``."""
    (x0, y0), (x1, y1) = bounds[0, :2], bounds[1, :2]
    gx, gy = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step), indexing="ij")
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    d, _ = cKDTree(trace_xy).query(xy)
    return xy[d <= TIP_RADIUS]


# ---------------------------------------------------------------- the shipped stroke
def test_the_shipped_stroke_gives_the_stl_within_1_mm_where_the_tool_went(built) -> None:
    stl, _ = built
    mine = MoldSurface.from_stl(stl)
    cad = MoldSurface.from_stl(CAD, CAD_POSITION)
    tool_xy = read_trajectory(DEMO2).positions[:, :2]
    band = _band(tool_xy, mine.bounds)
    assert len(band) > 1000
    # heights along z over the band, and the built vertices' distances to the CAD surface
    dz = mine.height_at(band) - cad.height_at(band)
    d, _ = cKDTree(tool_xy).query(mine.vertices[:, :2])
    inside = mine.vertices[d <= TIP_RADIUS]
    dist = cad.nearest(inside).distance
    print(
        f"band {len(band)} points: dz RMS {np.sqrt(np.mean(dz**2)) * 1e3:.3f} mm, max "
        f"{np.abs(dz).max() * 1e3:.3f} mm; {len(inside)} vertices: distance RMS "
        f"{np.sqrt(np.mean(dist**2)) * 1e3:.3f} mm, max {dist.max() * 1e3:.3f} mm"
    )
    assert np.abs(dz).max() < 1e-3
    assert len(inside) > 50 and dist.max() < 1e-3


def test_the_report_names_samples_coverage_residual_and_extrapolation(built) -> None:
    stl, out = built
    demo = read_trajectory(DEMO2)
    n_contact = int((demo.wrench[:, 2] >= 3.0).sum())
    assert _numbers(_line(out, "contact samples:"))[:2] == [n_contact, len(demo)]
    mine = MoldSurface.from_stl(stl)
    (x0, y0, _), (x1, y1, _) = mine.bounds
    footprint = _numbers(_line(out, "footprint:"))
    assert footprint[:4] == pytest.approx([x0, x1, y0, y1], abs=1e-4)
    covered = re.search(r"([\d.]+) cm\^2, ([\d.]+) % of the footprint", _line(out, "covered"))
    assert covered, out
    covered_cm2, share = float(covered[1]), float(covered[2])
    assert 0 < share < 100
    assert covered_cm2 == pytest.approx(share / 100 * (x1 - x0) * (y1 - y0) * 1e4, rel=0.01)
    rms, worst = _numbers(_line(out, "residual:"))
    # the report's residual is the offset contact points' distance to the written mesh
    tip = BallTip(radius=TIP_RADIUS, compliance=1 / 2500.0)
    touching = demo.wrench[:, 2] >= 3.0
    pts, _ = contact_surface(
        demo.positions[touching], demo.quaternions[touching], demo.wrench[touching, :3], tip
    )
    dist = mine.nearest(pts).distance
    assert rms == pytest.approx(np.sqrt(np.mean(dist**2)) * 1e3, abs=2e-3)
    assert worst == pytest.approx(dist.max() * 1e3, abs=2e-3)
    extrapolated = re.search(r"other ([\d.]+) % .* up to (\d+) mm", _line(out, "extrapolated:"))
    assert extrapolated, out
    assert float(extrapolated[1]) == pytest.approx(100 - share, abs=0.15)
    assert float(extrapolated[2]) > 50  # mm from the trace: the margin's corners at least


def test_the_built_stl_is_a_height_surface_the_simulator_reads(built) -> None:
    stl, _ = built
    report = height_surface_check(stl)
    assert report, report.reason
    assert report.max_layers == 1


def _normals(stl: Path, out: Path, *extra: object) -> np.ndarray:
    res = _run("normals", DEMO1, "--mold", stl, "-o", out, *extra)
    assert res.exit_code == 0, res.output
    return read_trajectory(out).data[["nx", "ny", "nz"]].to_numpy()


def test_normals_on_the_built_stl_agree_with_the_cad_within_a_few_degrees(built, tmp_path) -> None:
    stl, _ = built
    cad_position = ",".join(str(v) for v in CAD_POSITION)
    n_cad = _normals(CAD, tmp_path / "ref-cad.parquet", "--mold-position", cad_position)
    n_mine = _normals(stl, tmp_path / "ref-built.parquet")  # written in {B}: position 0
    angle = np.degrees(np.arccos(np.clip(np.sum(n_cad * n_mine, axis=1), -1.0, 1.0)))
    print(f"normals: max {angle.max():.3f} deg, RMS {np.sqrt(np.mean(angle**2)):.3f} deg")
    assert angle.max() < 3.0


def test_mold_position_writes_the_stl_in_that_frame(built, tmp_path) -> None:
    stl, _ = built
    shifted = tmp_path / "in-m.stl"
    res = _run(
        "mold", "--from-recording", DEMO2, "--pipeline", PIPELINE, "-o", shifted,
        "--mold-position", "0.5,0,0",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "--mold-position 0.5,0,0" in res.stdout
    in_b = MoldSurface.from_stl(stl)
    in_m = MoldSurface.from_stl(shifted)
    assert np.allclose(in_m.vertices_m + [0.5, 0.0, 0.0], in_b.vertices_m, atol=1e-6)
    n_b = _normals(stl, tmp_path / "b.parquet")
    n_m = _normals(shifted, tmp_path / "m.parquet", "--mold-position", "0.5,0,0")
    assert np.allclose(n_b, n_m, atol=1e-6)


@pytest.mark.slow
def test_reproduce_offline_completes_on_the_built_mold(built, tmp_path) -> None:
    stl, _ = built
    text = PIPELINE.read_text()
    assert '"../datasets/mold.stl"' in text and "position = [0.5, 0.0, 0.0]" in text
    text = text.replace('"../datasets/mold.stl"', f'"{stl}"').replace(
        "position = [0.5, 0.0, 0.0]", "position = [0.0, 0.0, 0.0]", 1
    )
    pipeline = tmp_path / "no-cad.toml"
    pipeline.write_text(text)
    run = tmp_path / "run"
    res = _run(
        "reproduce", "--pipeline", pipeline, "--demo", DEMO2, "--planner", "offline",
        "--scenario", "nominal", "-o", run, "--no-progress",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    metrics = json.loads((run / "metrics.json").read_text())
    print(res.stdout.strip())
    assert metrics["completed"] is True and metrics["aborted"] is False
    assert metrics["coverage"] >= 0.9


# ---------------------------------------------------------------- synthetic recordings
def _bump(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A tilted, curved surface: heights (m) and outward unit normals at ``xy`` (m, {B})."""
    x, y = xy[:, 0], xy[:, 1]
    z = 0.1 + 0.15 * (x - 0.5) - 0.1 * y + 0.01 * np.cos(12 * (x - 0.5)) * np.cos(9 * y)
    zx = 0.15 - 0.12 * np.sin(12 * (x - 0.5)) * np.cos(9 * y)
    zy = -0.1 - 0.09 * np.cos(12 * (x - 0.5)) * np.sin(9 * y)
    n = np.column_stack([-zx, -zy, np.ones_like(x)])
    return z, n / np.linalg.norm(n, axis=1, keepdims=True)


def _stroke_recording(
    path: Path,
    xy: np.ndarray,
    tip: BallTip,
    tilt: float = 0.0,
    force: float = 12.0,
    friction: float = 0.1,
    seed: int = 0,
) -> Path:
    """A demo over :func:`_bump` along ``xy``: the tool tilted by ``tilt`` rad from the
    normal, pressing with ``force`` N, friction along the motion, sensor noise 0.3 N."""
    rng = np.random.default_rng(seed)
    z, n = _bump(xy)
    surface = np.column_stack([xy, z])
    v = np.gradient(surface, axis=0)
    v -= np.sum(v * n, axis=1, keepdims=True) * n
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    # tool axis into the surface, tilted about the motion's normal-plane axis
    side = np.cross(n, v)
    z_tool = -(np.cos(tilt) * n + np.sin(tilt) * side)
    frames = frame_from_z_and_y_hint(z_tool, v)
    f_b = force * (-n + friction * v) + rng.normal(0.0, 0.3, (len(xy), 3))
    f_e = np.einsum("nji,nj->ni", frames, f_b)
    centre = surface + tip.radius * n
    along = (tip.radius if tip.tcp == "end" else 0.0) + tip.compliance * f_e[:, 2]
    tcp = centre + along[:, None] * z_tool
    t = np.arange(len(xy)) * 0.02
    zeros = np.zeros(len(xy))
    df = pose_frame(
        t, tcp, quat_from_matrix(frames),
        fx=f_e[:, 0], fy=f_e[:, 1], fz=f_e[:, 2], tx=zeros, ty=zeros, tz=zeros,
    )  # fmt: skip
    write_trajectory(path, df, kind="demo", wrench_frame="E")
    return path


def _zigzag(n: int = 600) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([0.5 + 0.04 * np.sin(2 * np.pi * 1.5 * s), -0.15 + 0.3 * s])


def _straight(n: int = 400) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([0.45 + 0.1 * s, 0.02 + 0.1 * s])


SYNTHETIC: dict[str, tuple[Callable[[], np.ndarray], BallTip, float, tuple[str, ...]]] = {
    # name: path, tip, tool tilt (rad), the mold options that describe that tip
    "zig-zag, rigid, TCP at the end": (
        _zigzag, BallTip(0.01), 0.0, ("--tip-radius", "0.01", "--tip-compliance", "0"),
    ),
    "zig-zag, tool tilted 15 deg, compliant": (
        _zigzag, BallTip(0.01, 4e-4), 0.26, ("--tip-radius", "0.01", "--tip-compliance", "4e-4"),
    ),
    "straight, TCP at the centre of a 6 mm ball": (
        _straight, BallTip(0.006, 0.0, "centre"), 0.15,
        ("--tip-radius", "0.006", "--tip-compliance", "0", "--tcp", "centre"),
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(SYNTHETIC))
def test_a_synthetic_stroke_rebuilds_its_surface_within_1_mm(name, tmp_path) -> None:
    path_of, tip, tilt, options = SYNTHETIC[name]
    xy = path_of()
    demo = _stroke_recording(tmp_path / "demo.parquet", xy, tip, tilt)
    out = tmp_path / "mold.stl"
    res = _run("mold", "--from-recording", demo, "-o", out, *options)
    assert res.exit_code == 0, res.output
    assert "(--tip-radius and --tip-compliance" in res.stdout
    mine = MoldSurface.from_stl(out)
    band = _band(xy, mine.bounds)
    dz = mine.height_at(band) - _bump(band)[0]
    print(
        f"{name}: dz RMS {np.sqrt(np.mean(dz**2)) * 1e3:.3f} mm, "
        f"max {np.abs(dz).max() * 1e3:.3f} mm"
    )
    assert np.abs(dz).max() < 1e-3
    rms, worst = _numbers(_line(res.stdout, "residual:"))
    assert 0 < rms <= worst < 1.0


def test_the_slopes_across_a_straight_stroke_come_from_the_force(tmp_path) -> None:
    # a straight stroke pins no slope across itself by its heights: the forces do
    tip = BallTip(0.01)
    demo = _stroke_recording(tmp_path / "demo.parquet", _straight(), tip, friction=0.0)
    out = tmp_path / "mold.stl"
    assert _run("mold", "--from-recording", demo, "-o", out, "--tip-radius", "0.01").exit_code == 0
    mine = MoldSurface.from_stl(out)
    across = np.array([-1.0, 1.0]) / np.sqrt(2.0)  # the path runs along (1, 1)
    mid = np.array([0.5, 0.07])
    offsets = np.array([-0.02, 0.02])[:, None] * across
    built_slope = np.diff(mine.height_at(mid + offsets))[0] / 0.04
    true_slope = np.diff(_bump(mid + offsets)[0])[0] / 0.04
    assert built_slope == pytest.approx(true_slope, abs=0.02)


# ---------------------------------------------------------------- refusals
def _flat_recording(path: Path, xy: np.ndarray, fz: np.ndarray) -> Path:
    n = len(xy)
    pos = np.column_stack([xy, np.full(n, 0.1)])
    quat = np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))  # tool z along -z_B
    zeros = np.zeros(n)
    df = pose_frame(
        np.arange(n) * 0.02, pos, quat, fx=zeros, fy=zeros, fz=fz, tx=zeros, ty=zeros, tz=zeros
    )
    write_trajectory(path, df, kind="demo", wrench_frame="E")
    return path


def _press(path: Path) -> Path:
    rng = np.random.default_rng(1)
    xy = np.array([0.5, 0.0]) + np.cumsum(rng.normal(0.0, 2e-4, (300, 2)), axis=0)
    return _flat_recording(path, xy, 10.0 + rng.normal(0.0, 0.3, 300))


def _free_space(path: Path) -> Path:
    rng = np.random.default_rng(2)
    s = np.linspace(0.0, 1.0, 300)
    xy = np.column_stack([0.4 + 0.2 * s, 0.1 * s])
    return _flat_recording(path, xy, rng.normal(0.0, 0.3, 300))


def _payload(path: Path) -> Path:
    s = np.linspace(0.0, 1.0, 300)
    return _flat_recording(path, np.column_stack([0.4 + 0.2 * s, 0.1 * s]), np.full(300, -4.5))


REFUSED = {
    "a press at one spot": (_press, "a press at one spot"),
    "free-space motion": (_free_space, "a motion in free space touches no surface"),
    "a payload": (
        _payload,
        "0 contact samples (fz >= 3 N; fz runs -4.5 to -4.5 N over 300 samples)",
    ),
    "a payload, by name": (_payload, "(a payload?)"),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_recording_without_a_surface_is_refused_in_one_line(name, tmp_path) -> None:
    make, words = REFUSED[name]
    demo = make(tmp_path / "demo.parquet")
    out = tmp_path / "mold.stl"
    res = _run("mold", "--from-recording", demo, "-o", out)
    assert res.exit_code == 1, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert str(demo) in lines[0] and words in lines[0], lines[0]
    assert "Traceback" not in res.output
    assert not out.exists()
    print(lines[0])


def test_the_press_message_says_how_far_the_guess_would_reach(tmp_path) -> None:
    demo = _press(tmp_path / "demo.parquet")
    res = _run("mold", "--from-recording", demo, "-o", tmp_path / "m.stl", "--tip-radius", "0.01")
    xy = read_trajectory(demo).positions[:, :2]
    centred = xy - xy.mean(axis=0)
    along = centred @ np.linalg.svd(centred, full_matrices=False)[2][0]
    span_mm = (along.max() - along.min()) * 1e3
    match = re.search(r"\((\d+) mm along the surface\).* beyond (\d+) mm", res.stderr)
    assert match, res.stderr
    assert int(match[1]) == round(span_mm)
    assert int(match[2]) == round(span_mm / 2 + 10)


def test_a_recording_without_a_wrench_is_refused(tmp_path) -> None:
    n = 50
    df = pose_frame(np.arange(n) * 0.02, np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)))
    demo = tmp_path / "demo.parquet"
    write_trajectory(demo, df, kind="demo")
    res = _run("mold", "--from-recording", demo, "-o", tmp_path / "m.stl")
    assert res.exit_code == 1
    assert len(res.stderr.strip().splitlines()) == 1 and "no wrench columns" in res.stderr


@pytest.mark.parametrize(
    ("option", "value"),
    [("--tip-radius", "0.5"), ("--margin", "nan"), ("--contact-force", "-1"), ("--cell", "0")],
)
def test_out_of_range_options_are_usage_errors(option, value, tmp_path) -> None:
    out = tmp_path / "m.stl"
    res = _run("mold", "--from-recording", DEMO2, "-o", out, option, value)
    assert res.exit_code == 2, res.output
    assert option in res.stderr and not out.exists()


def test_the_tip_model_matters_a_compliant_tip_read_as_rigid_sinks(tmp_path) -> None:
    # the negative control of the synthetic rebuilds: the pad's give (4e-4 m/N x 12 N)
    # is not taken out when the tip is read as rigid, so the surface comes out that low
    tip = BallTip(0.01, 4e-4)
    xy = _zigzag()
    demo = _stroke_recording(tmp_path / "demo.parquet", xy, tip, 0.26)
    out = tmp_path / "mold.stl"
    res = _run("mold", "--from-recording", demo, "-o", out, "--tip-compliance", "0")
    assert res.exit_code == 0, res.output
    mine = MoldSurface.from_stl(out)
    band = _band(xy, mine.bounds)
    dz = mine.height_at(band) - _bump(band)[0]
    sink = 4e-4 * 12.0 * np.cos(0.26)  # along the tilted tool axis, seen along z
    print(f"read as rigid: median dz {np.median(dz) * 1e3:.3f} mm, the sink {sink * 1e3:.3f} mm")
    assert np.median(dz) == pytest.approx(-sink, abs=1e-3)


def test_without_a_pipeline_the_recordings_own_cell_gives_the_tip(built, tmp_path) -> None:
    stl, _ = built
    out = tmp_path / "own.stl"
    res = _run("mold", "--from-recording", DEMO2, "-o", out)
    assert res.exit_code == 0, res.output
    assert "(the recording's cell)" in _line(res.stdout, "tip:")
    assert np.allclose(MoldSurface.from_stl(out).vertices_m, MoldSurface.from_stl(stl).vertices_m)


def test_the_fit_takes_the_slope_across_a_straight_stroke_from_the_normals() -> None:
    from posedyn_cli.geometry.height_field import fit_height_field, grid_over

    s = np.linspace(0.0, 0.1, 200)
    xy = np.column_stack([s, np.zeros_like(s)])  # along x; the plane rises along y
    z = 0.1 + 0.2 * xy[:, 1]
    x, y = grid_over(xy, 0.005, 0.03)
    common = {"height_sd": 3e-4, "stiffness": 50.0, "tension": 1e-3}
    pts = np.column_stack([xy, z])
    across = np.tile([0.0, 1.0], (len(s), 1))
    with_slopes = fit_height_field(
        pts, x, y, slopes=np.full(len(s), 0.2), slope_directions=across, **common
    )
    without = fit_height_field(pts, x, y, **common)
    probe = np.array([[0.05, 0.02]])
    assert with_slopes.height(probe)[0] == pytest.approx(0.1 + 0.2 * 0.02, abs=2e-4)
    # heights on a line alone leave the cross slope to the tension: flat
    assert without.height(probe)[0] == pytest.approx(0.1, abs=2e-4)


def test_the_recording_as_output_is_refused_and_kept(tmp_path) -> None:
    demo = tmp_path / "demo.parquet"
    demo.write_bytes(DEMO2.read_bytes())
    res = _run("mold", "--from-recording", demo, "-o", demo)
    assert res.exit_code == 2, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and "is the input" in res.stderr
    assert demo.read_bytes() == DEMO2.read_bytes()
