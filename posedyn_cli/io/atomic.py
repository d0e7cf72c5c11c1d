"""Atomic file and directory writes: write into a marked staging directory, then rename.

Every write stages its result in a directory beside the target named
``.posedyn-<pid>-<token>.tmp`` (``token``: 8 random characters) that holds a marker file,
``.posedyn-staging``, naming that pid, token and the target. A result is renamed out of it
onto the target, and the staging directory removed. While a directory is being swapped the
old one waits inside the staging directory too (``.old``).

The temporaries a killed process left behind (SIGKILL runs no clean-up) are found by
:func:`clean_stale`: only directories whose name *and* marker both say they are posedyn's
staging of a process that no longer runs, so no file of the user can match. Every atomic
write calls it first.

The renames that put a result in place run as a critical section: a signal handler that
calls :func:`defer_if_critical` (the ``posedyn`` command's does) has its exception raised
only once the renames are done, so an interrupt never leaves the target missing.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from posedyn_cli.errors import DataError

#: The marker file inside every staging directory.
STAGING_MARKER = ".posedyn-staging"
_STAGING_RE = re.compile(r"\.posedyn-(\d+)-([a-z0-9_]{8})\.tmp")
_OLD = ".old"

_critical_depth = 0
_deferred: BaseException | None = None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def defer_if_critical(exc: BaseException) -> bool:
    """Hold ``exc`` back while a rename is running; True if it was held back.

    For signal handlers: ``if not defer_if_critical(KeyboardInterrupt()): raise ...``.
    The held-back exception is raised when the critical section ends.
    """
    global _deferred
    if _critical_depth == 0:
        return False
    if _deferred is None:
        _deferred = exc
    return True


@contextlib.contextmanager
def _critical() -> Iterator[None]:
    global _critical_depth, _deferred
    _critical_depth += 1
    try:
        yield
    finally:
        _critical_depth -= 1
    if _critical_depth == 0 and _deferred is not None:
        exc, _deferred = _deferred, None
        raise exc


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def staging_marker(path: Path) -> dict | None:
    """The marker of posedyn's staging directory ``path``; None if it is not one.

    A staging directory is a real directory (not a symlink) named
    ``.posedyn-<pid>-<token>.tmp`` holding a ``.posedyn-staging`` file whose JSON names the
    same pid and token.
    """
    m = _STAGING_RE.fullmatch(path.name)
    if m is None or path.is_symlink() or not path.is_dir():
        return None
    marker = path / STAGING_MARKER
    try:
        if marker.is_symlink() or not marker.is_file() or marker.stat().st_size > 4096:
            return None
        doc = json.loads(marker.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if (
        not isinstance(doc, dict)
        or doc.get("posedyn_staging") != 1
        or doc.get("pid") != int(m.group(1))
        or doc.get("token") != m.group(2)
        or not isinstance(doc.get("target"), str)
    ):
        return None
    return doc


def _new_staging(parent: Path, target: str) -> Path:
    staging = Path(tempfile.mkdtemp(prefix=f".posedyn-{os.getpid()}-", suffix=".tmp", dir=parent))
    token = _STAGING_RE.fullmatch(staging.name)
    if token is None:  # tempfile's random part is 8 characters of [a-z0-9_]
        staging.rmdir()
        raise RuntimeError(f"unexpected temporary name {staging.name}")
    doc = {"posedyn_staging": 1, "pid": os.getpid(), "token": token.group(2), "target": target}
    (staging / STAGING_MARKER).write_text(json.dumps(doc) + "\n")
    return staging


def clean_stale(target: str | Path) -> list[Path]:
    """Remove the staging directories that dead posedyn processes left beside ``target``.

    Only entries of ``target``'s directory that :func:`staging_marker` recognises, whose
    process no longer runs, are touched. An old directory that was moved aside while its
    target was missing (the process died between the two renames of a swap) is moved
    back instead of removed.

    Returns
    -------
    list of Path
        The staging directories removed.
    """
    parent = Path(target).parent
    if not parent.is_dir():
        return []
    done = []
    with os.scandir(parent) as entries:
        names = [e.name for e in entries if _STAGING_RE.fullmatch(e.name)]
    for name in names:
        path = parent / name
        doc = staging_marker(path)
        if doc is None or _pid_alive(int(doc["pid"])):
            continue
        name_ok = "/" not in doc["target"] and doc["target"] not in ("", ".", "..")
        old, dest = path / _OLD, parent / doc["target"]
        if name_ok and old.is_dir() and not old.is_symlink() and not os.path.lexists(dest):
            os.replace(old, dest)
        _remove(path)
        done.append(path)
    return done


def check_writable_target(target: Path) -> None:
    """Refuse a target that is a directory or whose directory cannot be written.

    Raises
    ------
    DataError
        One line naming the path and the problem.
    """
    if target.is_dir():
        raise DataError("is a directory; expected a file path to write", target)
    parent = target.parent
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise DataError(f"cannot write here: {parent} is not a directory", target)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DataError(f"cannot write here: directory {parent} is not writable", target)


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path for ``target``; rename it onto ``target`` on success.

    The temporary path has ``target``'s name, inside a marked staging directory beside it
    (see the module docstring). On any exception the staging directory is removed and
    ``target`` is left untouched.

    Raises
    ------
    DataError
        If ``target`` is a directory or its directory cannot be written.
    """
    target = Path(target)
    check_writable_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(target)
    staging = _new_staging(target.parent, target.name)
    tmp_path = staging / target.name
    try:
        yield tmp_path  # the writer creates it, with the mode an ordinary open() gives
        with _critical():
            os.replace(tmp_path, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


class StagedDirectory:
    """A temporary directory beside its target (see :func:`staged_directory`).

    Attributes
    ----------
    path : Path
        The temporary directory to fill.
    target : Path
        Where it goes on success; may be changed before the block ends (to a sibling of
        the original target, so that the rename stays on one file system).
    """

    def __init__(self, path: Path, target: Path) -> None:
        self.path = path
        self.target = target


@contextlib.contextmanager
def staged_directory(
    target: str | Path, finish: Callable[[Path], None] | None = None
) -> Iterator[StagedDirectory]:
    """Yield a :class:`StagedDirectory`; on success it replaces its ``target`` whole.

    Parameters
    ----------
    target : path-like
        Where the directory goes.
    finish : callable, optional
        Called with the filled directory just before it is renamed into place (e.g. to
        write its ownership marker, :func:`posedyn_cli.io.outputs.mark_output`).

    Notes
    -----
    An existing target directory is moved aside, the new one renamed into place and the
    old one removed; on failure the target is left as it was and the staging directory
    is removed.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(target)
    staging = _new_staging(target.parent, target.name)
    tmp = staging / target.name
    tmp.mkdir()
    staged = StagedDirectory(tmp, target)
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield staged
        dest = staged.target
        if dest.parent.resolve() != target.parent.resolve():
            raise ValueError(f"staged directory retargeted off its directory: {dest}")
        if finish is not None:
            finish(tmp)
        if dest != target:
            clean_stale(dest)
            _retarget(staging, dest.name)
        old = staging / _OLD if os.path.lexists(dest) else None
        with _critical():
            if old is not None:
                os.replace(dest, old)
            try:
                os.replace(tmp, dest)
            except BaseException:
                if old is not None:  # the second rename failed: put the old one back
                    os.replace(old, dest)
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _retarget(staging: Path, name: str) -> None:
    marker = staging / STAGING_MARKER
    doc = json.loads(marker.read_text())
    doc["target"] = name
    marker.write_text(json.dumps(doc) + "\n")


@contextlib.contextmanager
def atomic_directory(
    target: str | Path, finish: Callable[[Path], None] | None = None
) -> Iterator[Path]:
    """Yield a temporary directory beside ``target``; it replaces ``target`` on success.

    An existing ``target`` directory is replaced whole; on failure it is left as it was and
    the temporary directory is removed. ``finish`` as in :func:`staged_directory`.
    """
    with staged_directory(target, finish) as staged:
        yield staged.path
