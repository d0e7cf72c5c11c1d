"""Crafted model archives for the bounded-loading tests: header, shape, deflate and member bombs.

Each writes a ``.npz`` (a zip archive) byte by byte, so the sizes a member declares can lie
about what it holds; the deflated payloads are streamed, so a bomb that inflates to gigabytes
takes only its compressed size in memory to build.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_CHUNK = 2**22


@dataclass
class Member:
    """One archive member: its name, the bytes stored, and what its directory entry declares."""

    name: str
    data: bytes
    crc: int
    file_size: int
    method: int  # 0 stored, 8 deflated


def npy_header(shape: tuple[int, ...], descr: str = "<f8", version: int = 1) -> bytes:
    """A ``.npy`` header (magic, version, length, dict) for ``shape``."""
    buf = io.BytesIO()
    d = {"descr": descr, "fortran_order": False, "shape": shape}
    if version == 1:
        np.lib.format.write_array_header_1_0(buf, d)
    else:
        np.lib.format.write_array_header_2_0(buf, d)
    return buf.getvalue()


def npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def header_npy(schema: str = "model-ds/1", meta: dict | None = None) -> bytes:
    text = json.dumps({"schema": schema, "meta": meta or {}}).encode()
    return npy(np.frombuffer(text, dtype=np.uint8))


def stored(name: str, data: bytes, file_size: int | None = None) -> Member:
    return Member(name, data, zlib.crc32(data), len(data) if file_size is None else file_size, 0)


def deflated(name: str, pieces: Iterator[bytes], file_size: int | None = None) -> Member:
    """A deflated member of the concatenated ``pieces`` (streamed; ``file_size`` may lie)."""
    comp = zlib.compressobj(1, zlib.DEFLATED, -15)
    out, crc, n = [], 0, 0
    for p in pieces:
        crc = zlib.crc32(p, crc)
        n += len(p)
        out.append(comp.compress(p))
    out.append(comp.flush())
    return Member(name, b"".join(out), crc, n if file_size is None else file_size, 8)


def repeated(prefix: bytes, fill: int, total: int) -> Iterator[bytes]:
    """``prefix`` then ``fill`` bytes up to ``total`` bytes, in chunks."""
    yield prefix
    left = total - len(prefix)
    block = bytes([fill]) * _CHUNK
    while left > 0:
        yield block[: min(left, _CHUNK)]
        left -= _CHUNK


def write_zip(path: Path, members: list[Member], entries: int | None = None) -> Path:
    """Write ``members`` as a zip64 archive (``entries`` repeats the directory's first entry)."""
    with open(path, "wb") as fh:
        offsets = []
        for m in members:
            offsets.append(fh.tell())
            name = m.name.encode()
            extra = struct.pack("<HHQQ", 1, 16, m.file_size, len(m.data))
            fh.write(
                struct.pack(
                    "<4s5H3L2H",
                    b"PK\x03\x04",
                    45,
                    0,
                    m.method,
                    0,
                    0x21,
                    m.crc,
                    0xFFFFFFFF,
                    0xFFFFFFFF,
                    len(name),
                    len(extra),
                )
            )
            fh.write(name + extra + m.data)
        cd_start = fh.tell()
        records = []
        for m, off in zip(members, offsets, strict=True):
            name = m.name.encode()
            extra = struct.pack("<HHQQQ", 1, 24, m.file_size, len(m.data), off)
            records.append(
                struct.pack(
                    "<4s6H3L5H2L",
                    b"PK\x01\x02",
                    45,
                    45,
                    0,
                    m.method,
                    0,
                    0x21,
                    m.crc,
                    0xFFFFFFFF,
                    0xFFFFFFFF,
                    len(name),
                    len(extra),
                    0,
                    0,
                    0,
                    0,
                    0xFFFFFFFF,
                )
                + name
                + extra
            )
        n = len(records)
        if entries is not None:
            records = records + [records[0]] * (entries - n)
            n = entries
        for r in records:
            fh.write(r)
        cd_size = fh.tell() - cd_start
        eocd64 = fh.tell()
        fh.write(
            struct.pack("<4sQ2H2L4Q", b"PK\x06\x06", 44, 45, 45, 0, 0, n, n, cd_size, cd_start)
        )
        fh.write(struct.pack("<4sLQL", b"PK\x06\x07", 0, eocd64, 1))
        fh.write(
            struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
        )
    return path


def header_bomb(path: Path, declared: int) -> Path:
    """A ``.npy`` version 2.0 header declaring ``declared`` bytes, all of them present (spaces)."""
    lead = b"\x93NUMPY\x02\x00" + struct.pack("<I", declared)
    bomb = deflated("demo_t.npy", repeated(lead, 0x20, len(lead) + declared))
    return write_zip(path, [stored("__header__.npy", header_npy()), bomb])


def shape_bomb(path: Path, shape: tuple[int, ...], claim: bool) -> Path:
    """An array declaring ``shape`` float64 with 8 bytes of data; ``claim``: its member's
    directory entry declares the full size too."""
    head = npy_header(shape)
    data = head + b"\0" * 8
    size = len(head) + int(np.prod(shape)) * 8 if claim else None
    return write_zip(
        path, [stored("__header__.npy", header_npy()), stored("demo_t.npy", data, size)]
    )


def deflate_bomb(path: Path, inflated: int, lie: bool) -> Path:
    """A member inflating to ``inflated`` bytes of zeros behind a 100-float header; ``lie``: its
    directory entry declares only the header's array (928 bytes)."""
    head = npy_header((100,))
    size = len(head) + 800 if lie else None
    bomb = deflated("demo_t.npy", repeated(head, 0, inflated), file_size=size)
    return write_zip(path, [stored("__header__.npy", header_npy()), bomb])


def member_bomb(path: Path, entries: int) -> Path:
    """An archive whose directory lists ``entries`` members (one local member repeated)."""
    return write_zip(path, [stored("__header__.npy", header_npy())], entries=entries)
