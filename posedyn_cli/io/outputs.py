"""Output ownership: what a command may write, checked before it computes anything.

One rule for every command that writes:

- A **file** output (``-o``, ``--csv``, ``--write-golden``, …) must not be a directory, must
  be writable, must not be one of the command's inputs and must not lie inside an input
  directory or inside a directory another posedyn command made (a run, a sweep, …).
  Paths are compared resolved, symlinks followed.
- A **directory** output (``reproduce -o``, ``sweep -o``, ``figures -o``) is written only
  into a new path, an empty directory, or a directory posedyn made for an output of an
  accepted kind: proved by its ownership marker (:mod:`posedyn_cli.io.markers`), and only
  when it holds nothing but what it was written with. It must not be a symlink, the
  current directory or one of its parents, nor be, hold or lie inside an input, nor lie
  inside another posedyn output.
- While a command writes an output it holds the output's **lock** (:func:`claim_output`):
  a second posedyn process writing the same output fails at once with a clear message,
  so no result is silently discarded.
- A command that fails removes the directories it created for its outputs
  (:func:`claim_output`), so it leaves nothing behind.

Refusals are :class:`~posedyn_cli.errors.DataError` (exit 1) for what is on disk and
:class:`~posedyn_cli.errors.ConfigError` (exit 2) for an output that names an input or
the current directory.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import inspect
import json
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import ParamSpec, TypeVar

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.atomic import check_writable_target, clean_stale
from posedyn_cli.io.markers import OUTPUT_MARKER, read_output_marker
from posedyn_cli.io.run_dir import METRICS_FILE, METRICS_SCHEMA

REPEATS_FILE = "repeats.json"
_NOUNS = {
    "run": "run directory",
    "repeats": "run directory",
    "sweep": "sweep directory",
    "figures": "figures directory",
}
#: The suffix of an output's lock file, ``.<name>.posedyn-lock`` beside the output.
LOCK_SUFFIX = ".posedyn-lock"

Inputs = Iterable[str | Path | None]
P = ParamSpec("P")
R = TypeVar("R")


def _real(path: str | Path) -> Path:
    return Path(os.path.realpath(path))


def _is_within(path: Path, directory: Path) -> bool:
    return path == directory or directory in path.parents


def enclosing_output(path: str | Path) -> Path | None:
    """The nearest directory above ``path`` (resolved) that is a posedyn output, or None."""
    real = _real(path)
    for parent in real.parents:
        if read_output_marker(parent) is not None:
            return parent
    return None


def _entries(path: Path) -> list[str]:
    return sorted(os.listdir(path))


def _marked_entries_ok(path: Path, kinds: tuple[str, ...]) -> bool:
    """Whether ``path`` is a posedyn output of one of ``kinds`` holding only its own files."""
    if not path.is_dir() or path.is_symlink():
        return False
    marker = read_output_marker(path)
    if marker is None or marker.kind not in kinds:
        return False
    if marker.files is None:
        return True
    return set(_entries(path)) <= {*marker.files, OUTPUT_MARKER}


def _metrics_schema(path: Path) -> str | None:
    try:
        doc = json.loads((path / METRICS_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return doc.get("schema") if isinstance(doc, dict) else None


def is_run_dir(path: str | Path) -> bool:
    """Whether ``path`` is a run directory posedyn wrote (its marker) and nothing was added."""
    path = Path(path)
    return (
        _marked_entries_ok(path, ("run",))
        and (path / METRICS_FILE).is_file()
        and _metrics_schema(path) == METRICS_SCHEMA
    )


def _repeats_doc(path: Path) -> dict | None:
    try:
        doc = json.loads((path / REPEATS_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("runs"), list):
        return None
    return doc


def is_repeats_dir(path: str | Path) -> bool:
    """Whether ``path`` is a repeats directory posedyn wrote: its marker, ``repeats.json``
    and the run directories it lists, nothing added."""
    path = Path(path)
    if not _marked_entries_ok(path, ("repeats",)):
        return False
    doc = _repeats_doc(path)
    if doc is None:
        return False
    runs = {str(r) for r in doc["runs"]}
    extra = set(_entries(path)) - {REPEATS_FILE, OUTPUT_MARKER}
    return extra <= runs and all(is_run_dir(path / r) for r in extra)


def output_dir_state(path: str | Path, kinds: tuple[str, ...] = ("run", "repeats")) -> str | None:
    """``"new"``, ``"empty"`` or the kind of posedyn output at ``path``; None for anything else.

    Parameters
    ----------
    path : path-like
        The directory.
    kinds : tuple of str
        The output kinds that count (:data:`posedyn_cli.io.markers.OUTPUT_KINDS`).
    """
    path = Path(path)
    if not os.path.lexists(path):
        return "new"
    if not path.is_dir() or path.is_symlink():
        return None
    if not _entries(path):
        return "empty"
    if "run" in kinds and is_run_dir(path):
        return "run"
    if "repeats" in kinds and is_repeats_dir(path):
        return "repeats"
    others = tuple(k for k in kinds if k not in ("run", "repeats"))
    if others and _marked_entries_ok(path, others):
        marker = read_output_marker(path)
        return None if marker is None else marker.kind
    return None


def holds_aborted_run(path: str | Path) -> bool:
    """Whether the run or repeats directory at ``path`` holds a run marked aborted."""
    path = Path(path)
    state = output_dir_state(path)
    dirs = (
        [path]
        if state == "run"
        else (
            [path / str(r) for r in (_repeats_doc(path) or {}).get("runs", [])]
            if state == "repeats"
            else []
        )
    )
    for d in dirs:
        try:
            doc = json.loads((d / METRICS_FILE).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(doc, dict) and doc.get("aborted"):
            return True
    return False


def _check_not_inside_output(output: Path, option: str, owned: Path | None) -> None:
    outer = enclosing_output(output)
    if outer is not None and (owned is None or outer != _real(owned)):
        marker = read_output_marker(outer)
        kind = marker.kind if marker else "output"
        raise DataError(
            f"{option} {output}: lies inside {outer}, a posedyn {kind} directory; writing "
            "there would make it foreign: give a path outside it"
        )


def check_output_file(
    output: str | Path,
    inputs: Inputs = (),
    option: str = "-o",
    owned: str | Path | None = None,
) -> Path:
    """Refuse a file output that is a directory, cannot be written, or is or lies in an input.

    Parameters
    ----------
    output : path-like
        The file the command will write.
    inputs : iterable of path-like or None
        The command's input files and directories (None entries are skipped).
    option : str
        The option that names the output, for the message.
    owned : path-like, optional
        A posedyn output directory the caller itself is writing (a sweep writes its
        summary into its own directory): the output may lie inside it.

    Raises
    ------
    ConfigError
        If ``output`` is one of ``inputs`` or lies inside an input directory.
    DataError
        If ``output`` is a directory, cannot be written, or lies inside another posedyn
        output directory.
    """
    output = Path(output)
    real = _real(output)
    owned_real = None if owned is None else _real(owned)
    given = [(p, _real(p)) for p in inputs if p is not None]
    for p, rp in given:
        if real == rp:
            raise ConfigError(
                f"{option} {output}: is the input {p} of this command; give another path"
            )
    for p, rp in given:
        if rp.is_dir() and _is_within(real, rp) and rp != owned_real:
            raise ConfigError(
                f"{option} {output}: lies inside the input directory {p} of this command; give "
                "another path"
            )
    check_writable_target(output)
    _check_not_inside_output(output, option, None if owned is None else Path(owned))
    return output


def check_output_dir(
    output: str | Path,
    kinds: tuple[str, ...],
    inputs: Inputs = (),
    option: str = "-o",
    what: str = "posedyn reproduce",
) -> str:
    """Refuse a directory output that would destroy or change something posedyn did not write.

    Parameters
    ----------
    output : path-like
        The directory the command will (re)place.
    kinds : tuple of str
        The output kinds it may replace (e.g. ``("run", "repeats")``).
    inputs : iterable of path-like or None
        The command's input files and directories (None entries are skipped).
    option : str
        The option that names the output, for the message.
    what : str
        The command that writes such directories, for the message.

    Returns
    -------
    str
        :func:`output_dir_state` of ``output``: ``"new"``, ``"empty"`` or the kind.

    Raises
    ------
    ConfigError
        If ``output`` is the current directory or one of its parents, or is, holds or lies
        in an input.
    DataError
        If ``output`` is a file, a symlink, a directory with other content, lies inside
        another posedyn output, or cannot be written.
    """
    output = Path(output)
    if output.is_symlink():
        raise DataError(f"{option} {output}: is a symbolic link; give the directory itself")
    real = _real(output)
    cwd = _real(Path.cwd())
    if _is_within(cwd, real):
        raise ConfigError(
            f"{option} {output}: is the current directory or one of its "
            "parents; give a directory of its own"
        )
    for p in inputs:
        if p is None:
            continue
        rp = _real(p)
        relation = (
            "is"
            if rp == real
            else "holds"
            if real in rp.parents
            else "lies inside"
            if rp in real.parents
            else None
        )
        if relation is not None:
            raise ConfigError(
                f"{option} {output}: {relation} the input {p}; give another output directory"
            )
    _check_not_inside_output(output, option, None)
    state = output_dir_state(output, kinds)
    if state is None:
        if not output.is_dir():
            raise DataError(f"{option} {output}: exists and is not a directory; not replaced")
        names = _entries(output)
        marker = read_output_marker(output)
        noun = _NOUNS.get(kinds[0], "output directory")
        if marker is not None and marker.kind in kinds and marker.files is not None:
            names = sorted(set(names) - {*marker.files, OUTPUT_MARKER})
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        if marker is None and _metrics_schema(output) == METRICS_SCHEMA:
            # a hint only: ownership is never granted by what the directory holds
            why = (
                f"a {noun} of an older posedyn, without the .posedyn-output marker that "
                "proves ownership now (remove it to let posedyn write there)"
            )
        elif marker is None:
            why = f"not a posedyn {noun} (no .posedyn-output marker; it holds {shown})"
        elif marker.kind not in kinds:
            why = f"not a posedyn {noun} but a posedyn {marker.kind} directory"
        else:
            why = f"a posedyn {noun} to which other files were added ({shown})"
        raise DataError(
            f"{option} {output}: {why}; not replaced: give a new or empty directory, or one "
            f"that {what} wrote"
        )
    parent = output.parent
    while not parent.exists() and parent.parent != parent:
        parent = parent.parent
    if not parent.is_dir():
        raise DataError(f"cannot write here: {parent} is not a directory", output)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DataError(f"cannot write here: directory {parent} is not writable", output)
    return state


def check_output_run_dir(output: str | Path, inputs: Inputs = (), option: str = "-o") -> str:
    """:func:`check_output_dir` for a run or repeats directory (``reproduce -o``)."""
    return check_output_dir(output, ("run", "repeats"), inputs, option)


def _lock_path(output: Path) -> Path:
    return output.parent / f".{output.name}{LOCK_SUFFIX}"


@contextlib.contextmanager
def output_lock(output: str | Path, option: str = "-o") -> Iterator[None]:
    """Hold the lock of ``output`` while the block runs.

    The lock is ``flock`` on ``.<name>.posedyn-lock`` beside the output, a file holding
    ``{"posedyn_lock": 1, "pid": ...}``; it is removed when the block ends. The kernel
    drops the lock of a killed process, so a stale lock file is simply taken over.

    Raises
    ------
    DataError
        If another process holds the lock, or a file of that name that is not a posedyn
        lock is in the way.
    """
    output = Path(output)
    path = _lock_path(output)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except OSError as exc:  # a symlink or a directory of that name, no permission
            raise DataError(
                f"{option} {output}: cannot take its lock {path} "
                f"({exc.strerror or type(exc).__name__}); not touched: remove it or give "
                "another output"
            ) from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                holder = _lock_holder(fd)
                raise DataError(
                    f"{option} {output}: another posedyn process{holder} is writing it; wait "
                    "for it to finish or give another output"
                ) from None
            # the file may have been removed (and recreated) by the holder that just left
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            content = os.pread(fd, 4096, 0)
            if content and _lock_holder(fd) == "":
                raise DataError(
                    f"{option} {output}: {path} is in the way and is not a posedyn lock; "
                    "not touched: remove it or give another output"
                )
            doc = json.dumps({"posedyn_lock": 1, "pid": os.getpid()}).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, doc + b"\n", 0)
        except BaseException:
            os.close(fd)
            raise
        break
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)


def _lock_holder(fd: int) -> str:
    """`` (pid N)`` of a posedyn lock file's holder; ``""`` when it is not a posedyn lock."""
    try:
        doc = json.loads(os.pread(fd, 4096, 0).decode())
    except (UnicodeDecodeError, json.JSONDecodeError, OSError):
        return ""
    if isinstance(doc, dict) and doc.get("posedyn_lock") == 1 and isinstance(doc.get("pid"), int):
        return f" (pid {doc['pid']})"
    return ""


