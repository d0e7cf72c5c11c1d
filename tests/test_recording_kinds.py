"""Recording kinds (issue 19, item 2): a stroke goes on, a press, a hand push and a payload
are refused by import-rtde, fit and init-pipeline in one line naming the kind, unless
``--accept KIND``, which the output records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner, Result
from recording_kinds import (
    PAYLOAD,
    PRESS_DRIFT,
    PUSH_FORCE,
    PUSH_RISE,
    hand_push_recording,
    payload_recording,
    press_recording,
)
from ur_recordings import (
    Recording,
    flat_table_stl,
    table_recording,
    write_record_py,
    write_ur_rtde,
)

from posedyn_cli.cli import cli
from posedyn_cli.commands.options import ACCEPTABLE
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.learning import recording_kind
from posedyn_cli.learning.recording_kind import classify, classify_demo
from posedyn_cli.stages import mold_from_recording
from posedyn_cli.stages.import_rtde import tip_pose_and_wrench

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted((REPO / "datasets" / "demos").glob("*demo*.parquet"))

#: The non-strokes: the recording, its kind and what the refusal must say.
NOT_STROKES = {
    "press": (press_recording, "press", "a press at one spot"),
    "hand push": (hand_push_recording, "free", "free-space motion pushed by the hand"),
    "payload": (payload_recording, "payload", "a payload"),
}


def _model_meta(path: Path) -> dict:
    """The ``meta`` of a model file's JSON header."""
    with np.load(path) as npz:
        return json.loads(npz["__header__"].tobytes().decode())["meta"]


def _run(*args: object) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def _kind_of(rec: Recording) -> recording_kind.RecordingKind:
    """The classification of a UR recording's samples, converted as import-rtde does."""
    from posedyn_cli.geometry.quaternion import quat_from_rotvec

    pose = rec.tcp_pose
    pos, q, fe = tip_pose_and_wrench(
        pose[:, :3], quat_from_rotvec(pose[:, 3:]), rec.tcp_force, np.zeros(6)
    )
    assert fe is not None
    return classify(pos, q, fe[:, :3])


# ---------------------------------------------------------------- the classifier
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_stroke_with_approach_and_retreat_is_a_stroke(seed) -> None:
    kind = _kind_of(table_recording(seed=seed))
    assert kind.kind == "stroke", kind.describe()
    # the fixture's 22 cm approach and 15 cm lift are named as free space around it
    assert kind.approach == pytest.approx(0.22, abs=0.01)
    assert kind.retreat == pytest.approx(0.15, abs=0.01)
    assert "approach 2" in kind.describe() and "retreat 1" in kind.describe()
    # friction tilts the force by atan(0.2): the trace runs across its line
    assert kind.across > 3 * kind.along


def test_a_press_is_told_by_its_span_along_the_surface() -> None:
    kind = _kind_of(press_recording())
    assert kind.kind == "press"
    assert kind.span == pytest.approx(PRESS_DRIFT, abs=0.002)
    assert kind.line() == (
        f"recording: a press at one spot ({kind.span * 1e3:.0f} mm along the surface), not a "
        "stroke: the DS needs motion along the surface"
    )


def test_a_hand_push_is_told_by_the_force_along_the_motion() -> None:
    kind = _kind_of(hand_push_recording())
    assert kind.kind == "free"
    # it reaches the contact force all along the path: only the direction tells it apart
    assert kind.contact_samples >= recording_kind.MIN_CONTACT_SAMPLES
    assert kind.along == pytest.approx(PUSH_RISE, abs=0.01)
    assert kind.across < 0.1 * kind.along
    lo, hi = kind.contact_fz or (0.0, 0.0)
    assert PUSH_FORCE[0] - 1.5 < lo and hi < PUSH_FORCE[1] + 1.5
    assert "pushed by the hand" in kind.line()


def test_a_payload_is_a_steady_pull_of_the_wrong_sign() -> None:
    kind = _kind_of(payload_recording())
    assert kind.kind == "payload"
    assert kind.contact_samples == 0
    assert -PAYLOAD[1] < kind.fz_median < -PAYLOAD[0]
    assert f"a steady fz of {kind.fz_median:.1f} N" in kind.line()


def test_free_space_without_force_is_free() -> None:
    rec = payload_recording()
    kind = classify(
        rec.tcp_pose[:, :3],
        np.tile([0.0, 1.0, 0.0, 0.0], (len(rec.t), 1)),
        np.random.default_rng(0).normal(0.0, 0.4, (len(rec.t), 3)),
    )
    assert kind.kind == "free" and kind.contact_samples == 0
    assert "free-space motion (0 samples reach fz 3 N" in kind.line()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_demos_are_strokes(path) -> None:
    kind = classify_demo(read_trajectory(path))
    assert kind is not None and kind.kind == "stroke", kind and kind.describe()
    assert kind.span > 10 * recording_kind.MIN_STROKE


def test_the_numbers_shared_with_mold_and_the_options_agree() -> None:
    assert recording_kind.MIN_STROKE == mold_from_recording.MIN_SPAN
    assert recording_kind.MIN_CONTACT_SAMPLES == mold_from_recording.MIN_CONTACT_SAMPLES
    assert tuple(k for k in recording_kind.KINDS if k != "stroke") == ACCEPTABLE


