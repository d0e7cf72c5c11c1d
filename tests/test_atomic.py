"""Atomic writes (posedyn_cli.io.atomic): a write that fails inside leaves nothing behind and
the old target untouched; a write that succeeds replaces the target whole."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from posedyn_cli.io.atomic import atomic_directory, atomic_path, staging_marker


class _WriteFailedError(RuntimeError):
    pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_failed_file_write_leaves_nothing_and_keeps_the_old_target(tmp_path: Path) -> None:
    target = tmp_path / "out" / "model.npz"
    target.parent.mkdir()
    target.write_text("old")
    with pytest.raises(_WriteFailedError), atomic_path(target) as tmp:
        # the temporary keeps the target's name, in a marked staging directory beside it
        assert tmp.parent.parent == target.parent and tmp.name == target.name
        assert staging_marker(tmp.parent) is not None
        tmp.write_text("half writ")
        raise _WriteFailedError
    assert target.read_text() == "old"
    assert sorted(p.name for p in target.parent.iterdir()) == ["model.npz"]


def test_failed_first_file_write_creates_nothing(tmp_path: Path) -> None:
    target = tmp_path / "plan.parquet"
    with pytest.raises(_WriteFailedError), atomic_path(target) as tmp:
        tmp.write_bytes(b"\0" * 100)
        raise _WriteFailedError
    assert list(tmp_path.iterdir()) == []


def test_file_write_replaces_the_target_with_the_ordinary_mode(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"
    target.write_text("old")
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    # mkstemp makes 0600 files; the result has the mode a plain open() would give it
    assert target.stat().st_mode & 0o777 == 0o666 & ~_umask()


def test_failed_directory_write_leaves_nothing_and_keeps_the_old_target(tmp_path: Path) -> None:
    target = tmp_path / "run"
    target.mkdir()
    (target / "metrics.json").write_text("{}")
    with pytest.raises(_WriteFailedError), atomic_directory(target) as tmp:
        assert tmp.parent.parent == tmp_path and staging_marker(tmp.parent) is not None
        (tmp / "run.parquet").write_text("half")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "x").write_text("x")
        raise _WriteFailedError
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert [p.name for p in target.iterdir()] == ["metrics.json"]
    assert (target / "metrics.json").read_text() == "{}"


def test_directory_write_replaces_the_target_whole(tmp_path: Path) -> None:
    target = tmp_path / "run"
    target.mkdir()
    (target / "stale.txt").write_text("stale")
    with atomic_directory(target) as tmp:
        (tmp / "run.parquet").write_text("new")
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert [p.name for p in target.iterdir()] == ["run.parquet"]
    assert target.stat().st_mode & 0o777 == 0o777 & ~_umask()