@contextlib.contextmanager
def claim_output(output: str | Path, option: str = "-o") -> Iterator[Path]:
    """Lock ``output`` for this command; on failure remove the directories made for it.

    The missing directories above ``output`` are created (the lock lives beside it). When
    the block raises, those of them that are still empty are removed again, and the stale
    staging directories of the output are cleaned, so a failed command leaves nothing.
    Checks of the output itself (:func:`check_output_file`, :func:`check_output_dir`) are
    the caller's, inside the block, so that they run under the lock.
    """
    output = Path(output)
    created: list[Path] = []
    parent = output.parent
    while not parent.exists() and parent.parent != parent:
        created.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise DataError(f"cannot write here: {parent} is not a directory", output)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DataError(f"cannot write here: directory {parent} is not writable", output)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        with output_lock(output, option):
            yield output
    except BaseException:
        clean_stale(output)
        for d in created:  # deepest first
            with contextlib.suppress(OSError):
                d.rmdir()
        raise


def writes_outputs(
    *params: str, options: Mapping[str, str] | None = None
) -> Callable[[Callable[P, R]], Callable[P, R]]:
    """Decorate a stage function so that it runs holding :func:`claim_output` of its outputs.

    Parameters
    ----------
    *params : str
        Names of the function's parameters that hold output paths (None values are
        skipped).
    options : mapping of str to str, optional
        The command-line option of each parameter, for the messages (default ``-o``).
    """
    names = dict(options or {})

    def wrap(fn: Callable[P, R]) -> Callable[P, R]:
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def run(*args: P.args, **kwargs: P.kwargs) -> R:
            bound = sig.bind_partial(*args, **kwargs)
            with contextlib.ExitStack() as stack:
                for name in params:
                    path = bound.arguments.get(name, sig.parameters[name].default)
                    if path is None or path is inspect.Parameter.empty:
                        continue
                    stack.enter_context(claim_output(Path(path), names.get(name, "-o")))
                return fn(*args, **kwargs)

        return run

    return wrap
