"""Model files: named numpy arrays plus a JSON header, in one ``.npz`` archive.

The archive is read with ``allow_pickle=False``, so loading a model never executes code.
The header (array ``__header__``, a UTF-8 JSON string) holds ``schema`` (``"<kind>/<version>"``,
e.g. ``"model-ds/1"``) and ``meta`` (fit settings, statistics, provenance).

Loading is bounded before anything is inflated (:func:`load_model`): the archive's central
directory (its size and member count, read from the end record before :mod:`zipfile`
parses it), each member's declared size and the sum of them against the archive's size on
disk, each ``.npy`` header's length field (read from its first 12 bytes, before the header),
then each array's declared shape and dtype against its member's size and against the
kind's layout (:class:`ArraySpec`, :class:`Dim`). So the peak memory of loading any file is
bounded by a small multiple of its size on disk (``tests/test_model_bounds.py`` measures it
on crafted archives).
"""

from __future__ import annotations

import io
import json
import struct
import time
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.trajectory import _json_default
from posedyn_cli.ranges import Range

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
    payload: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise ValueError(f"array {k!r} has dtype object, which cannot be stored safely")
    payload[_HEADER] = np.frombuffer(header.encode(), dtype=np.uint8)
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        _write_npz(fh, payload)
    return path


#: Arrays up to this size are deflated in the archive (as ``np.savez_compressed`` does),
#: larger ones stored: deflating a 500 Hz recording's float64 arrays took longer than the
#: fit (1.4 s of a 100,000-sample fit) and saved little (noise-like mantissas).
DEFLATE_MAX_BYTES = 2**16


def _write_npz(fh: Any, payload: Mapping[str, np.ndarray]) -> None:
    """Write ``payload`` as an ``.npz`` archive ``np.load`` and :func:`load_model` read."""
    stamp = time.localtime()[:6]
    with zipfile.ZipFile(fh, mode="w", allowZip64=True) as zf:
        for name, value in payload.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=stamp)
            info.compress_type = (
                zipfile.ZIP_DEFLATED if value.nbytes <= DEFLATE_MAX_BYTES else zipfile.ZIP_STORED
            )
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


@dataclass(frozen=True)
class Dim:
    """A named length shared by a kind's arrays, with the range it may take.

    Attributes
    ----------
    name : str
        E.g. ``"N"`` (demo samples) or ``"K"`` (diffeomorphism maps); it must agree across
        the arrays that name it.
    range : Range
        The lengths a file may declare (an integer range), checked before any data is read.
    """

    name: str
    range: Range


@dataclass(frozen=True)
class ArraySpec:
    """One array a model kind declares.

    Attributes
    ----------
    shape : tuple of int, str, Dim or None
        Expected shape: an int is a fixed length, a str or a :class:`Dim` a named length
        that must agree across the kind's arrays (a Dim also within its range), None any
        length (within the size limits).
    required : bool
        Whether every file of the kind holds it.
    dtype : {"f", "i"}
        Kind of the stored dtype: float (float64, checked finite) or integer.
    values : Range, optional
        The range every element must lie in (checked once the array is read).
    """

    shape: tuple[int | str | Dim | None, ...]
    required: bool = True
    dtype: str = "f"
    values: Range | None = None


#: Most bytes one array of a model may take once loaded, and all arrays together; the
#: largest shipped model holds ~0.2 MB, a 10^6-sample demo's ~176 MB.
MAX_ARRAY_BYTES = 256 * 2**20
MAX_MODEL_BYTES = 512 * 2**20
#: Most members (arrays) of a model archive and the largest JSON header, bytes.
MAX_MEMBERS = 64
MAX_HEADER_BYTES = 2**20
#: Largest central directory of a model archive, bytes: ``MAX_MEMBERS`` entries of at most
#: 512 bytes (46 fixed, the name, a zip64 extra field). :mod:`zipfile` builds an object per
#: entry of the directory it is given, so a 46-byte entry costs it ~0.5 kB: the directory's
#: size is checked from the archive's end record before zipfile reads it.
MAX_DIRECTORY_BYTES = MAX_MEMBERS * 512
#: Longest ``.npy`` header, bytes: numpy's own limit (``max_header_size``); posedyn writes
#: 128. numpy reads the whole declared length before checking it (a header declaring 3 GiB
#: took 6.6 GB and 32 s to refuse), so the length field is read and checked first.
MAX_NPY_HEADER_BYTES = 10_000
#: The members' declared sizes together may exceed the archive's size on disk by at most this
#: factor plus ``INFLATION_SLACK`` bytes. posedyn stores every array above 64 KiB
#: uncompressed (``DEFLATE_MAX_BYTES``), so a model it writes inflates to about its size on
#: disk (the shipped fits: x1.1); the bound keeps the peak memory of loading any file within
#: 3x its size on disk + 100 MB.
MAX_INFLATION = 2
INFLATION_SLACK = 16 * 2**20

