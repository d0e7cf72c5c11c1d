"""The Makefile chain is stale after a change of the code, so the golden check cannot pass on
artefacts of other code.

The Makefile is copied into a scratch tree with a one-file stand-in package; ``make -t``
marks the chain as built and ``make -q`` asks whether a run target is up to date.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RUN_STAMP = "b/runs/ds-nominal.done"

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")


def _make(tree: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["make", "--no-print-directory", "BUILD=b", *args],
        cwd=tree,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    shutil.copy(REPO / "Makefile", tmp_path / "Makefile")
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    stand_ins = (
        "pipelines/layup.toml",
        "datasets/mold.stl",
        "datasets/golden/metrics.toml",
        "requirements/lock.txt",
    )
    for rel in stand_ins:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("stand-in\n")
    (tmp_path / "posedyn_cli" / "control").mkdir(parents=True)
    (tmp_path / "posedyn_cli" / "control" / "gains.py").write_text("DAMPING = 80.0\n")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / ".installed").touch()
    (tmp_path / "b" / "runs").mkdir(parents=True)  # make -t creates no directories
    assert _make(tmp_path, "-t", RUN_STAMP).returncode == 0
    assert _make(tmp_path, "-q", RUN_STAMP).returncode == 0
    return tmp_path


def test_touching_the_code_keeps_the_chain(tree: Path) -> None:
    (tree / "posedyn_cli" / "control" / "gains.py").touch()
    assert _make(tree, "-q", RUN_STAMP).returncode == 0


def test_a_code_change_makes_the_whole_chain_stale(tree: Path) -> None:
    (tree / "posedyn_cli" / "control" / "gains.py").write_text("DAMPING = 20.0\n")
    assert _make(tree, "-q", RUN_STAMP).returncode == 1
    plan = _make(tree, "-n", RUN_STAMP).stdout
    for stage in ("demo-record", "normals", "fit", "reproduce"):
        assert f"posedyn {stage}" in plan, plan


def test_a_new_source_file_makes_the_chain_stale(tree: Path) -> None:
    (tree / "posedyn_cli" / "control" / "extra.py").write_text("X = 1\n")
    assert _make(tree, "-q", RUN_STAMP).returncode == 1


def test_a_dependency_change_makes_the_chain_stale(tree: Path) -> None:
    pyproject = tree / "pyproject.toml"
    pyproject.write_text(pyproject.read_text() + "\n# another dependency set\n")
    assert _make(tree, "-q", RUN_STAMP).returncode == 1
