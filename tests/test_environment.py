"""The environment is the lock's: exact versions, one per package (scripts/check_env.py)."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"


def _check_env():
    spec = importlib.util.spec_from_file_location("check_env", ROOT / "scripts" / "check_env.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_lock_pins_every_package_with_hashes_and_takes_the_measured_mujoco() -> None:
    text = LOCK.read_text()
    pins = _check_env().locked_versions(LOCK)
    assert pins["mujoco"] == "4.1.0" and pins["mujoco-core"] == "4.1.0"
    for name in ("numpy", "scipy", "numba", "llvmlite", "pandas", "pyarrow", "pip", "setuptools"):
        assert name in pins, name
    # every pin is followed by at least one hash: pip installs it with --require-hashes
    blocks = [b for b in text.split("\n") if "==" in b and not b.startswith("#")]
    assert blocks and all(b.rstrip().endswith("\\") for b in blocks)


def test_markers_select_the_pins_of_this_python(tmp_path: Path) -> None:
    lock = tmp_path / "lock.txt"
    lock.write_text(
        "a==1.0 \\\n    --hash=sha256:00\n"
        "b==2.0 ; python_full_version < '3.0' \\\n    --hash=sha256:00\n"
        "b==3.0 ; python_full_version >= '3.0' \\\n    --hash=sha256:00\n"
        "C_d.e==4.0 ; sys_platform == 'no-such-platform' \\\n    --hash=sha256:00\n"
    )
    assert _check_env().locked_versions(lock) == {"a": "1.0", "b": "3.0"}


@pytest.mark.skipif(
    bool(os.environ.get("POSEDYN_UNLOCKED")),
    reason="make test-latest runs the suite in an environment newer than the lock",
)
def test_this_environment_is_exactly_the_lock() -> None:
    if Path(sys.prefix).resolve() != (ROOT / ".venv").resolve():
        pytest.skip(f"not the project's .venv ({sys.prefix})")
    assert _check_env().differences(LOCK) == []
