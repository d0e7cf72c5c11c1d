"""The ownership marker: the file that proves posedyn made an output directory.

Every directory a posedyn command makes as its output (a run, a repeats set, a sweep, a
figures directory) holds ``.posedyn-output``, a small JSON document::

    {"posedyn_output": 1, "kind": "run", "files": ["events.parquet", ...]}

``kind`` says which command's output it is; ``files`` lists the entries the directory was
written with (None for a directory that grows while it is used, a sweep), so an entry a
user added afterwards is seen as foreign and the directory is not replaced. Ownership is
proved by this marker alone, never by the names of the entries.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

#: The marker's file name.
OUTPUT_MARKER = ".posedyn-output"
#: The kinds of output directory posedyn makes.
OUTPUT_KINDS = ("run", "repeats", "sweep", "figures")
_MAX_MARKER_BYTES = 1 << 20


@dataclass(frozen=True)
class OutputMarker:
    """A parsed ownership marker.

    Attributes
    ----------
    kind : str
        One of :data:`OUTPUT_KINDS`.
    files : tuple of str or None
        The entries written with the directory (None: a directory that grows, a sweep).
    """

    kind: str
    files: tuple[str, ...] | None


def write_output_marker(directory: str | Path, kind: str, files: bool = True) -> None:
    """Write ``directory``'s marker of ``kind``, listing its present entries if ``files``."""
    if kind not in OUTPUT_KINDS:
        raise ValueError(f"unknown output kind {kind!r}")
    directory = Path(directory)
    names = sorted(n for n in os.listdir(directory) if n != OUTPUT_MARKER) if files else None
    doc = {"posedyn_output": 1, "kind": kind, "files": names}
    (directory / OUTPUT_MARKER).write_text(json.dumps(doc) + "\n")


def read_output_marker(directory: str | Path) -> OutputMarker | None:
    """The marker of ``directory``; None if it has none (or an unreadable or foreign one)."""
    path = Path(directory) / OUTPUT_MARKER
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > _MAX_MARKER_BYTES:
            return None
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(doc, dict) or doc.get("posedyn_output") != 1:
        return None
    kind, files = doc.get("kind"), doc.get("files")
    if kind not in OUTPUT_KINDS:
        return None
    if files is not None and not (
        isinstance(files, list) and all(isinstance(f, str) for f in files)
    ):
        return None
    return OutputMarker(kind, None if files is None else tuple(files))


def marker_writer(kind: str, files: bool = True) -> Callable[[Path], None]:
    """A ``finish`` callable for :func:`posedyn_cli.io.atomic.staged_directory`."""

    def finish(directory: Path) -> None:
        write_output_marker(directory, kind, files)

    return finish
