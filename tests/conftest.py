"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return REPO


#: Test modules that run the simulated cell, a reduced chain or many subprocesses: marked
#: ``slow`` as a whole, so ``make test-fast`` (``pytest -m "not slow"``) skips them.
SLOW_MODULES = frozenset(
    {
        "test_reproduce",
        "test_golden_regression",
        "test_shipped_demos",
        "test_sim_cell",
        "test_demo_record",
        "test_makefile_staleness",
        "test_signals",
        "test_compare_run_dir",
        "test_bad_input_table",
        "test_finite_inputs",
        "test_supervisor",
        "test_import_rtde",
        "test_sweep",
        "test_reproduce_batch",
        "test_paper_switch_runs",
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test of a :data:`SLOW_MODULES` module ``slow``."""
    for item in items:
        if item.module is not None and item.module.__name__ in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
