"""Demos of many strokes: the detector, the split, the stroke model, its planner and file.

The synthetic demos (tests/stroke_demos.py) are built with known reversal times; the
figures the stroke model reaches (RMS distance of its rollout to the demo path, path length
against the demo's) are measured here and printed with ``-s``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.spatial import cKDTree

import posedyn_cli as posedyn
from posedyn_cli.cli import cli as main
from posedyn_cli.errors import DataError
from posedyn_cli.io.model_codecs import write_model_file
from posedyn_cli.io.model_file import ModelFile
from posedyn_cli.learning.models import load_model, load_model_file, load_planner
from posedyn_cli.learning.stroke_ds import strokes_to_file
from posedyn_cli.learning.strokes import MAX_STROKES, strokes_at_times
from tests import stroke_demos as sd

REPO = Path(__file__).resolve().parents[1]
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
DEMOS = {f.__name__: f for f in sd.ALL}


@pytest.fixture(scope="module")
def demos() -> dict[str, sd.SyntheticDemo]:
    return {name: f() for name, f in DEMOS.items()}


@pytest.fixture(scope="module")
def fits(demos):
    return {name: posedyn.fit_strokes(d.t, d.positions, d.quaternions) for name, d in demos.items()}


def _dense(p: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """The polyline through ``p`` sampled every ``h`` m (for distances to the path)."""
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(int(np.linalg.norm(b - a) / h), 1)
        out.append(a + (np.arange(1, n + 1) / n)[:, None] * (b - a))
    return np.concatenate(out)


def _follow(planner, demo: sd.SyntheticDemo) -> tuple[float, float, bool]:
    """RMS distance (m) of a nominal rollout to the demo path, its length / the demo's, done."""
    dt = float(demo.t[1] - demo.t[0])
    ro = posedyn.rollout(planner, demo.positions[0], demo.quaternions[0], dt, max_time=80.0)
    dist, _ = cKDTree(_dense(demo.positions)).query(ro.positions)
    length = float(np.linalg.norm(np.diff(ro.positions, axis=0), axis=1).sum())
    return float(np.sqrt(np.mean(dist**2))), length / demo.length, ro.done


# ------------------------------------------------------------------ detector


@pytest.mark.parametrize("name", list(DEMOS))
def test_detector_flags_every_synthetic_demo(demos, name):
    d = demos[name]
    report = posedyn.assess_demo(d.t, d.positions, d.quaternions)
    assert not report.single_stroke
    line = report.line()
    assert line is not None and "\n" not in line and "use --strokes auto" in line
    if d.reversals:
        assert len(report.reversals) == len(d.reversals)
        assert f"reverses {len(d.reversals)} times" in line
        assert report.reversals[0] == pytest.approx(d.reversals[0], abs=0.1)
    else:
        assert report.crossings == 1 and "crosses itself 1 time" in line


def test_detector_leaves_the_shipped_single_stroke():
    demo = posedyn.read_trajectory(DEMO2)
    report = posedyn.assess_demo(demo.t, demo.positions, demo.quaternions)
    assert report.single_stroke and report.line() is None
    assert len(posedyn.split_strokes(demo.t, demo.positions, demo.quaternions)) == 2


# ------------------------------------------------------------------ split


@pytest.mark.parametrize("name", ["back_and_forth", "raster"])
def test_split_at_the_reversals(demos, name):
    d = demos[name]
    b = posedyn.split_strokes(d.t, d.positions, d.quaternions)
    assert len(b) - 1 == len(d.reversals) + 1
    assert b[0] == 0 and b[-1] == len(d.t) - 1
    # within 50 ms of the constructed apex (the middle of a raster's lane change)
    np.testing.assert_allclose(d.t[b[1:-1]], d.reversals, atol=0.05)


@pytest.mark.parametrize("name", ["loop", "figure_eight"])
def test_split_leaves_no_stroke_that_comes_back_over_itself(demos, name):
    d = demos[name]
    b = posedyn.split_strokes(d.t, d.positions, d.quaternions)
    assert len(b) >= 3
    for lo, hi in zip(b[:-1], b[1:], strict=True):
        sl = slice(lo, hi + 1)
        part = posedyn.assess_demo(d.t[sl], d.positions[sl], d.quaternions[sl])
        assert part.single_stroke, (lo, hi, part)


def test_split_by_hand_and_its_refusals(demos):
    d = demos["back_and_forth"]
    got = strokes_at_times(d.t, [4.5, 9.0])
    np.testing.assert_array_equal(d.t[got], [0.0, 4.5, 9.0, d.t[-1]])
    for bad in ([0.0], [30.0], [9.0, 4.5], [float("nan")]):
        with pytest.raises(ValueError, match="stroke time"):
            strokes_at_times(d.t, bad)


