"""The docs blocks spliced from docs/results/*.md stay equal to those files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = str(REPO / "scripts" / "splice_results.py")


def _check(*pages: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, SCRIPT, "--check", *map(str, pages)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_results_blocks_in_the_docs_match_docs_results(tmp_path) -> None:
    res = _check()  # every page of splice_results.PAGES, with all of its blocks
    assert res.returncode == 0, res.stderr
    assert "results blocks up to date" in res.stdout
    # and it fails on a page whose block was edited by hand
    edited = tmp_path / "robot-recordings.md"
    edited.write_text(
        (REPO / "docs" / "robot-recordings.md")
        .read_text()
        .replace("| ds | taught ([mold]) |", "| ds | taught |", 1)
    )
    res = _check(edited)
    assert res.returncode == 1 and "differ" in res.stderr


def test_every_results_block_has_its_page() -> None:
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        import splice_results
    finally:
        sys.path.remove(str(REPO / "scripts"))
    assert set(splice_results.NAMES) == {"refixture", "planner-input", "single-sensor", "ensemble"}
    for rel, names in splice_results.PAGES.items():
        text = (REPO / rel).read_text()
        for name in names:
            assert f"<!-- {name}:begin" in text and f"<!-- {name}:end -->" in text, (rel, name)
    # the README no longer carries them: one copy of each table
    readme = (REPO / "README.md").read_text()
    assert not any(f"<!-- {name}:begin" in readme for name in splice_results.NAMES)
