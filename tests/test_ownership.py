"""Output ownership: the audit's cases of deleted, overwritten or discarded data, each refused.

A command writes only into a new path, an empty directory or a directory it made (its
``.posedyn-output`` marker, not the names inside); never into its own inputs or inside
another posedyn output; its temporaries are marked staging directories no user file can
match; a second writer of one output fails at once; a failed command leaves nothing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from run_dir_fakes import make_run_dir
from test_bad_input_table import COMMANDS, good  # noqa: F401 (the fixture)
from test_outputs import inputs  # noqa: F401 (the fixture)

from posedyn_cli.cli import cli
from posedyn_cli.io.atomic import atomic_path, staged_directory
from posedyn_cli.io.markers import OUTPUT_MARKER, marker_writer, read_output_marker
from posedyn_cli.io.outputs import output_dir_state, output_lock

REPO = Path(__file__).resolve().parents[1]


def _tree(d: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(d.rglob("*"))
    }


def _refused(args: list, code: int, words: str, root: Path) -> str:
    """Run the CLI; assert the exit code, one stderr line with ``words``, nothing changed."""
    before = _tree(root)
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == code, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert "Traceback" not in res.output
    assert _tree(root) == before
    return lines[0]


def _repeats_dir(path: Path, n: int = 2) -> Path:
    """A repeats directory as ``reproduce --repeats`` writes it (fake runs)."""
    with staged_directory(path, marker_writer("repeats")) as staged:
        for k in range(n):
            make_run_dir(staged.path / f"rep-{k:02d}")
        runs = [f"rep-{k:02d}" for k in range(n)]
        (staged.path / "repeats.json").write_text(json.dumps({"runs": runs, "repeats": n}))
    return path


# ------------------------------------------------------------ 1. reproduce -o deletes data
def test_lookalike_temporaries_make_a_directory_foreign_not_empty(inputs, tmp_path) -> None:  # noqa: F811
    out = tmp_path / "mine"
    out.mkdir()
    (out / ".results.old-1").write_text("my results")
    (out / ".notes.12.abcdefgh.tmp").write_text("my notes")
    (out / ".photos.old-2023").mkdir()
    (out / ".photos.old-2023" / "a.jpg").write_bytes(b"\xff\xd8photo")
    assert output_dir_state(out) is None
    _refused(COMMANDS["reproduce-offline"](inputs, out), 1, "no .posedyn-output marker", tmp_path)


def test_a_users_lookalike_file_beside_the_output_survives_a_write(tmp_path) -> None:
    keep = tmp_path / ".keep-ref.old-424242"
    keep.mkdir()
    (keep / "ref.txt").write_text("mine")
    stale = tmp_path / ".run.424242.abcdefgh.tmp"
    stale.write_text("mine too")
    make_run_dir(tmp_path / "keep-ref")
    with atomic_path(tmp_path / "keep-ref.md") as tmp:
        tmp.write_text("x")
    assert (keep / "ref.txt").read_text() == "mine" and stale.read_text() == "mine too"


def test_a_run_directory_with_an_added_file_is_not_replaced(inputs, tmp_path) -> None:  # noqa: F811
    out = make_run_dir(tmp_path / "run")
    (out / "notes.txt").write_text("what I saw")
    line = _refused(
        COMMANDS["reproduce-offline"](inputs, out), 1, "other files were added", tmp_path
    )
    assert "notes.txt" in line


def test_a_run_directory_without_the_marker_is_not_replaced(inputs, tmp_path) -> None:  # noqa: F811
    out = make_run_dir(tmp_path / "run")
    (out / OUTPUT_MARKER).unlink()  # an older posedyn's, or written by hand in its layout
    _refused(COMMANDS["reproduce-offline"](inputs, out), 1, "remove it to let posedyn", tmp_path)


def test_a_forged_marker_of_another_kind_does_not_make_it_a_run(inputs, tmp_path) -> None:  # noqa: F811
    out = tmp_path / "figs"
    out.mkdir()
    (out / OUTPUT_MARKER).write_text(json.dumps({"posedyn_output": 1, "kind": "figures"}))
    (out / "a.png").write_bytes(b"png")
    _refused(COMMANDS["reproduce-offline"](inputs, out), 1, "posedyn figures directory", tmp_path)


# ------------------------------------------------- 2. compare and figures write elsewhere
def test_compare_does_not_overwrite_its_own_input_repeats(tmp_path) -> None:
    reps = _repeats_dir(tmp_path / "rep-ds")
    args = ["compare", reps, "-o", reps / "repeats.json"]
    _refused(args, 2, "lies inside the input directory", tmp_path)
    assert output_dir_state(reps) == "repeats"


def test_compare_does_not_write_into_a_run_directory_it_does_not_read(tmp_path) -> None:
    run = make_run_dir(tmp_path / "a")
    other = make_run_dir(tmp_path / "b")
    _refused(["compare", run, "-o", other / "table.md"], 1, "posedyn run directory", tmp_path)


@pytest.fixture
def plan_file(tmp_path: Path) -> Path:
    model = tmp_path / "model.npz"
    demo = REPO / "datasets" / "demos" / "layup-demo2.parquet"
    res = CliRunner().invoke(cli, ["fit", str(demo), "--method", "dmp", "-o", str(model)])
    assert res.exit_code == 0, res.output
    plan = tmp_path / "plan.parquet"
    res = CliRunner().invoke(cli, ["plan", str(model), "-o", str(plan)])
    assert res.exit_code == 0, res.output
    return plan


def test_figures_refuses_a_foreign_directory(plan_file, tmp_path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "fig7-rollouts.png").write_bytes(b"my own figure")
    _refused(["figures", plan_file, "-o", out], 1, "not a posedyn figures directory", tmp_path)


def test_figures_refuses_the_current_directory(plan_file, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    _refused(["figures", plan_file, "-o", "."], 2, "current directory", tmp_path)


def test_figures_refuses_a_symlink(plan_file, tmp_path) -> None:
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    _refused(["figures", plan_file, "-o", tmp_path / "link"], 1, "symbolic link", tmp_path)


def test_figures_refuses_its_own_input_run_directory(tmp_path) -> None:
    run = make_run_dir(tmp_path / "run")
    _refused(["figures", run, "-o", run], 2, "the input", tmp_path)
    _refused(["figures", run, "-o", run / "figs"], 2, "lies inside the input", tmp_path)


def test_a_failed_figures_leaves_nothing(plan_file, tmp_path) -> None:
    out = tmp_path / "new" / "figs"
    res = CliRunner().invoke(
        cli, ["figures", str(plan_file), "--demo", str(tmp_path / "gone.parquet"), "-o", str(out)]
    )
    assert res.exit_code == 1 and "Traceback" not in res.output, res.output
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz", "plan.parquet"]


def test_figures_replaces_only_its_own_output_whole(plan_file, tmp_path) -> None:
    out = tmp_path / "figs"
    for _ in range(2):
        res = CliRunner().invoke(cli, ["figures", str(plan_file), "-o", str(out), "--dpi", "30"])
        assert res.exit_code == 0, res.output
    marker = read_output_marker(out)
    assert marker is not None and marker.kind == "figures"
    assert sorted(p.name for p in out.iterdir()) == sorted([OUTPUT_MARKER, *marker.files])


# ------------------------------------------- 3. nested outputs, outputs inside runs, locks
def test_reproduce_batch_refuses_one_rows_output_inside_anothers(inputs, tmp_path) -> None:  # noqa: F811
    args = ["reproduce-batch", "--pipeline", inputs["pipeline"], "--demo", inputs["demo2"]]
    args += ["--row", "offline", "nominal", "-", tmp_path / "rb-nest"]
    args += ["--row", "offline", "nominal", "-", tmp_path / "rb-nest" / "inner"]
    _refused([*args, "--no-progress"], 2, "lies inside the output", tmp_path)


def _sweep_args(i: dict[str, Path], out: Path) -> list:
    args = ["sweep", "--pipeline", i["pipeline"], "--demo", i["demo2"], "--planner", "offline"]
    return [*args, "--scenario", "nominal", "--grid", "cell.friction=[0.4, 0.5]", "-o", out]


@pytest.mark.parametrize("cmd", ["reproduce-offline", "fit", "compare", "sweep"])
def test_an_output_inside_an_existing_run_directory_is_refused(inputs, tmp_path, cmd) -> None:  # noqa: F811
    run = make_run_dir(tmp_path / "run")
    target = run / ("inner" if cmd in ("reproduce-offline", "sweep") else "out.file")
    args = _sweep_args(inputs, target) if cmd == "sweep" else COMMANDS[cmd](inputs, target)
    _refused(args, 1, "lies inside", tmp_path)


def test_a_second_writer_of_one_output_fails_at_once(inputs, tmp_path) -> None:  # noqa: F811
    out = tmp_path / "run"
    with output_lock(out):
        line = _refused_with_lock(COMMANDS["reproduce-offline"](inputs, out), tmp_path)
    assert f"(pid {os.getpid()})" in line
    assert not (tmp_path / ".run.posedyn-lock").exists()


def _refused_with_lock(args: list, root: Path) -> str:
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 1, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "another posedyn process" in lines[0], res.stderr
    assert not (root / "run").exists()
    return lines[0]


def test_a_users_file_named_like_the_lock_is_not_touched(inputs, tmp_path) -> None:  # noqa: F811
    lock = tmp_path / ".run.posedyn-lock"
    lock.write_text("my file, not a lock\n")
    _refused(COMMANDS["reproduce-offline"](inputs, tmp_path / "run"), 1, "is in the way", tmp_path)
    assert lock.read_text() == "my file, not a lock\n"


@pytest.mark.slow
def test_four_concurrent_reproductions_into_one_directory_one_succeeds(inputs, tmp_path) -> None:  # noqa: F811
    out = tmp_path / "run"
    args = [
        sys.executable,
        "-m",
        "posedyn_cli",
        *map(str, COMMANDS["reproduce-offline"](inputs, out)),
    ]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    procs = []
    for _ in range(4):
        procs.append(
            subprocess.Popen(
                args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
            )
        )
        time.sleep(0.05)
    results = [(p.wait(timeout=600), p.stderr.read() if p.stderr else "") for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 1, 1, 1], results
    losers = [err for code, err in results if code == 1]
    assert all("another posedyn process" in err and err.count("\n") == 1 for err in losers)
    assert output_dir_state(out) == "run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in", "run"]


# --------------------------------------------------------------- a failed command's leftovers
def test_a_failed_file_command_removes_the_directories_it_made(tmp_path) -> None:
    out = tmp_path / "a" / "b" / "model.npz"
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    res = CliRunner().invoke(cli, ["fit", str(bad), "-o", str(out)])
    assert res.exit_code == 1, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.parquet"]


@pytest.mark.slow
def test_a_sweep_that_cannot_reach_its_scheduler_leaves_nothing(inputs, tmp_path) -> None:  # noqa: F811
    pytest.importorskip("distributed")
    out = tmp_path / "sw"
    args = ["sweep", "--pipeline", inputs["pipeline"], "--demo", inputs["demo2"]]
    args += ["--planner", "offline", "--scenario", "nominal", "--grid", "cell.friction=[0.4, 0.5]"]
    args += ["--scheduler", "tcp://127.0.0.1:1", "-o", out]
    before = _tree(tmp_path)
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 2, res.output
    assert "cannot connect" in res.stderr and "Traceback" not in res.output
    assert _tree(tmp_path) == before


def test_a_symlink_or_directory_named_like_the_lock_is_refused(inputs, tmp_path) -> None:  # noqa: F811
    (tmp_path / ".run.posedyn-lock").symlink_to(tmp_path / "elsewhere")
    _refused(COMMANDS["reproduce-offline"](inputs, tmp_path / "run"), 1, "cannot take", tmp_path)
    assert not (tmp_path / "elsewhere").exists()
