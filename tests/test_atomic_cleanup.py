"""Atomic writes: stale temporaries of dead processes, renames that an interrupt cannot split."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from posedyn_cli.io import atomic
from posedyn_cli.io.atomic import atomic_directory, atomic_path, clean_stale, defer_if_critical


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def _staging(parent: Path, pid: int, token: str, target: str, marker: bool = True) -> Path:
    path = parent / f".posedyn-{pid}-{token}.tmp"
    path.mkdir()
    if marker:
        doc = {"posedyn_staging": 1, "pid": pid, "token": token, "target": target}
        (path / ".posedyn-staging").write_text(json.dumps(doc))
    return path


def test_clean_stale_removes_only_marked_staging_of_dead_processes(tmp_path) -> None:
    dead, alive = _dead_pid(), os.getppid()
    gone = _staging(tmp_path, dead, "abcd_123", "run")
    kept = [
        _staging(tmp_path, alive, "abcd_123", "run"),  # a live process's
        _staging(tmp_path, dead, "zzzzzzzz", "run", marker=False),  # no marker: not ours
    ]
    lying = _staging(tmp_path, dead, "yyyyyyyy", "run", marker=False)
    (lying / ".posedyn-staging").write_text(json.dumps({"posedyn_staging": 1, "pid": 1}))
    kept.append(lying)  # a marker that names another pid and no token
    # names a user may give their own files, which the old name-only rule deleted
    users = [
        f".run.{dead}.abcd_123.tmp",
        f".run.old-{dead}",
        ".results.old-1",
        ".keep-ref.old-424242",
    ]
    for n in users:
        (tmp_path / n).mkdir()
        (tmp_path / n / "photo.jpg").write_text("mine")
    (tmp_path / "run").mkdir()
    removed = clean_stale(tmp_path / "run")
    assert removed == [gone] and not gone.exists()
    assert all(p.is_dir() for p in kept)
    assert all((tmp_path / n / "photo.jpg").read_text() == "mine" for n in users)


def test_clean_stale_puts_back_a_directory_moved_aside_by_a_killed_swap(tmp_path) -> None:
    staging = _staging(tmp_path, _dead_pid(), "abcdefgh", "run")
    (staging / ".old").mkdir()
    (staging / ".old" / "metrics.json").write_text("{}")
    clean_stale(tmp_path / "run")
    assert (tmp_path / "run" / "metrics.json").read_text() == "{}" and not staging.exists()


def test_an_interrupt_during_the_swap_is_raised_after_it(tmp_path, monkeypatch) -> None:
    target = tmp_path / "run"
    target.mkdir()
    (target / "old").write_text("old")
    real = os.replace

    def interrupted_replace(a, b):  # a signal handler runs between the two renames
        defer_if_critical(KeyboardInterrupt())
        real(a, b)

    monkeypatch.setattr(atomic.os, "replace", interrupted_replace)
    with pytest.raises(KeyboardInterrupt), atomic_directory(target) as tmp:
        (tmp / "new").write_text("new")
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert [p.name for p in target.iterdir()] == ["new"]


def test_a_failed_file_write_leaves_the_target_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "out.parquet"
    target.write_bytes(b"before")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("the stage failed")
    assert target.read_bytes() == b"before" and [p.name for p in tmp_path.iterdir()] == [
        "out.parquet"
    ]