_NPY_MAGIC = b"\x93NUMPY"
_EOCD = b"PK\x05\x06"
_EOCD64_LOCATOR = b"PK\x06\x07"
_EOCD64 = b"PK\x06\x06"


def _refuse(message: str, path: Path) -> DataError:
    return DataError(f"not a posedyn model file ({message})", path)


def _check_directory(path: Path, size: int) -> None:
    """Refuse an archive whose central directory is too large, before zipfile parses it.

    Reads the end-of-central-directory record (zip64 too) as :mod:`zipfile` finds it (the
    last signature in the final 64 KiB); an archive without one is left to zipfile.
    """
    with open(path, "rb") as fh:
        n = min(size, 22 + 0xFFFF)
        fh.seek(size - n)
        tail = fh.read(n)
        i = tail.rfind(_EOCD)
        if i < 0 or n - i < 22:
            return
        entries, cd_size, cd_offset = struct.unpack("<2xHLL", tail[i + 8 : i + 20])
        if entries == 0xFFFF or 0xFFFFFFFF in (cd_size, cd_offset):
            loc = tail[i - 20 : i] if i >= 20 else b""
            if len(loc) == 20 and loc[:4] == _EOCD64_LOCATOR:
                (offset,) = struct.unpack("<Q", loc[8:16])
                if offset + 56 <= size:
                    fh.seek(offset)
                    rec = fh.read(56)
                    if rec[:4] == _EOCD64:
                        entries, cd_size = struct.unpack("<QQ", rec[32:48])
    if entries > MAX_MEMBERS:
        raise _refuse(f"{entries:,} members, at most {MAX_MEMBERS} expected", path)
    if cd_size > MAX_DIRECTORY_BYTES:
        raise _refuse(
            f"its directory takes {cd_size:,} bytes, at most {MAX_DIRECTORY_BYTES:,} expected",
            path,
        )


def _check_members(infos: list[zipfile.ZipInfo], size: int, path: Path) -> None:
    """Each member's declared sizes and their sum, from the directory alone (nothing read)."""
    if len(infos) > MAX_MEMBERS:
        raise _refuse(f"{len(infos)} members, at most {MAX_MEMBERS} expected", path)
    largest = MAX_ARRAY_BYTES + 12 + MAX_NPY_HEADER_BYTES
    total = 0
    for info in infos:
        name = info.filename
        if not name.endswith(".npy"):
            raise _refuse(f"member {name!r} is not a numpy array", path)
        if info.flag_bits & 0x1:
            raise _refuse(f"member {name!r} is encrypted", path)
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise _refuse(
                f"member {name!r} uses compression method {info.compress_type}, "
                "expected stored or deflated",
                path,
            )
        if info.compress_type == zipfile.ZIP_STORED and info.compress_size != info.file_size:
            raise _refuse(
                f"stored member {name!r} declares {info.file_size:,} bytes but holds "
                f"{info.compress_size:,}",
                path,
            )
        if info.file_size > largest:
            raise DataError(
                f"array {name[:-4]!r} would take {info.file_size / 2**20:.0f} MiB, above the "
                f"limit of {MAX_ARRAY_BYTES // 2**20} MiB per model array",
                path,
            )
        total += info.file_size
    allowed = MAX_INFLATION * size + INFLATION_SLACK
    if total > allowed:
        raise _refuse(
            f"its members declare {total:,} bytes inflated from {size:,} on disk, above "
            f"{MAX_INFLATION}x + {INFLATION_SLACK // 2**20} MiB (posedyn stores large "
            "arrays uncompressed)",
            path,
        )


