"""Read a pipeline file, change keys, write it back as TOML (for the switch-table scripts).

Only what pipeline files hold (the writer is ``posedyn_cli.io.toml_write``). Relative
paths (``[mold] stl``) are made absolute, so the written file may live anywhere.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from posedyn_cli.io.toml_write import dumps

#: A key whose value this marks is removed (e.g. back to "the model's own resume gate").
ABSENT = object()


def load(path: Path) -> dict[str, Any]:
    """The pipeline as nested dicts, with ``[mold] stl`` made absolute."""
    data = tomllib.loads(Path(path).read_text())
    mold = data.get("mold", {})
    if "stl" in mold:
        mold["stl"] = str((Path(path).parent / mold["stl"]).resolve())
    return data


def get(data: dict[str, Any], dotted: str) -> Any:
    """The value at ``table.sub.key`` (``ABSENT`` when missing)."""
    *tables, key = dotted.split(".")
    node = data
    for t in tables:
        node = node.get(t, {})
    return node.get(key, ABSENT)


def with_value(data: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    """A copy of ``data`` with ``table.sub.key`` set to ``value`` (``ABSENT``: removed, and
    with it each table the removal leaves empty)."""
    out = copy.deepcopy(data)
    *tables, key = dotted.split(".")
    node = out
    path = []
    for t in tables:
        path.append((node, t))
        node = node.setdefault(t, {})
    if value is ABSENT:
        node.pop(key, None)
        # a table left empty goes too, as if the file never had it
        for parent, t in reversed(path):
            if parent[t]:
                break
            del parent[t]
    else:
        node[key] = value
    return out


def write(data: dict[str, Any], path: Path) -> Path:
    """Write ``data`` as TOML to ``path`` (parents made)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(data))
    return path