# ------------------------------------------------------------------ follow the path


@pytest.mark.parametrize("name", list(DEMOS))
def test_stroke_model_follows_the_demo_path(demos, fits, name):
    d, model = demos[name], fits[name]
    planner = model.planner()
    rms, ratio, done = _follow(planner, d)
    print(f"\n{name}: {model.n_strokes} strokes, RMS {rms * 1e3:.3f} mm, length {ratio:.4f}")
    assert done and planner.stroke == model.n_strokes - 1
    assert rms <= 2e-3
    assert ratio >= 0.95


@pytest.mark.parametrize("name", ["back_and_forth", "loop", "figure_eight"])
def test_single_ds_does_worse(demos, fits, name):
    d = demos[name]
    rms_s, ratio_s, _ = _follow(fits[name].planner(), d)
    single = posedyn.fit_pose_ds(d.t, d.positions, d.quaternions)
    rms_1, ratio_1, _ = _follow(single.planner(), d)
    print(
        f"\n{name}: single DS RMS {rms_1 * 1e3:.2f} mm, length {ratio_1:.3f}; "
        f"strokes RMS {rms_s * 1e3:.3f} mm, length {ratio_s:.4f}"
    )
    assert ratio_1 < 0.95 and ratio_1 < ratio_s
    assert rms_1 > rms_s


def test_a_push_resumes_the_stroke_it_interrupted(demos, fits):
    d, model = demos["back_and_forth"], fits["back_and_forth"]
    dt = float(d.t[1] - d.t[0])
    nominal = posedyn.rollout(model.planner(), d.positions[0], d.quaternions[0], dt)
    # 15 mm across the line of the strokes, in the middle of stroke 1
    t_push = float(np.median(nominal.t[nominal.latent["stroke"] == 1]))
    push = posedyn.Perturbation("push", t_push, t_push + 0.3, np.array([0.015, 0, 0, 0, 0, 0]))
    planner = model.planner()
    ro = posedyn.rollout(planner, d.positions[0], d.quaternions[0], dt, (push,), max_time=80.0)
    stroke = ro.latent["stroke"]
    during = stroke[ro.perturbation == 2]
    assert ro.done and during.size > 0
    # the stroke index never goes back and covers every stroke once, in order
    assert np.all(np.diff(stroke) >= 0) and set(stroke) == set(range(model.n_strokes))
    after = stroke[np.flatnonzero(ro.perturbation == 2)[-1] + 1]
    assert after == during[0]


# ------------------------------------------------------------------ model file


def test_model_file_round_trips(tmp_path, demos, fits):
    d, model = demos["raster"], fits["raster"]
    force = 10.0 + np.sin(d.t)
    model = posedyn.fit_strokes(d.t, d.positions, d.quaternions, force)
    path = model.save(tmp_path / "m.npz", {"command": "test"})
    back = load_model(path)
    assert isinstance(back, posedyn.StrokeModel)
    np.testing.assert_array_equal(back.bounds, model.bounds)
    np.testing.assert_array_equal(back.force.values, model.force.values)
    a, b = model.planner(), load_planner(path)
    p, q = d.positions[0], d.quaternions[0]
    for _ in range(50):
        sa, sb = a.step(p, q, 0.01), b.step(p, q, 0.01)
        np.testing.assert_array_equal(sa.position, sb.position)
        np.testing.assert_array_equal(sa.quaternion, sb.quaternion)
        assert sa.demo_index == sb.demo_index and sa.stroke == sb.stroke
        p, q = sa.position, sa.quaternion
    assert b.desired_force(sb.demo_index) == model.force.at_index(sb.demo_index)


def _corrupt(tmp_path: Path, fits, edit) -> Path:
    content = strokes_to_file(fits["back_and_forth"], {})
    edit(content)
    return write_model_file(tmp_path / "bad.npz", content)


def _too_many(m: ModelFile) -> None:
    m.meta["n_strokes"] = MAX_STROKES + 1


def _short_list(m: ModelFile) -> None:
    m.meta["strokes"] = m.meta["strokes"][:-1]


def _pieces(m: ModelFile) -> None:
    m.arrays["s1_g1_coef"] = m.arrays["s1_g1_coef"][:, :-5]


def _gap(m: ModelFile) -> None:
    m.meta["strokes"][2]["start"] += 3


def _extra(m: ModelFile) -> None:
    m.meta["n_strokes"] = 4
    m.meta["strokes"] = m.meta["strokes"][:4]


