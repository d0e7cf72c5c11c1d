"""Exceptions that the CLI maps to exit codes.

``DataError`` is bad input data (exit code 1); ``ConfigError`` is a bad pipeline or option
value found after parsing (exit code 2, like a click usage error). Both carry a one-line
message that names the file, the column or the option and what was expected.
"""

from __future__ import annotations

from pathlib import Path


class PosedynError(Exception):
    """Base class of the errors that end a stage with a one-line message."""

    exit_code = 1

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)


class DataError(PosedynError):
    """An input file holds data that the stage cannot use (exit code 1)."""

    exit_code = 1


class ConfigError(PosedynError):
    """A pipeline file or an option has a missing, unknown or invalid value (exit code 2)."""

    exit_code = 2


class SimulationError(PosedynError):
    """The simulation left its valid range (NaN, runaway force, joint limit)."""

    exit_code = 1
