"""docs/results/pipeline-keys.md is scripts/pipeline_keys.py's output (regenerate: run it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "pipeline_keys.py"


def test_the_page_is_the_scripts_output():
    out = subprocess.run(
        [sys.executable, str(SCRIPT)], capture_output=True, text=True, check=True
    ).stdout
    page = (REPO / "docs" / "results" / "pipeline-keys.md").read_text()
    assert page == out, "docs/results/pipeline-keys.md is stale: run scripts/pipeline_keys.py"


def test_the_realistic_cell_shows_its_own_keys():
    page = (REPO / "docs" / "results" / "pipeline-keys.md").read_text()
    realistic = page.split("## realistic.toml", 1)[1].split("\n## ", 1)[0]
    assert "| `realism." in realistic  # its own tables
    assert "`reproduce.planner_input` | — | `'force-controlled'` |" in realistic
