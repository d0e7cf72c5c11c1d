"""Tables in the docs that a script generates stay equal to the script's output, and the
README's links into the repository point at files that exist."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_golden_table_in_the_docs_matches_the_golden_file() -> None:
    page = REPO / "docs" / "checks.md"
    res = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "golden_table.py"), "--check", str(page)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "golden table up to date" in res.stdout


def test_golden_table_check_fails_on_an_edited_page(tmp_path) -> None:
    edited = tmp_path / "checks.md"
    text = (REPO / "docs" / "checks.md").read_text()
    row = "| ds | nominal | `position_rmse_mm` |"
    assert row in text
    edited.write_text(text.replace(row, "| ds | nominal | `position_rmse` |", 1))
    res = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "golden_table.py"), "--check", str(edited)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 1 and "differs" in res.stderr


@pytest.mark.parametrize("name", ["README.md", "CONTRIBUTING.md"])
def test_links_point_at_files_that_exist(name: str) -> None:
    # mkdocs --strict (make docs) checks the links between docs pages; README.md and
    # CONTRIBUTING.md are not among them, so their relative links are checked here
    text = (REPO / name).read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert any(t.startswith("docs/") for t in local)
    missing = [t for t in local if not (REPO / t).exists()]
    assert not missing, missing
