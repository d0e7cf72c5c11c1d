"""run.rrd written from synthetic data and read back with rerun.chunk.RrdReader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader
from run_dir_fakes import run_frame, straight_demo

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.arm import ArmBody, ArmGeom, ArmModel
from posedyn_cli.geometry.quaternion import quat_from_rotvec
from posedyn_cli.io.run_dir import Event, Subtask, events_frame
from posedyn_cli.viz.rerun_log import load_mold_mesh, read_rrd_summary, write_run_rrd

N = 120
#: A base with a housing (cylinder) and one link turning about z: a capsule along the link's
#: x axis from the joint, a sphere at its end.
ARM = ArmModel(
    (
        ArmBody("base", -1, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
        ArmBody("link", 0, (0.0, 0.0, 0.1), (1.0, 0.0, 0.0, 0.0), "hinge", column="q_j"),
    ),
    (
        ArmGeom(0, "cylinder", 0.05, 0.05, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
        ArmGeom(
            1, "capsule", 0.03, 0.1, (0.1, 0.0, 0.0), tuple(quat_from_rotvec([0.0, np.pi / 2, 0.0]))
        ),
        ArmGeom(1, "sphere", 0.01, 0.0, (0.2, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
    ),
)


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory, repo_root: Path) -> tuple[Path, np.ndarray]:
    demo = straight_demo()
    t = np.arange(N) * 0.02
    pos = np.stack([np.linspace(0.4, 0.5, N), np.zeros(N), np.full(N, 0.15)], axis=1)
    quat = quat_from_rotvec(np.stack([np.zeros(N), np.zeros(N), np.linspace(0, 0.5, N)], 1))
    sub = np.where(t < 0.5, int(Subtask.REACH), int(Subtask.EXECUTE))
    sub[(t >= 1.0) & (t < 1.4)] = int(Subtask.INTERACTION)
    df = run_frame(pos, quat, t, sub, fn=np.full(N, 9.0), fd=np.full(N, 10.0))
    df["fz"] = 9.0
    held = sub == int(Subtask.INTERACTION)
    for c, v in (("hand_fx", 0.0), ("hand_fy", -8.0), ("hand_fz", 0.0)):
        df[c] = np.where(held, v, 0.0)
    df["q_j"] = np.linspace(0.0, np.pi / 2, N)
    for i, a in enumerate("xyz"):
        df[f"grip_{a}"] = pos[:, i] + (0.1 if a == "z" else 0.0)
        df[f"hand_{a}"] = df[f"grip_{a}"] + np.where(held, 0.02, 0.0)
    df["hand_holds"] = held.astype(np.int64)
    events = events_frame(
        [
            Event(
                0.5, "transition", int(Subtask.REACH), int(Subtask.EXECUTE), "|f_z| = 3.2 N >= 3 N"
            ),
            Event(2.0, "abort", int(Subtask.EXECUTE), reason="contact force 51 N over the range"),
            Event(2.1, "info", reason="saved"),
        ]
    )
    mold = load_mold_mesh(repo_root / "datasets" / "mold.stl", [0.5, 0.0, 0.0])
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    write_run_rrd(
        path,
        df,
        events,
        demo=demo,
        mold=mold,
        arm=ARM,
        recording_name="ds / nominal",
        properties={"planner": "ds"},
        metrics={"position_rmse_m": 0.001, "completed": True, "interactions": []},
    )
    return path, quat


def test_rrd_holds_entities_timeline_and_blueprint(rrd: tuple[Path, np.ndarray]) -> None:
    s = read_rrd_summary(rrd[0])
    for ep in (
        "/world/mold",
        "/world/demo",
        "/world/tool",
        "/world/commanded",
        "/world/tip",
        "/world/arm/capsules",
        "/world/arm/cylinders",
        "/world/arm/spheres",
        "/world/hand",
        "/world/hand/spring",
        "/plots/force/measured",
        "/plots/force/desired",
        "/plots/error/position_mm",
        "/plots/error/orientation_deg",
        "/events",
    ):
        assert ep in s.entity_paths, ep
    assert s.timelines == ("sim_time",)
    assert s.has_blueprint
    assert s.blueprint_views == (
        ("3D", "cell", "world"),
        ("TextDocument", "metrics", "run/metrics"),
        ("TextDocument", "run", "run/info"),
        ("TextLog", "events", "events"),
        ("TimeSeries", "normal force (N)", "plots/force"),
        ("TimeSeries", "pose error (mm, deg)", "plots/error"),
        ("TimeSeries", "subtask", "plots/subtask"),
    )
    assert s.application_id == "posedyn"
    assert s.rows["/world/tool"] == N and s.rows["/plots/force/measured"] == N
    assert s.time_range == pytest.approx((0.0, (N - 1) * 0.02))
    assert "Mesh3D:triangle_indices" in s.components["/world/mold"]
    assert "Capsules3D:translations" in s.components["/world/arm/capsules"]
    assert "Cylinders3D:centers" in s.components["/world/arm/cylinders"]
    assert "Ellipsoids3D:centers" in s.components["/world/arm/spheres"]
    assert "Points3D:positions" in s.components["/world/hand"]


def _temporal(path: Path, entity: str, column: str) -> list:
    rows: list = []
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.entity_path == entity and not chunk.is_static:
            rows += chunk.to_record_batch().column(column).to_pylist()
    return rows


def test_rrd_arm_shapes_follow_the_joint(rrd: tuple[Path, np.ndarray]) -> None:
    # the capsule starts at the joint (Rerun's capsules start at their translation), the
    # sphere sits 0.2 m out along the turning link
    caps = _temporal(rrd[0], "/world/arm/capsules", "Capsules3D:translations")
    assert len(caps) == N and all(len(r) == 1 for r in caps)
    np.testing.assert_allclose([r[0] for r in caps], np.tile([0.0, 0.0, 0.1], (N, 1)), atol=1e-6)
    th = np.linspace(0.0, np.pi / 2, N)
    spheres = np.array(
        [r[0] for r in _temporal(rrd[0], "/world/arm/spheres", "Ellipsoids3D:centers")]
    )
    np.testing.assert_allclose(
        spheres, np.stack([0.2 * np.cos(th), 0.2 * np.sin(th), np.full(N, 0.1)], axis=1), atol=1e-6
    )


def test_rrd_hand_only_while_it_holds(rrd: tuple[Path, np.ndarray]) -> None:
    rows = _temporal(rrd[0], "/world/hand", "Points3D:positions")
    t = np.arange(N) * 0.02
    held = (t >= 1.0) & (t < 1.4)
    assert [len(r) for r in rows] == held.astype(int).tolist()


def test_rrd_events_text_log(rrd: tuple[Path, np.ndarray]) -> None:
    texts = read_rrd_summary(rrd[0]).event_texts
    assert texts == (
        "transition: reach -> execute (|f_z| = 3.2 N >= 3 N)",
        "abort in execute (contact force 51 N over the range)",
        "info (saved)",
    )


def test_rrd_quaternions_are_xyzw(rrd: tuple[Path, np.ndarray]) -> None:
    path, quat = rrd
    got = []
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.entity_path == "/world/tool" and not chunk.is_static:
            got += [
                row[0]
                for row in chunk.to_record_batch().column("Transform3D:quaternion").to_pylist()
            ]
    np.testing.assert_allclose(np.array(got), quat[:, [1, 2, 3, 0]], atol=1e-6)


def test_rrd_pose_errors_are_logged_in_mm(rrd: tuple[Path, np.ndarray]) -> None:
    vals = []
    for chunk in RrdReader(rrd[0]).stream().collect().stream():
        if chunk.entity_path == "/plots/error/orientation_deg" and not chunk.is_static:
            vals += [
                row[0] for row in chunk.to_record_batch().column("Scalars:scalars").to_pylist()
            ]
    np.testing.assert_allclose(vals, np.degrees(np.linspace(0, 0.5, N)), atol=1e-6)


def test_summary_of_missing_or_foreign_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such file"):
        read_rrd_summary(tmp_path / "nope.rrd")
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not a rerun file at all")
    with pytest.raises(DataError, match="junk.rrd"):
        read_rrd_summary(junk)


def test_arm_without_its_joint_columns_is_refused(tmp_path: Path) -> None:
    demo = straight_demo()
    df = run_frame(
        demo.positions,
        demo.quaternions,
        demo.t,
        np.full(len(demo), 2),
        np.zeros(len(demo)),
        np.zeros(len(demo)),
    )
    with pytest.raises(ValueError, match="q_j"):
        write_run_rrd(tmp_path / "a.rrd", df, events_frame([]), arm=ARM)
    assert not (tmp_path / "a.rrd").exists()


def test_missing_mold_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such mold file"):
        load_mold_mesh(tmp_path / "mold.stl", [0, 0, 0])


def _column(path: Path, entity: str, component: str) -> list:
    """Every time-stamped value of one component column of an entity, in time order."""
    values: list = []
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            values += batch.column(component).to_pylist()
    return values


def test_rrd_forces_subtask_lane_and_metrics(rrd: tuple[Path, np.ndarray]) -> None:
    path, quat = rrd
    s = read_rrd_summary(path)
    for ep in (
        "/world/contact_force",
        "/world/hand_force",
        "/plots/subtask",
        "/run/metrics",
        "/plots/force/error",
    ):
        assert ep in s.entity_paths, ep
    assert s.rows["/world/contact_force"] == N and s.rows["/plots/subtask"] == N
    lane = np.array([v[0] for v in _column(path, "/plots/subtask", "Scalars:scalars")])
    assert set(lane) == {1.0, 2.0, 3.0}
    # no desired force (and no error) while the operator holds the arm
    t = np.arange(N) * 0.02
    fd = np.array(
        [v[0] if v else np.nan for v in _column(path, "/plots/force/desired", "Scalars:scalars")],
        dtype=float,
    )
    inter = (t >= 1.0) & (t < 1.4)
    assert np.isnan(fd[inter]).all() and np.allclose(fd[~inter], 10.0)
    # the contact force arrow is F_e turned into {B}: 9 N along the tool's z axis
    vec = np.array(_column(path, "/world/contact_force", "Arrows3D:vectors"))[:, 0, :]
    from posedyn_cli.geometry.quaternion import quat_rotate

    want = quat_rotate(quat, np.tile([0.0, 0.0, 9.0], (N, 1))) * 0.005
    np.testing.assert_allclose(vec, want, atol=1e-6)
    hand = np.array(_column(path, "/world/hand_force", "Arrows3D:vectors"))[:, 0, :]
    assert np.allclose(hand[inter, 1], -8.0 * 0.005) and np.allclose(hand[~inter], 0.0)


def test_rrd_verify_passes(rrd: tuple[Path, np.ndarray]) -> None:
    import shutil
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("rerun")
    exe_path = str(exe) if exe.exists() else shutil.which("rerun")
    if exe_path is None:
        pytest.skip("the rerun command is not installed")
    res = subprocess.run(
        [exe_path, "rrd", "verify", str(rrd[0])], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr


def test_docs_entity_table_matches_the_file(rrd: tuple[Path, np.ndarray], repo_root: Path) -> None:
    import re

    text = (repo_root / "docs" / "viewing-runs.md").read_text()
    begin, end = "<!-- rerun-entities:begin -->", "<!-- rerun-entities:end -->"
    block = text.split(begin, 1)[1].split(end, 1)[0]
    listed = set(re.findall(r"^\| `(/[^`]+)`", block, re.M))
    s = read_rrd_summary(rrd[0])
    assert listed == set(s.entity_paths)