@dataclass(frozen=True)
class _Member:
    """What a member's ``.npy`` header declares."""

    shape: tuple[int, ...]
    dtype: np.dtype
    nbytes: int


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, path: Path) -> _Member:
    """Shape and dtype of a ``.npy`` member, its header length checked before it is read."""

    def bad(cause: str) -> DataError:
        return DataError(f"array {name!r} has an unreadable header ({cause})", path)

    with zf.open(info) as fh:
        lead = fh.read(10)
        if len(lead) < 10 or lead[:6] != _NPY_MAGIC:
            raise bad("not a .npy array")
        major = lead[6]
        if major == 1:
            (hlen,) = struct.unpack("<H", lead[8:10])
        elif major == 2:
            lead += fh.read(2)
            (hlen,) = struct.unpack("<I", lead[8:12])
        else:
            raise bad(f"npy format version {major}.{lead[7]}, expected 1.0 or 2.0")
        if hlen > MAX_NPY_HEADER_BYTES:
            raise bad(
                f"it declares {hlen:,} bytes, above numpy's limit of {MAX_NPY_HEADER_BYTES:,}"
            )
        text = fh.read(hlen)
    buf = io.BytesIO(lead + text)
    try:
        np.lib.format.read_magic(buf)
        reader = (
            np.lib.format.read_array_header_1_0
            if major == 1
            else np.lib.format.read_array_header_2_0
        )
        shape, _fortran, dtype = reader(buf)
    except (ValueError, SyntaxError, EOFError, OSError, TypeError) as exc:
        cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise bad(cause) from None
    if dtype.hasobject or dtype.kind not in "fiub":
        raise DataError(f"array {name!r} has dtype {dtype}, expected numbers", path)
    shape = tuple(int(d) for d in shape)
    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if nbytes > MAX_ARRAY_BYTES:
        raise DataError(
            f"array {name!r} would take {nbytes / 2**20:.0f} MiB, above the "
            f"limit of {MAX_ARRAY_BYTES // 2**20} MiB per model array",
            path,
        )
    held = info.file_size - len(lead) - hlen
    if nbytes != held:
        raise DataError(
            f"array {name!r} declares shape {shape} of {dtype} ({nbytes:,} bytes) but its "
            f"member holds {held:,} bytes of data: the file is damaged or was edited",
            path,
        )
    return _Member(shape, dtype, nbytes)


def _check_spec(
    name: str,
    member: _Member,
    spec: ArraySpec,
    dims: dict[str, int],
    kind: str,
    path: Path,
) -> None:
    shape, dtype = member.shape, member.dtype
    if spec.dtype == "f" and dtype != np.float64:
        raise DataError(
            f"array {name!r} of a {kind} file has dtype {dtype}, expected float64", path
        )
    if spec.dtype != "f" and dtype.kind not in "iu":
        raise DataError(
            f"array {name!r} of a {kind} file has dtype {dtype}, expected integer", path
        )

    def label(d: int | str | Dim | None) -> str:
        return "*" if d is None else d.name if isinstance(d, Dim) else str(d)

    expected = "(" + ", ".join(label(d) for d in spec.shape) + ")"
    if len(shape) != len(spec.shape):
        raise DataError(
            f"array {name!r} of a {kind} file has shape {shape}, expected {expected}", path
        )
    for got, d in zip(shape, spec.shape, strict=True):
        if isinstance(d, int) and got != d:
            raise DataError(
                f"array {name!r} of a {kind} file has shape {shape}, expected {expected}", path
            )
        if isinstance(d, Dim):
            problem = d.range.problem(got)
            if problem is not None:
                raise DataError(
                    f"array {name!r} of a {kind} file has shape {shape}: {d.name} {problem}",
                    path,
                )
        key = d.name if isinstance(d, Dim) else d
        if isinstance(key, str) and dims.setdefault(key, got) != got:
            raise DataError(
                f"array {name!r} of a {kind} file has shape {shape}, "
                f"expected {expected} with {key} = {dims[key]} as in the other "
                "arrays",
                path,
            )


def _check_values(name: str, a: np.ndarray, spec: ArraySpec | None, path: Path) -> None:
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        flat = np.flatnonzero(~np.isfinite(a.reshape(-1)))
        i = np.unravel_index(int(flat[0]), a.shape) if a.ndim else ()
        v = a.reshape(-1)[flat[0]]
        raise DataError(
            f"array {name!r} has {flat.size} non-finite value(s) (first {v} at "
            f"index {tuple(int(k) for k in i)}): the file is damaged or was "
            "edited; refit the model",
            path,
        )
    rng = None if spec is None else spec.values
    if rng is not None and a.size:
        for v in (float(a.min()), float(a.max())):
            problem = rng.problem(v)
            if problem is not None:
                raise DataError(f"array {name!r} holds a value that {problem}", path)


