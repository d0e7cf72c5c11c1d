"""docs/ranges.md is the output of scripts/ranges_table.py (regenerate: run the script)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from posedyn_cli.stages.pipeline_tables import numeric_keys

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "ranges_table.py"
PAGE = REPO / "docs" / "ranges.md"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=REPO
    )


def test_the_page_is_the_generators_output() -> None:
    res = _run("--check")
    assert res.returncode == 0, res.stderr
    text = PAGE.read_text(encoding="utf-8")
    for key in numeric_keys():  # every pipeline number has its row, with its range
        assert key.range is not None
        assert f"| `{key.dotted}` | " in text, key.dotted
    assert "| reproduce | `--control-period` |" in text


def test_check_fails_on_a_stale_page(tmp_path) -> None:
    stale = tmp_path / "ranges.md"
    stale.write_text(PAGE.read_text(encoding="utf-8").replace("cell.tool_mass", "cell.tool"))
    res = _run("--check", "--output", str(stale))
    assert res.returncode == 1 and "out of date" in res.stderr, res.stderr
    assert _run("--output", str(stale)).returncode == 0
    assert stale.read_text(encoding="utf-8") == PAGE.read_text(encoding="utf-8")