# ---------------------------------------------------------------- import-rtde
@pytest.mark.parametrize("writer", [write_record_py, write_ur_rtde], ids=["record.py", "ur_rtde"])
@pytest.mark.parametrize("contact_only", [False, True], ids=["whole", "contact-only"])
def test_the_ur_fixture_imports_as_a_stroke(tmp_path, writer, contact_only) -> None:
    src = writer(tmp_path / "rec.txt", table_recording(seed=3))
    out = tmp_path / "demo.parquet"
    res = _run("import-rtde", src, "-o", out, *(["--contact-only"] if contact_only else []))
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("recording: ")]
    assert len(lines) == 1 and lines[0].startswith("recording: a stroke along a surface")
    meta = read_trajectory(out).meta["recording_kind"]
    assert meta["kind"] == "stroke" and meta["accepted"] is False


@pytest.mark.parametrize("name", list(NOT_STROKES))
def test_import_refuses_a_non_stroke_in_one_line(tmp_path, name) -> None:
    make, kind, words = NOT_STROKES[name]
    src = write_ur_rtde(tmp_path / "rec.csv", make())
    out = tmp_path / "demo.parquet"
    res = _run("import-rtde", src, "-o", out)
    assert res.exit_code == 1
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in res.output
    assert err[0].startswith(f"posedyn: error: {src}: {words}")
    assert "not a stroke" in err[0] and f"--accept {kind}" in err[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]


@pytest.fixture(scope="module")
def accepted(tmp_path_factory) -> dict[str, Path]:
    """Each non-stroke imported with --accept its kind."""
    d = tmp_path_factory.mktemp("accepted")
    out = {}
    for name, (make, kind, _) in NOT_STROKES.items():
        src = write_ur_rtde(d / f"{kind}.csv", make())
        demo = d / f"{kind}.parquet"
        res = _run("import-rtde", src, "-o", demo, "--accept", kind)
        assert res.exit_code == 0, res.output
        assert f"; accepted with --accept {kind}" in res.stdout
        out[name] = demo
    return out


@pytest.mark.parametrize("name", list(NOT_STROKES))
def test_accept_lets_each_kind_through_and_the_demo_records_it(accepted, name) -> None:
    _, kind, words = NOT_STROKES[name]
    meta = read_trajectory(accepted[name]).meta["recording_kind"]
    assert meta["kind"] == kind and meta["accepted"] is True
    assert meta["description"].startswith(words)


def test_accept_of_another_kind_does_not_let_it_through(tmp_path) -> None:
    src = write_ur_rtde(tmp_path / "rec.csv", press_recording())
    res = _run("import-rtde", src, "-o", tmp_path / "d.parquet", "--accept", "payload")
    assert res.exit_code == 1 and "a press at one spot" in res.stderr
    res = _run("import-rtde", src, "-o", tmp_path / "d.parquet", "--accept", "wobble")
    assert res.exit_code == 2 and "--accept" in res.stderr
    assert not (tmp_path / "d.parquet").exists()


# ---------------------------------------------------------------- fit
@pytest.mark.parametrize("name", list(NOT_STROKES))
def test_fit_refuses_a_non_stroke_and_accept_records_it(accepted, tmp_path, name) -> None:
    _, kind, words = NOT_STROKES[name]
    model = tmp_path / "model.npz"
    res = _run("fit", accepted[name], "-o", model)
    assert res.exit_code == 1
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {accepted[name]}: {words}")
    assert f"--accept {kind}" in err[0]
    assert not model.exists()
    res = _run("fit", accepted[name], "-o", model, "--accept", kind)
    assert res.exit_code == 0, res.output
    assert f"recording: {words}" in res.stdout and f"accepted with --accept {kind}" in res.stdout
    meta = _model_meta(model)
    assert meta["recording_kind"]["kind"] == kind and meta["recording_kind"]["accepted"] is True
    assert f"--accept {kind}" in meta["command"]


def test_fit_of_a_stroke_says_so_and_records_it(tmp_path) -> None:
    demo = SHIPPED[-1]  # demo 2: F_e in {E}
    res = _run("fit", demo, "-o", tmp_path / "m.npz")
    assert res.exit_code == 0, res.output
    assert "recording: a stroke along a surface" in res.stdout
    rk = _model_meta(tmp_path / "m.npz")["recording_kind"]
    assert rk["kind"] == "stroke" and rk["accepted"] is False


# ---------------------------------------------------------------- init-pipeline
@pytest.mark.parametrize("name", list(NOT_STROKES))
def test_init_pipeline_refuses_a_non_stroke(accepted, tmp_path, name) -> None:
    _, kind, words = NOT_STROKES[name]
    table = flat_table_stl(tmp_path / "table.stl")
    pipe = tmp_path / "mine.toml"
    res = _run("init-pipeline", accepted[name], "--mold", table, "-o", pipe)
    assert res.exit_code == 1
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {accepted[name]}: {words}")
    assert not pipe.exists()


def test_init_pipeline_accepts_a_press_and_says_so_in_the_header(accepted, tmp_path) -> None:
    table = flat_table_stl(tmp_path / "table.stl")
    pipe = tmp_path / "mine.toml"
    res = _run(
        "init-pipeline",
        accepted["press"],
        "--mold",
        table,
        "-o",
        pipe,
        "--accept",
        "press",
        "--mold-pose",
        "0.5,0,0.1",
    )
    assert res.exit_code == 0, res.output
    assert res.stdout.splitlines()[0].startswith("recording: a press at one spot")
    second = pipe.read_text().splitlines()[1]
    assert second.startswith("# recording: a press at one spot")
    assert second.endswith("; accepted with --accept press")


def test_the_recorded_kind_is_json(accepted) -> None:
    meta = read_trajectory(accepted["payload"]).meta["recording_kind"]
    assert json.loads(json.dumps(meta)) == meta
    assert meta["contact_samples"] == 0 and meta["span_along_surface"] == 0.0
