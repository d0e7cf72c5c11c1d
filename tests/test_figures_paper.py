"""The paper's figures beyond the top views: Fig. 3, Fig. 6, the 3-D views and the bands.

Each figure is drawn from small synthetic inputs and checked for its axes, labels and the
number of lines, frames or bands it must have; the file-level checks (``posedyn figures``
on demo, reference, model and run files) check the images written and the one-line errors
of bad inputs.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from ds_fixtures import make_demo
from matplotlib.collections import PolyCollection
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from run_dir_fakes import make_run_dir, straight_demo

from posedyn_cli.cli import cli
from posedyn_cli.geometry.quaternion import quat_from_rotvec
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.trajectory import pose_frame, write_trajectory
from posedyn_cli.learning.pose_ds import fit_pose_ds
from posedyn_cli.learning.settings import PoseDSSettings
from posedyn_cli.stages.figures import latent_spaces
from posedyn_cli.viz import figures_3d as v3
from posedyn_cli.viz import figures_bands as vb
from posedyn_cli.viz import figures_demo as vd

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"


def run(args: list[object]):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _axes(drawing) -> dict:
    return {ax.get_label(): ax for ax in drawing.figure.axes if ax.get_label() in drawing.panels}


def _frames(ax) -> int:
    """Number of tool axes drawn (each quiver call is one Line3DCollection per axis)."""
    return sum(isinstance(c, Line3DCollection) for c in ax.collections)


# ---------------------------------------------------------------- Fig. 6


def _demo_series(with_force: bool = True, with_reference: bool = True) -> vd.DemoSeries:
    t, p, q, f = make_demo("wave", n=200, seed=1)
    pose = vd.PoseSeries("demo", t, p, q)
    ref = vd.PoseSeries("reference", t, p + 0.001, q) if with_reference else None
    return vd.DemoSeries(
        pose=pose,
        force=f if with_force else None,
        force_frame="E" if with_force else None,
        smoothed=f * 0.9 if with_force else None,
        smoothing="GCV",
        reference=ref,
    )


def test_fig6_draws_pose_reference_and_both_forces() -> None:
    d = vd.demo_figure(_demo_series())
    axes = _axes(d)
    assert d.panels == ["position", "orientation", "contact force"]
    # three coordinates, three reference lines, the reference's legend entry
    assert len(axes["position"].lines) == 7
    # four quaternion components, four reference lines, the legend entry
    assert len(axes["orientation"].lines) == 9
    assert [ln.get_label() for ln in axes["contact force"].lines] == [
        "measured $f_z$ ({E})",
        "cubic smoothing spline: the desired force (GCV)",
    ]
    assert "N" in axes["contact force"].get_ylabel()
    assert axes["contact force"].get_xlabel() == "t (s)"


def test_fig6_without_force_or_reference() -> None:
    d = vd.demo_figure(_demo_series(with_force=False, with_reference=False))
    axes = _axes(d)
    assert len(axes["position"].lines) == 3
    assert not axes["contact force"].lines
    assert "no wrench" in axes["contact force"].texts[0].get_text()


# ---------------------------------------------------------------- bands


def test_hold_on_grid_takes_the_last_sample_at_or_before() -> None:
    t = np.array([10.0, 11.0, 14.0])  # u = 0, 0.25, 1
    v = np.array([1.0, 2.0, 3.0])
    got = vb.hold_on_grid(t, v, np.array([0.0, 0.2, 0.25, 0.99, 1.0]))
    np.testing.assert_array_equal(got, [1.0, 1.0, 2.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        vb.hold_on_grid(t, v[:2], np.array([0.0]))


def test_band_statistics_over_repeats_leave_nan_out() -> None:
    grid = np.linspace(0.0, 1.0, 3)
    rows = [
        np.array([1.0, 5.0, np.nan]),
        np.array([2.0, np.nan, np.nan]),
        np.array([3.0, 7.0, np.nan]),
    ]
    band = vb.band_of(grid, rows)
    np.testing.assert_array_equal(band.count, [3, 2, 0])
    np.testing.assert_allclose(band.median[:2], [2.0, 6.0])
    np.testing.assert_allclose(band.low[:2], [1.0, 5.0])
    np.testing.assert_allclose(band.high[:2], [3.0, 7.0])
    np.testing.assert_allclose(band.q25[:2], [1.5, 5.5])
    assert np.isnan(band.median[2])


def _repeat(seed: int, n: int = 120, grab: bool = False) -> vb.RepeatSeries:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0 + seed, n)
    sub = np.full(n, int(Subtask.EXECUTE))
    sub[:5] = int(Subtask.REACH)
    fd = np.full(n, 10.0)
    if grab:
        sub[40:60] = int(Subtask.INTERACTION)
        fd[40:60] = 50.0  # the logged fd while the operator holds the arm: not commanded
    return vb.RepeatSeries(
        t=t,
        position_error=np.abs(rng.normal(0.002, 0.001, n)),
        orientation_error=np.abs(rng.normal(0.02, 0.01, n)),
        fn=10.0 + rng.normal(0.0, 1.0, n),
        fd=fd,
        subtask=sub,
    )


def test_bands_figure_has_a_median_and_two_bands_per_quantity() -> None:
    d = vb.bands_figure("ds / interaction", [_repeat(k, grab=k < 2) for k in range(3)])
    axes = _axes(d)
    assert d.panels == list(vb.BAND_PANELS)
    for name, bands in (
        ("position error", 1),
        ("orientation error", 1),
        ("normal force", 2),  # measured and desired
        ("force error", 1),
    ):
        polys = [c for c in axes[name].collections if isinstance(c, PolyCollection)]
        assert len(polys) == 2 * bands, name  # min-max and 25-75 % per quantity
        assert len(axes[name].lines) == bands + (name == "force error"), name  # + the zero line
    share = axes["subtask share"]
    assert [h.get_label() for h in share.collections] == ["reach", "execute", "interact"]
    assert "normalised time" in share.get_xlabel()
    # the desired force is not commanded while the operator holds the arm: two of the three
    # repeats log 50 N there, which must stay out, so the median is the third's 10 N
    fd_median = axes["normal force"].lines[1].get_ydata()
    assert np.nanmax(np.abs(fd_median - 10.0)) == 0.0
    with pytest.raises(ValueError):
        vb.bands_figure("none", [])


# ---------------------------------------------------------------- 3-D views


def test_frame_indices_at_equal_arc_length() -> None:
    # a path that goes 1 m slowly (90 samples) then 1 m fast (10 samples)
    p = np.zeros((100, 3))
    p[:90, 0] = np.linspace(0.0, 1.0, 90)
    p[90:, 0] = 1.0 + np.linspace(0.1, 1.0, 10)
    idx = v3.frame_indices(p, 3)
    np.testing.assert_allclose(p[idx, 0], [0.0, 1.0, 2.0], atol=0.02)
    still = v3.frame_indices(np.zeros((10, 3)), 4)
    assert still[0] == 0 and still[-1] == 9 and len(still) == 4


def _path(label: str, shift: float, frames: bool, n: int = 80) -> v3.PosePath:
    s = np.linspace(0.0, 1.0, n)
    pos = np.stack([0.4 + 0.1 * s, 0.2 * s - 0.1, 0.1 + 0.01 * s + shift], axis=1)
    quat = quat_from_rotvec(np.outer(s, [0.0, 0.0, 0.5]))
    return v3.PosePath(label, pos, quat, frames=frames)


def test_paths_3d_figure_draws_every_path_and_frames_where_asked() -> None:
    demo = _path("demo", 0.0, frames=True)
    marks = [("grab", "o", np.array([[0.45, 0.0, 0.11]]))]
    first = dataclasses.replace(_path("seed 0", 0.002, True), marks=marks)
    paths = [first, _path("seed 1", 0.004, False), _path("seed 2", 0.006, False)]
    d = v3.paths_3d_figure(demo, paths, title="ds / nominal")
    (ax,) = d.figure.axes
    assert d.panels == ["3-D path with tool frames"]
    assert ax.name == "3d"
    assert len(ax.lines) == 4  # the demo and the three paths
    assert _frames(ax) == 6  # x, y, z along the demo and along the first path
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:4] == ["demo", "seed 0", "seed 1", "seed 2"]
    assert {"grab", "tool x", "tool y", "tool z"} <= set(labels)
    assert ax.get_zlabel() == "z (m, {B})"
    # one scale on every axis: the box's proportions are the limits' spans
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect.max(), spans / spans.max(), rtol=1e-6)
    assert spans.min() >= v3.MIN_SIDE_SHARE * spans.max() - 1e-12


def test_latent_spaces_of_a_fitted_ds() -> None:
    t, p, q, f = make_demo("arc", n=200, seed=2)
    model = fit_pose_ds(t, p, q, f, PoseDSSettings())
    sp = latent_spaces(model)
    np.testing.assert_allclose(sp.b.positions, p - p[-1], atol=1e-12)
    # A is a straight line from x_B,1 to the origin, orientation q_B,1 to the identity
    u = model.x_a1 / np.linalg.norm(model.x_a1)
    off_line = sp.a.positions - np.outer(sp.a.positions @ u, u)
    assert np.abs(off_line).max() < 1e-12
    np.testing.assert_allclose(sp.a.positions[0], model.x_a1, atol=2e-4)
    np.testing.assert_allclose(np.abs(sp.a.quaternions[-1, 0]), 1.0, atol=1e-3)
    np.testing.assert_allclose(np.abs(sp.a.quaternions[0]), np.abs(sp.b.quaternions[0]), atol=2e-3)
    # C: the same line, identity orientation
    np.testing.assert_array_equal(sp.c.positions, sp.a.positions)
    np.testing.assert_array_equal(sp.c.quaternions, np.tile([1.0, 0, 0, 0], (len(t), 1)))
    # h1 maps the line onto the demo (a 0.3 m arc) to within a millimetre: the line
    # parameters come from h1's inverse, so the matching residual enters twice
    assert sp.mapped is not None
    gap = np.linalg.norm(sp.mapped - sp.b.positions, axis=1).max()
    assert gap < 1e-3
    d = v3.spaces_figure(sp)
    assert len(d.panels) == 3 and [a.name for a in d.figure.axes] == ["3d"] * 3
    for ax in d.figure.axes:
        assert _frames(ax) == 3
    assert len(d.figure.axes[2].lines) == 2  # the demo in B and h1 of the line


# ---------------------------------------------------------------- the command on files


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("paper-figures")
    t, p, q, f = make_demo("arc", n=300, seed=4)
    z = np.zeros(len(t))
    n = np.tile([0.0, 0.0, 1.0], (len(t), 1))
    reference = write_trajectory(
        d / "reference.parquet",
        pose_frame(t, p, q, nx=n[:, 0], ny=n[:, 1], nz=n[:, 2], surface_distance=z),
        kind="reference",
    )
    demo = write_trajectory(
        d / "demo.parquet",
        pose_frame(t, p, q, fx=z, fy=z, fz=f, tx=z, ty=z, tz=z),
        kind="demo",
        wrench_frame="E",
        meta={"reference_file": str(reference)},
    )
    lost = write_trajectory(
        d / "lost.parquet",
        pose_frame(t, p, q),
        kind="demo",
        meta={"reference_file": str(d / "gone.parquet")},
    )
    model = d / "ds.npz"
    assert run(["fit", demo, "-o", model, "--maps", "30"]).exit_code == 0
    dmp = d / "dmp.npz"
    assert run(["fit", demo, "--method", "dmp", "-o", dmp]).exit_code == 0
    runs = d / "runs" / "ds-interaction"
    for seed in (0, 1, 2):
        make_run_dir(runs / f"rep-0{seed}", planner="ds", scenario="interaction", seed=seed)
    make_run_dir(
        runs / "rep-03",
        planner="ds",
        scenario="interaction",
        seed=3,
        aborted=True,
        abort_reason="x",
    )
    run_demo = write_trajectory(d / "run-demo.parquet", straight_demo().data, kind="demo")
    return {
        "dir": d,
        "demo": demo,
        "reference": reference,
        "lost": lost,
        "model": model,
        "dmp": dmp,
        "runs": runs,
        "run_demo": run_demo,
    }


def _sidecar(path: Path) -> dict:
    return json.loads(path.with_suffix(".json").read_text())


def test_figures_of_a_demo_a_model_and_repeats(files, tmp_path) -> None:
    out = tmp_path / "figs"
    res = run(
        [
            "figures",
            files["model"],
            files["demo"],
            files["runs"],
            "--demo",
            files["run_demo"],
            "--pipeline",
            PIPELINE,
            "-o",
            out,
            "--dpi",
            "50",
        ]
    )
    assert res.exit_code == 0, res.output
    made = sorted(p.name for p in out.glob("*.png"))
    assert made == [
        "3d-ds-interaction.png",
        "bands-ds-interaction.png",
        "compare.png",
        "fig3-ds.png",
        "fig6-demo.png",
        "run-ds-interaction.png",
    ]
    # the demo's recorded reference is drawn beside it
    assert _sidecar(out / "fig6-demo.png")["sources"] == [
        str(files["demo"]),
        str(files["reference"]),
    ]
    assert len(_sidecar(out / "fig3-ds.png")["panels"]) == 3
    # the bands leave the aborted repeat out; the 3-D view draws all four
    bands = [Path(s).name for s in _sidecar(out / "bands-ds-interaction.png")["sources"]]
    assert bands[:3] == ["rep-00", "rep-01", "rep-02"] and "rep-03" not in bands
    view = [Path(s).name for s in _sidecar(out / "3d-ds-interaction.png")["sources"]]
    assert view[:4] == ["rep-00", "rep-01", "rep-02", "rep-03"]


def test_a_reference_given_replaces_the_recorded_one(files, tmp_path) -> None:
    res = run(["figures", files["lost"], files["reference"], "-o", tmp_path / "o", "--dpi", "40"])
    assert res.exit_code == 0, res.output
    side = _sidecar(tmp_path / "o" / "fig6-lost.png")
    assert side["sources"] == [str(files["lost"]), str(files["reference"])]


def _one_line_error(res, code: int, *words: str) -> None:
    assert res.exit_code == code, res.output
    assert len(res.output.strip().splitlines()) == 1, res.output
    for w in words:
        assert w in res.output, res.output


def test_bad_inputs_are_one_line_errors_and_write_nothing(files, tmp_path) -> None:
    out = tmp_path / "o"
    common = ["--demo", files["run_demo"], "--pipeline", PIPELINE, "-o", out]
    # a run directory without its run.parquet
    broken = tmp_path / "broken"
    make_run_dir(broken, seed=0)
    (broken / "run.parquet").unlink()
    _one_line_error(run(["figures", broken, *common]), 1, "run.parquet", str(broken))
    # a run.parquet without its fn column
    cut = tmp_path / "cut"
    make_run_dir(cut, seed=0)
    table = pq.read_table(cut / "run.parquet")
    pq.write_table(table.drop_columns(["fn"]), cut / "run.parquet")
    _one_line_error(run(["figures", cut, *common]), 1, "fn", "run.parquet")
    # Fig. 3 of a DMP model
    _one_line_error(run(["figures", files["dmp"], *common]), 1, "model-dmp", "pose DS")
    # a demo whose recorded reference is gone
    _one_line_error(run(["figures", files["lost"], *common]), 1, "gone.parquet", "reference")
    # two references, a reference alone: usage errors
    two = ["figures", files["demo"], files["reference"], files["reference"], *common]
    _one_line_error(run(two), 2, "at most one normals reference")
    _one_line_error(run(["figures", files["reference"], *common]), 2, "give the demo file")
    assert not out.exists()


def test_the_3d_view_marks_where_a_free_start_first_reaches_contact(tmp_path) -> None:
    from posedyn_cli.io.run_dir import read_run_dir
    from posedyn_cli.metrics import DemoPath
    from posedyn_cli.stages import figures as sf

    path = make_run_dir(tmp_path / "free", scenario="free-start", seed=0)
    table = pq.read_table(path / "run.parquet")
    sub = table.column("subtask").to_numpy().copy()
    sub[:7] = int(Subtask.REACH)  # the first 7 samples in free space
    i = table.schema.get_field_index("subtask")
    table = table.set_column(i, table.schema.field(i), [sub])
    pq.write_table(table, path / "run.parquet")
    run_dir = read_run_dir(path)
    demo = straight_demo()
    series = [sf._run_series(run_dir, DemoPath.from_trajectory(demo))]
    d = sf._view_3d([run_dir], series, demo, None)
    (ax,) = d.figure.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "first contact" in labels
    assert run_dir.run is not None
    mark = [c for c in ax.collections if c.get_label() == "first contact"][0]
    np.testing.assert_allclose(mark._offsets3d[0], [run_dir.run.positions[7, 0]])
