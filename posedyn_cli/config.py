"""Pipeline configuration files (TOML) with strict validation.

A pipeline file is a TOML document whose tables are read into frozen dataclasses by
:func:`section`. Every key is checked: an unknown key, a missing required key or a value of
the wrong type is a :class:`~posedyn_cli.errors.ConfigError` that names the file and the
dotted key. Modules that own a part of the pipeline define the dataclass for it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from posedyn_cli.errors import ConfigError
from posedyn_cli.ranges import range_of

T = TypeVar("T")

#: The top-level tables a pipeline file may hold (``None``: any sub-table names, e.g. the
#: scenarios; a tuple: these sub-tables only). A misspelt table would otherwise be ignored
#: and its section silently read with defaults (or reported missing).
KNOWN_TABLES: dict[str, tuple[str, ...] | None] = {
    "mold": None,
    "normals": None,
    "cell": None,
    "operator": None,
    "stroke": None,
    "demo2": None,
    "reproduce": None,
    "control": ("admittance_a", "admittance_b", "admittance_c", "interaction"),
    "supervisor": None,
    "scenarios": None,
    "metrics": None,
    "realism": None,
    "fit": None,
}


@dataclasses.dataclass(frozen=True)
class PipelineFile:
    """A parsed pipeline file: its path, directory (for relative paths) and raw tables."""

    path: Path
    data: dict[str, Any]

    @property
    def base_dir(self) -> Path:
        """Directory that relative paths in the file are resolved against."""
        return self.path.parent

    def resolve(self, relative: str) -> Path:
        """Resolve a path written in the file relative to the file's directory."""
        p = Path(relative)
        return p if p.is_absolute() else (self.base_dir / p)

    def table(self, dotted: str, required: bool = True) -> dict[str, Any]:
        """Return the table at ``dotted`` (e.g. ``"control.admittance_a"``)."""
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                if required:
                    raise ConfigError(f"missing table [{dotted}]", self.path)
                return {}
            node = node[part]
        if not isinstance(node, dict):
            raise ConfigError(f"[{dotted}] must be a table", self.path)
        return node


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file posedyn reads as configuration (a pipeline, a column map).

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for the message of a missing one (``"pipeline file"``).

    Raises
    ------
    ConfigError
        One line naming the file: missing, unreadable, not UTF-8 or not valid TOML.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no such {what}", path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", path) from None
    except UnicodeDecodeError:
        raise ConfigError("not a TOML text file (not valid UTF-8)", path) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", path) from None


def load_pipeline(path: str | Path) -> PipelineFile:
    """Parse a pipeline TOML file.

    Raises
    ------
    ConfigError
        If the file is missing or is not valid TOML.
    """
    path = Path(path)
    data = read_toml(path, "pipeline file")
    _check_tables(data, path)
    return PipelineFile(path=path, data=data)


def _check_tables(data: dict[str, Any], path: Path) -> None:
    """Refuse a top-level key (or a ``[control.*]`` table) that no stage reads."""
    for name in data:
        if name not in KNOWN_TABLES:
            raise ConfigError(
                f"unknown table [{name}] (known tables: {', '.join(sorted(KNOWN_TABLES))})", path
            )
        subs = KNOWN_TABLES[name]
        if subs is not None and isinstance(data[name], dict):
            for sub in data[name]:
                if sub not in subs:
                    raise ConfigError(
                        f"unknown table [{name}.{sub}] (known: "
                        f"{', '.join(f'{name}.{s}' for s in subs)})",
                        path,
                    )


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, where: str, path: Path) -> Any:
    rng = range_of(tp)
    if rng is not None:
        try:
            out = _coerce(value, typing.get_args(tp)[0], where, path)
        except ConfigError as exc:
            # NaN, ±inf or a wrong type: the message names the range as an outlier's does
            inner = str(exc).removeprefix(f"{path}: ")
            raise ConfigError(f"{inner}; expected {rng.expected()}", path) from None
        items = enumerate(out) if isinstance(out, tuple | list) else [(None, out)]
        for i, v in items:
            if v is None:
                continue
            msg = rng.problem(v)
            if msg is not None:
                key = where if i is None else f"{where}[{i}]"
                raise ConfigError(f"{key} {msg}", path)
        return out
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for a in args:
            if a is type(None):
                if value is None:
                    return None
                continue
            try:
                return _coerce(value, a, where, path)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0] if errors else ConfigError(f"{where}: invalid value", path)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table", path)
        return _build(tp, value, where, path)
    if origin in (list, tuple):
        if not isinstance(value, list):
            raise ConfigError(f"{where} must be an array", path)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where} must have {len(args)} elements", path)
            return tuple(
                _coerce(v, a, f"{where}[{i}]", path)
                for i, (v, a) in enumerate(zip(value, args, strict=True))
            )
        item = args[0] if args else Any
        out = [_coerce(v, item, f"{where}[{i}]", path) for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table", path)
        vt = args[1] if len(args) == 2 else Any
        return {k: _coerce(v, vt, f"{where}.{k}", path) for k, v in value.items()}
    if tp is Any:
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} must be a number, got {value!r}", path)
        if not math.isfinite(value):
            # TOML spells them nan/inf; no key means "off" by inf (optional ones use None)
            raise ConfigError(f"{where} must be a finite number, got {value!r}", path)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}", path)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}", path)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}", path)
        return value
    raise TypeError(f"unsupported config type {_type_name(tp)} at {where}")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    # resolving the string annotations is most of a table's read time: once per class
    return typing.get_type_hints(cls, include_extras=True)


def _build(cls: type[T], table: dict[str, Any], where: str, path: Path) -> T:
    hints = _hints(typing.cast(Any, cls))  # a class is hashable; mypy sees type[T] as not
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown key {where}.{unknown[0]} (known keys: {', '.join(sorted(known))})", path
        )
    kwargs = {}
    for name, f in known.items():
        key = f"{where}.{name}"
        if name in table:
            kwargs[name] = _coerce(table[name], hints[name], key, path)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing key {key}", path)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{where}]: {exc}", path) from None


def section(pipeline: PipelineFile, dotted: str, cls: type[T], required: bool = True) -> T:
    """Read the table at ``dotted`` into dataclass ``cls``, checking every key.

    A dataclass may raise ``ValueError`` from ``__post_init__`` to reject a value; the
    message is reported with the file and the table name.
    """
    return _build(cls, pipeline.table(dotted, required=required), dotted, pipeline.path)
