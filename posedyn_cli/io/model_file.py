"""Model files: named numpy arrays plus a JSON header, in one ``.npz`` archive.

The archive is read with ``allow_pickle=False``, so loading a model never executes code.
The header (array ``__header__``, a UTF-8 JSON string) holds ``schema`` (``"<kind>/<version>"``,
e.g. ``"model-ds/1"``) and ``meta`` (fit settings, statistics, provenance).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.trajectory import _json_default

_HEADER = "__header__"


@dataclass
class ModelFile:
    """The contents of a model file.

    Attributes
    ----------
    kind : str
        Model kind, e.g. ``"model-ds"`` or ``"model-dmp"``.
    version : int
        Schema version of that kind.
    arrays : dict of str to ndarray
        Numeric content.
    meta : dict
        JSON metadata.
    """

    kind: str
    version: int
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)


def save_model(
    path: str | Path,
    kind: str,
    version: int,
    arrays: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
) -> Path:
    """Write a model file atomically."""
    if _HEADER in arrays:
        raise ValueError(f"array name {_HEADER!r} is reserved")
    header = json.dumps({"schema": f"{kind}/{version}", "meta": dict(meta)}, default=_json_default)
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise ValueError(f"array {k!r} has dtype object, which cannot be stored safely")
    payload[_HEADER] = np.frombuffer(header.encode(), dtype=np.uint8)
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **payload)
    return path


def load_model(path: str | Path, kinds: Mapping[str, int] | Iterable[str]) -> ModelFile:
    """Load a model file and check its kind and version.

    Parameters
    ----------
    path : path-like
        The model file.
    kinds : mapping of kind to supported version (or iterable of kinds, any version)
        What the caller accepts.

    Raises
    ------
    DataError
        If the file is missing, not a posedyn model, or of another kind or version.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError("no such file", path)
    if not zipfile.is_zipfile(path):
        raise DataError("not a posedyn model file (not an .npz archive)", path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if _HEADER not in npz.files:
                raise DataError("not a posedyn model file (no header)", path)
            header = json.loads(npz[_HEADER].tobytes().decode())
            arrays = {k: npz[k] for k in npz.files if k != _HEADER}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, UnicodeDecodeError) as exc:
        cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"not a posedyn model file ({cause})", path) from None
    schema = str(header.get("schema", ""))
    kind, _, version = schema.partition("/")
    if not version.isdigit():
        raise DataError(f"model schema is {schema!r}, expected '<kind>/<version>'", path)
    wanted = dict(kinds) if isinstance(kinds, Mapping) else {k: None for k in kinds}
    if kind not in wanted:
        raise DataError(
            f"model kind is {kind!r}, expected {' or '.join(repr(k) for k in wanted)}", path
        )
    if wanted[kind] is not None and int(version) != wanted[kind]:
        raise DataError(
            f"model {kind!r} has schema version {version}, this posedyn reads version "
            f"{wanted[kind]}: refit the model",
            path,
        )
    return ModelFile(kind=kind, version=int(version), arrays=arrays, meta=header.get("meta", {}))