def load_model(
    path: str | Path,
    kinds: Mapping[str, int | tuple[int, ...]] | Iterable[str],
    layouts: Mapping[str, Mapping[str, ArraySpec]] | None = None,
) -> ModelFile:
    """Load a model file and check its kind, version and arrays.

    Nothing is inflated before it is bounded: the archive's directory, each member's
    declared size and their sum against the file's size on disk, each ``.npy`` header's
    length, then each array's dtype, shape and size (against its member's size and the
    kind's layout) are checked before any array's data is read. Every float array must be
    finite (and within its spec's ``values`` range).

    Parameters
    ----------
    path : path-like
        The model file.
    kinds : mapping of kind to the version (or tuple of versions) read, or iterable of kinds
        What the caller accepts (an iterable: any version).
    layouts : mapping of kind to {array name: ArraySpec}, optional
        The arrays each kind declares: an array not declared is refused, a required one
        must be present, and each must match its spec. Without a layout for the kind any
        numeric arrays are accepted (still size-limited and checked finite).

    Raises
    ------
    DataError
        If the file is missing, not a posedyn model, of another kind or version, holds an
        unknown, missing, misshapen, oversized or non-finite array.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError("no such file", path)
    try:
        size = path.stat().st_size
        if not zipfile.is_zipfile(path):
            raise DataError("not a posedyn model file (not an .npz archive)", path)
        _check_directory(path, size)
        with zipfile.ZipFile(path) as zf:
            return _load_from_zip(zf, size, path, kinds, layouts)
    except (
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        ValueError,
        OSError,
        EOFError,
        UnicodeDecodeError,
        NotImplementedError,
        RuntimeError,
        struct.error,
    ) as exc:
        cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"not a posedyn model file ({cause})", path) from None


def _read_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> dict[str, Any]:
    """The JSON header, bounded before it is read."""
    member = _member_header(zf, info, _HEADER, path)
    if member.dtype != np.uint8 or len(member.shape) != 1 or member.nbytes > MAX_HEADER_BYTES:
        raise DataError(
            f"not a posedyn model file (header is {member.dtype} {member.shape}, expected "
            f"at most {MAX_HEADER_BYTES} bytes of JSON)",
            path,
        )
    with zf.open(info) as fh:
        raw = np.lib.format.read_array(fh, allow_pickle=False)
    try:
        header = json.loads(raw.tobytes().decode())
    except (json.JSONDecodeError, RecursionError):
        raise DataError("not a posedyn model file (header is not JSON)", path) from None
    if not isinstance(header, dict) or not isinstance(header.get("meta", {}), dict):
        raise DataError(
            "not a posedyn model file (header is not a JSON object with a 'meta' object)", path
        )
    return header


def _load_from_zip(
    zf: zipfile.ZipFile,
    size: int,
    path: Path,
    kinds: Mapping[str, int | tuple[int, ...]] | Iterable[str],
    layouts: Mapping[str, Mapping[str, ArraySpec]] | None,
) -> ModelFile:
    infos = zf.infolist()
    _check_members(infos, size, path)
    members = {info.filename[: -len(".npy")]: info for info in infos}
    if _HEADER not in members:
        raise DataError("not a posedyn model file (no header)", path)
    header = _read_header(zf, members[_HEADER], path)
    schema = str(header.get("schema", ""))
    kind, _, version = schema.partition("/")
    if not version.isdigit():
        raise DataError(f"model schema is {schema!r}, expected '<kind>/<version>'", path)
    wanted = dict(kinds) if isinstance(kinds, Mapping) else {k: None for k in kinds}
    if kind not in wanted:
        raise DataError(
            f"model kind is {kind!r}, expected {' or '.join(repr(k) for k in wanted)}", path
        )
    readable = wanted[kind]
    if isinstance(readable, int):
        readable = (readable,)
    if readable is not None and int(version) not in readable:
        raise DataError(
            f"model {kind!r} has schema version {version}, this posedyn reads version "
            f"{' or '.join(str(v) for v in readable)}: refit the model",
            path,
        )
    layout = None if layouts is None else layouts.get(kind)
    names = [n for n in members if n != _HEADER]
    if layout is not None:
        unknown = sorted(set(names) - set(layout))
        if unknown:
            raise DataError(
                f"unknown array {unknown[0]!r} in a {kind} file (a {kind} holds "
                f"{', '.join(layout)})",
                path,
            )
    dims: dict[str, int] = {}
    total = 0
    for name in names:
        member = _member_header(zf, members[name], name, path)
        total += member.nbytes
        if total > MAX_MODEL_BYTES:
            raise DataError(
                f"the arrays would take more than {MAX_MODEL_BYTES // 2**20} MiB, "
                "the limit for a model file",
                path,
            )
        if layout is not None:
            _check_spec(name, member, layout[name], dims, kind, path)
    if layout is not None:
        missing = [n for n, spec in layout.items() if spec.required and n not in members]
        if missing:
            raise DataError(f"{kind} file lacks array(s) {', '.join(missing)}", path)
    arrays = {}
    for name in names:
        with zf.open(members[name]) as fh:
            arrays[name] = np.lib.format.read_array(fh, allow_pickle=False)
        _check_values(name, arrays[name], None if layout is None else layout[name], path)
    return ModelFile(kind=kind, version=int(version), arrays=arrays, meta=header.get("meta", {}))
