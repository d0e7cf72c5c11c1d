"""Real UR recordings end to end: both layouts, cropping, bad recordings, registration,
init-pipeline and a reproduction in the cell (fixtures written by ur_recordings.py)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.spatial.transform import Rotation
from ur_recordings import (
    flat_table_stl,
    recording_from_path,
    table_recording,
    tool_down_quats,
    write_record_py,
    write_ur_rtde,
)

from posedyn_cli.cli import cli
from posedyn_cli.geometry.mold import MoldSurface
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.metrics import DemoPath, covered_length

ROOT = Path(__file__).resolve().parents[1]
MOLD = ROOT / "datasets" / "mold.stl"


def run(args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def table_rec():
    return table_recording(seed=1)


def test_both_layouts_import_to_the_same_trajectory(tmp_path, table_rec):
    a = write_record_py(tmp_path / "rec.txt", table_rec)
    b = write_ur_rtde(tmp_path / "rec.csv", table_rec)
    assert len(a.read_text().splitlines()[0].split(" ")) >= 100
    assert a.read_text().splitlines()[0].split(" ") != b.read_text().splitlines()[0].split(",")
    for src in (a, b):
        res = run(["import-rtde", src, "-o", tmp_path / f"{src.suffix[1:]}.parquet"])
        assert res.exit_code == 0, res.output
    assert (
        "record.py (space-separated), 118 columns"
        in run(["import-rtde", a, "-o", tmp_path / "again.parquet"]).output
    )
    ta = read_trajectory(tmp_path / "txt.parquet")
    tb = read_trajectory(tmp_path / "csv.parquet")
    assert list(ta.data.columns) == list(tb.data.columns) and len(ta) == len(tb)
    np.testing.assert_allclose(ta.data.to_numpy(), tb.data.to_numpy(), rtol=0, atol=1e-9)


def test_summary_and_warnings_of_a_realistic_recording(tmp_path, table_rec):
    src = write_record_py(tmp_path / "rec.txt", table_rec)
    res = run(["import-rtde", src, "-o", tmp_path / "d.parquet"])
    assert res.exit_code == 0, res.output
    out, err = res.stdout, res.stderr
    assert "dt 3.4 to 22.0 ms" in out
    c0, c1 = table_rec.contact
    span = re.search(r"contact span ([0-9.]+) to ([0-9.]+) s", out)
    assert span and abs(float(span[1]) - c0) < 0.03 and abs(float(span[2]) - c1) < 0.03
    assert "built-in flange sensor" in out
    assert "irregular sampling" in err
    assert "still for the last" in err
    assert "beyond the pipeline's 50 N limit" in err
    tr = read_trajectory(tmp_path / "d.parquet")
    dt = np.diff(tr.t)
    np.testing.assert_allclose(dt, dt[0], rtol=1e-9)  # resampled to a uniform period
    np.testing.assert_allclose(np.linalg.norm(tr.quaternions, axis=1), 1.0, atol=1e-12)
    # resampled samples against the recorded pose: interpolation error well below 0.1 mm
    t_rec = table_rec.t - table_rec.t[0]
    k = np.searchsorted(tr.t, t_rec[200])
    assert abs(tr.t[k] - t_rec[200]) < dt[0]
    assert np.linalg.norm(tr.positions[k] - table_rec.tcp_pose[200, :3]) < 1e-3


def test_contact_only_trims_approach_impact_and_tail(tmp_path, table_rec):
    src = write_ur_rtde(tmp_path / "rec.csv", table_rec)
    res = run(["import-rtde", src, "-o", tmp_path / "c.parquet", "--contact-only"])
    assert res.exit_code == 0, res.output
    tr = read_trajectory(tmp_path / "c.parquet")
    c0, c1 = table_rec.contact
    assert tr.t[-1] == pytest.approx(c1 - c0 - 0.25, abs=0.05)
    # no approach (22 cm) or retreat left, and the 135-260 N impact is gone
    assert np.ptp(tr.positions[:, 2]) < 0.003
    assert tr.wrench[:, 2].max() < 70.0
    assert tr.meta["contact_only"] is True


def _edit(rec, **changes):
    cols = {k: v.copy() for k, v in rec.columns.items()}
    for k, v in changes.items():
        if v is None:
            del cols[k]
        else:
            cols[k] = v
    rec2 = type(rec)(cols, rec.contact, rec.tcp_pose, rec.tcp_force)
    return rec2


@pytest.mark.parametrize(
    "case, words",
    [
        ("motionless", "motionless"),
        ("no_force", "no force columns"),
        ("one_row", "1 sample rows"),
        ("nan", "'actual_TCP_pose_1' has a non-numeric"),
        ("duplicate", "repeats the previous one"),
        ("backwards", "goes backwards"),
        ("no_pose", "missing column(s) actual_TCP_pose_0"),
    ],
)
def test_bad_recordings_are_one_line_errors(tmp_path, table_rec, case, words):
    rec = table_rec
    n = len(rec.t)
    if case == "motionless":
        still = rec.columns["actual_TCP_pose_0"][:1]
        rec = _edit(
            rec,
            **{
                f"actual_TCP_pose_{i}": np.full(n, rec.columns[f"actual_TCP_pose_{i}"][0])
                for i in range(6)
            },
        )
        assert still.size
    elif case == "no_force":
        rec = table_recording(seed=1, with_force=False)
    elif case == "nan":
        v = rec.columns["actual_TCP_pose_1"].copy()
        v[7] = np.nan
        rec = _edit(rec, actual_TCP_pose_1=v)
    elif case in ("duplicate", "backwards"):
        t = rec.t.copy()
        t[9] = t[8] if case == "duplicate" else t[8] - 0.001
        rec = _edit(rec, timestamp=t)
    elif case == "no_pose":
        rec = _edit(rec, **{f"actual_TCP_pose_{i}": None for i in range(6)})
    for writer in (write_record_py, write_ur_rtde):
        src = writer(tmp_path / f"rec.{writer.__name__}", rec)
        if case == "one_row":
            lines = src.read_text().splitlines()
            src.write_text("\n".join(lines[:2]) + "\n")
        out = tmp_path / "out" / "d.parquet"
        out.parent.mkdir(exist_ok=True)
        res = run(["import-rtde", src, "-o", out])
        assert res.exit_code == 1, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], res.stderr
        assert not any(out.parent.iterdir())


def test_a_recording_without_force_imports_with_no_force(tmp_path):
    rec = table_recording(seed=2, with_force=False)
    src = write_record_py(tmp_path / "rec.txt", rec)
    res = run(["import-rtde", src, "-o", tmp_path / "d.parquet", "--no-force"])
    assert res.exit_code == 0, res.output
    assert "no force columns" in res.stderr
    assert not read_trajectory(tmp_path / "d.parquet").has_wrench
    # fit refuses it for the contact task, in one line, and writes nothing
    res = run(["fit", tmp_path / "d.parquet", "-o", tmp_path / "m.npz"])
    assert res.exit_code == 1 and "no wrench columns" in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "m.npz").exists()


def _sweep_on_mold(mold: MoldSurface, n: int = 700):
    """A zig-zag contact sweep over the default mold, in {M}: positions, quats, normals."""
    s = np.linspace(0.0, 1.0, n)
    xy = np.column_stack([0.15 * np.sin(2 * np.pi * 3 * s), -0.25 + 0.5 * s])
    q = mold.nearest(np.column_stack([xy, np.full(n, 0.3)]))
    p = np.column_stack([xy, mold.height_at(xy)])
    tan = np.gradient(p, axis=0)
    return p, tool_down_quats(tan / np.linalg.norm(tan, axis=1, keepdims=True)), q.normal


@pytest.mark.parametrize(
    "offset", [((0.53, -0.04, 0.012), (6.0, 1.0, -1.5)), ((0.47, 0.03, -0.01), (-4.0, 0.5, 1.0))]
)
def test_registration_recovers_the_mold_pose(tmp_path, offset):
    mold = MoldSurface.from_stl(MOLD)
    p_m, q_m, n_m = _sweep_on_mold(mold)
    pos, eul = np.asarray(offset[0]), offset[1]
    r = Rotation.from_euler("zyx", eul, degrees=True)
    qb = (r * Rotation.from_quat(q_m, scalar_first=True)).as_quat(scalar_first=True)
    rec = recording_from_path(
        np.linspace(0, 12, len(p_m)), r.apply(p_m) + pos, qb, r.apply(n_m), seed=3, force=(15, 40)
    )
    src = write_record_py(tmp_path / "sweep.txt", rec)
    demo = tmp_path / "sweep.parquet"
    assert run(["import-rtde", src, "-o", demo, "--contact-only"]).exit_code == 0
    res = run(["register", demo, "--mold", MOLD, "-o", tmp_path / "pose.json"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "pose.json").read_text())
    err_p = np.linalg.norm(np.asarray(doc["position"]) - pos)
    err_r = (Rotation.from_rotvec(doc["rotation"]) * r.inv()).magnitude()
    assert err_p <= 1e-3, err_p
    assert np.rad2deg(err_r) <= 0.5, np.rad2deg(err_r)
    # the same points against another mold: refused, nothing written
    table = flat_table_stl(tmp_path / "table.stl")
    res = run(["register", demo, "--mold", table, "-o", tmp_path / "bad.json"])
    assert res.exit_code == 1 and "do not fit the mold table.stl" in res.stderr, res.output
    assert not (tmp_path / "bad.json").exists()


def demo_coverage_bound(demo, done_distance: float, lag: float = 0.0015) -> float:
    """The coverage a faithful reproduction of ``demo`` reaches at least (share of its path).

    What the demonstration itself covers in contact (its own force >= 3 N: a recording that
    lifts off mid-stroke cannot be covered there), less the last ``done_distance`` (the run
    ends there) and ``lag`` m of path for each of the demo's own lift-offs and touch-downs
    (the force loop follows a change of the desired force within a few periods: 1.5 mm is
    ~40 ms at the stroke's 4 cm/s).
    """
    path = DemoPath.from_trajectory(demo)
    d = demo.data
    _, _, arc = path.errors(d[["x", "y", "z"]].to_numpy(), d[["qw", "qx", "qy", "qz"]].to_numpy())
    pressing = d["fz"].to_numpy() >= 3.0
    own = covered_length(arc, pressing, 0.01) / path.length
    changes = int(np.count_nonzero(pressing[1:] != pressing[:-1]))
    return own - (done_distance + lag * changes) / path.length


def test_import_register_fit_reproduce_on_a_real_style_recording(tmp_path, table_rec):
    """The whole chain on a record.py recording over a flat table, with init-pipeline."""
    table = flat_table_stl(tmp_path / "table.stl")
    src = write_record_py(tmp_path / "rec.txt", table_rec)
    demo, model = tmp_path / "demo.parquet", tmp_path / "model.npz"
    pipe = tmp_path / "mine.toml"
    assert run(["import-rtde", src, "-o", demo, "--contact-only"]).exit_code == 0
    res = run(["init-pipeline", demo, "--mold", table, "-o", pipe])
    assert res.exit_code == 0, res.output
    assert "position = [0.50" in res.output or "position = [0.4" in res.output
    text = pipe.read_text()
    assert 'planner_input = "force-compensated"' in text and "max_desired_force = 40" in text
    assert run(["fit", demo, "-o", model]).exit_code == 0
    res = run(
        [
            "reproduce",
            "--pipeline",
            pipe,
            "--model",
            model,
            "--demo",
            demo,
            "--planner",
            "ds",
            "--scenario",
            "nominal",
            "-o",
            tmp_path / "run",
        ]
    )
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["completed"] and not m["aborted"]
    # done in the tangent plane: pressed 40 N onto the table the tip sits 1.4 mm (MuJoCo
    # 4.1.0) to 3.4 mm (4.2.0) below the recorded path, which is not progress
    assert m["final_tangent_distance_m"] <= 0.003 < m["final_distance_m"]
    assert m["coverage"] >= demo_coverage_bound(read_trajectory(demo), done_distance=0.003)
    assert np.rad2deg(m["orientation_rmse_rad"]) <= 1.0
    assert m["position_rmse_m"] <= 2.0e-3
    assert m["force_rmse_n"] <= 3.0
    # the demo presses 60 N, over the UR's 50 N range: clipped, and said so
    assert "desired force clipped to 40 N" in m["extra"]["warnings"][0]
    # in the template's cell (soft 2.5 kN/m pad, 50 Hz) the tip sinks ~16 mm below the
    # rigid tool's demo path: stepped from the measured pose the DS stalls at the start
    # (the cause); stepped from the force-compensated pose it runs to the end of the demo
    assert "pad_stiffness = 50000" in text and "damping = 200\n" in text
    soft = (
        text.replace("pad_stiffness = 50000", "pad_stiffness = 2500.0")
        .replace("control_period = 0.002", "control_period = 0.02")
        .replace("damping = 200\n", "damping = 80.0\n")
    )
    last = len(read_trajectory(demo)) - 1
    for mode in ("measured", "force-compensated"):
        p2 = pipe.with_name(f"soft-{mode}.toml")
        p2.write_text(
            soft.replace('planner_input = "force-compensated"', f'planner_input = "{mode}"')
        )
        out = tmp_path / f"run-{mode}"
        run(
            [
                "reproduce",
                "--pipeline",
                p2,
                "--model",
                model,
                "--demo",
                demo,
                "--planner",
                "ds",
                "--scenario",
                "nominal",
                "-o",
                out,
                "--allow-aborted",
            ]
        )
        m2 = json.loads((out / "metrics.json").read_text())
        reached = read_trajectory(out / "run.parquet").data["demo_index"].max()
        if mode == "measured":
            assert m2["aborted"] and "no progress along the demo" in m2["abort_reason"]
            assert "mm off the demo path; desired force" in m2["abort_reason"]
            assert reached < 0.1 * last
        else:
            assert "no progress" not in (m2["abort_reason"] or "")
            # done at the end point (within 3 mm along the table: the last few samples)
            assert m2["completed"] and reached >= 0.97 * last, m2["outcome_reason"]