def _missing(m: ModelFile) -> None:
    del m.arrays["s3_frame"]


def _maps(m: ModelFile) -> None:
    m.arrays["s0_h1"] = m.arrays["s0_h1"][:, :6]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_too_many, "n_strokes"),
        (_short_list, "does not list"),
        (_pieces, "s1_g1_coef"),
        (_gap, r"strokes\[2\]"),
        (_extra, "s4_"),
        (_missing, "s3_frame"),
        (_maps, "s0_h1"),
    ],
)
def test_corrupted_stroke_model_is_a_one_line_data_error(tmp_path, fits, edit, message):
    path = _corrupt(tmp_path, fits, edit)
    with pytest.raises(DataError, match=message) as info:
        load_planner(path)
    assert "\n" not in str(info.value)
    res = CliRunner().invoke(main, ["plan", str(path), "-o", str(tmp_path / "p.parquet")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert not (tmp_path / "p.parquet").exists()


def test_layout_fits_in_a_model_archive():
    from posedyn_cli.io.model_codecs import MODEL_STROKES_ARRAYS
    from posedyn_cli.io.model_file import MAX_MEMBERS

    # every array of the largest stroke model, and the header, within the archive's cap
    assert len(MODEL_STROKES_ARRAYS) + 1 <= MAX_MEMBERS
    assert f"s{MAX_STROKES - 1}_h1" in MODEL_STROKES_ARRAYS
    assert f"s{MAX_STROKES}_h1" not in MODEL_STROKES_ARRAYS


# ------------------------------------------------------------------ the command line


def _write_demo(path: Path, d: sd.SyntheticDemo) -> Path:
    zero = 0.0 * d.t
    df = posedyn.pose_frame(
        d.t,
        d.positions,
        d.quaternions,
        fx=zero,
        fy=zero,
        fz=zero + 10.0,
        tx=zero,
        ty=zero,
        tz=zero,
    )
    fields = {c: {"unit": "N", "frame": "E"} for c in ("fx", "fy", "fz")}
    fields.update({c: {"unit": "N*m", "frame": "E"} for c in ("tx", "ty", "tz")})
    return posedyn.write_trajectory(path, df, kind="demo", meta={}, fields=fields)


def test_fit_warns_then_fits_strokes_and_plan_runs_them(tmp_path, demos):
    demo = _write_demo(tmp_path / "bf.parquet", demos["back_and_forth"])
    runner = CliRunner()
    res = runner.invoke(main, ["fit", str(demo), "-o", str(tmp_path / "one.npz")])
    assert res.exit_code == 0, res.output
    warn = [ln for ln in res.stderr.splitlines() if "warning" in ln]
    assert warn == [
        "posedyn: warning: the demo reverses 4 times along the surface (first at 4.5 s): "
        "one DS follows one stroke; use --strokes auto"
    ]
    res = runner.invoke(
        main, ["fit", str(demo), "-o", str(tmp_path / "s.npz"), "--strokes", "auto"]
    )
    assert res.exit_code == 0, res.output
    assert "strokes: 5" in res.stdout and "warning" not in res.stderr
    assert load_model_file(tmp_path / "s.npz").kind == "model-strokes"
    res = runner.invoke(main, ["plan", str(tmp_path / "s.npz"), "-o", str(tmp_path / "p.parquet")])
    assert res.exit_code == 0, res.output
    plan = posedyn.read_trajectory(tmp_path / "p.parquet")
    assert plan.meta["outcome"] == "completed"
    assert list(np.unique(plan.data["stroke"])) == [0, 1, 2, 3, 4]


def test_fit_strokes_by_hand_and_bad_option(tmp_path, demos):
    demo = _write_demo(tmp_path / "bf.parquet", demos["back_and_forth"])
    runner = CliRunner()
    out = tmp_path / "s.npz"
    res = runner.invoke(main, ["fit", str(demo), "-o", str(out), "--strokes", "4.5,9,13.5,18"])
    assert res.exit_code == 0 and "strokes: 5" in res.stdout
    for bad in ("4.5,x", "40"):
        res = runner.invoke(
            main, ["fit", str(demo), "-o", str(tmp_path / "b.npz"), "--strokes", bad]
        )
        assert res.exit_code == 2 and "--strokes" in res.stderr and "Traceback" not in res.stderr
        assert not (tmp_path / "b.npz").exists()
    res = runner.invoke(
        main,
        ["fit", str(demo), "-o", str(tmp_path / "b.npz"), "--method", "dmp", "--strokes", "auto"],
    )
    assert res.exit_code == 2
