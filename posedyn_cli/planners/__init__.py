"""The planners' registry: every way of planning behind one surface.

A :class:`~posedyn_cli.planners.method.PlannerMethod` says how to fit a model from a demo
(``fit(demo, settings) -> model``), which model files it runs and how to read one
(``load``), and how to build the run's :class:`~posedyn_cli.interfaces.planner.Planner`
(``planner(model, demo, options)``), whose ``step`` is the common interface. The built-in
methods are ``ds`` (the pose DS, one stroke or many), ``dmp`` (both variants) and
``offline`` (the demo played back); :func:`register` adds another (a test adds a toy
planner this way and reproduces with it). The command line's ``--planner`` and
``--method`` choices, ``reproduce`` and ``plan`` go through here: no other module compares
planner names.

The built-in methods are imported on first use, so importing this package (and ``posedyn
--help``) stays cheap.
"""

from __future__ import annotations

from importlib import import_module

from posedyn_cli.errors import ConfigError
from posedyn_cli.planners.method import NothingToPrepare, PlannerMethod, RunOptions

__all__ = [
    "NothingToPrepare",
    "PlannerMethod",
    "RunOptions",
    "fitting_names",
    "for_model_kind",
    "get",
    "names",
    "register",
    "unregister",
]

#: The built-in methods: name → (module, object, whether ``fit`` writes a model for it).
#: Listed here so that the names are known without importing the learners (``--help``).
_BUILT_IN = {
    "ds": ("posedyn_cli.planners.ds", "DS", True),
    "dmp": ("posedyn_cli.planners.dmp", "DMP", True),
    "offline": ("posedyn_cli.planners.offline", "OFFLINE", False),
}
_LOADED: dict[str, PlannerMethod] = {}
_ADDED: dict[str, PlannerMethod] = {}


def _method(name: str) -> PlannerMethod:
    if name in _ADDED:
        return _ADDED[name]
    if name not in _LOADED:
        module, attr, _ = _BUILT_IN[name]
        _LOADED[name] = getattr(import_module(module), attr)
    return _LOADED[name]


def register(method: PlannerMethod) -> PlannerMethod:
    """Add a planning method under ``method.name`` (ValueError if the name is taken)."""
    if method.name in _BUILT_IN or method.name in _ADDED:
        raise ValueError(f"a planner named {method.name!r} is registered already")
    _ADDED[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a method added by :func:`register` (the built-in ones stay)."""
    if name in _BUILT_IN:
        raise ValueError(f"{name!r} is built in")
    _ADDED.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered planner names, built-in first."""
    return (*_BUILT_IN, *_ADDED)


def fitting_names() -> tuple[str, ...]:
    """The names of the methods ``fit`` writes a model file for (``--method``)."""
    added = tuple(n for n, m in _ADDED.items() if m.model_kinds)
    return (*(n for n, (_, _, fits) in _BUILT_IN.items() if fits), *added)


def get(name: str, option: str = "--planner") -> PlannerMethod:
    """The method named ``name`` (ConfigError naming ``option`` and the choices)."""
    if name not in _BUILT_IN and name not in _ADDED:
        raise ConfigError(f"{option} must be one of {', '.join(names())}, got {name!r}")
    return _method(name)


def for_model_kind(kind: str) -> PlannerMethod:
    """The method that runs model files of ``kind`` (ConfigError if none does)."""
    for name in names():
        method = _method(name)
        if kind in method.model_kinds:
            return method
    raise ConfigError(f"no planner runs a {kind} model file")
