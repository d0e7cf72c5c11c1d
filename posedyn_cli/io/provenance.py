"""Which code and which environment made a file.

Run directories record both in ``metrics.json``: ``code_sha256``, a content hash of the
installed posedyn package, so that a golden check can refuse runs left over from other code
(a stale artefact must never pass for a fresh one); and ``environment``, the versions of
the libraries the numbers depend on, the BLAS kernel and the CPU, so that a check whose
environment differs from the golden file's says so before its first failure.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import platform
from pathlib import Path
from typing import Any

_PACKAGE_DIR = Path(__file__).resolve().parents[1]


@functools.lru_cache(maxsize=1)
def package_sha256() -> str:
    """Hex SHA-256 over the relative paths and bytes of the package's ``.py`` files.

    Computed once per process. Caches, compiled files and anything but Python sources are
    left out, so the hash changes exactly when the code does.
    """
    h = hashlib.sha256()
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        rel = path.relative_to(_PACKAGE_DIR).as_posix()
        h.update(rel.encode() + b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


#: The distributions whose versions decide a run's numbers, by the key they are recorded
#: under (``metrics.json`` ``environment``, a golden file's ``[meta.environment]``).
ENVIRONMENT_PACKAGES = {
    "numpy": "numpy",
    "scipy": "scipy",
    "mujoco": "mujoco",
    "numba": "numba",
    "llvmlite": "llvmlite",
    "pandas": "pandas",
    "pyarrow": "pyarrow",
    "movement_primitives": "movement-primitives",
}


@functools.lru_cache(maxsize=1)
def environment() -> dict[str, str]:
    """What, besides the code, a run's numbers depend on: versions, BLAS kernel and CPU.

    Keys: ``python``, the :data:`ENVIRONMENT_PACKAGES` (``"not installed"`` when absent),
    ``openblas`` (version and the kernel it picked for this CPU, as threadpoolctl reports
    it, for NumPy's and SciPy's), ``cpu`` (the model name of the first processor in
    ``/proc/cpuinfo``, else :func:`platform.processor`), ``machine`` and ``numba_cpu`` (the
    CPU numba compiles for:
    ``NUMBA_CPU_NAME`` when set, else the host's name as LLVM sees it). Computed once per
    process.
    """
    env = {"python": platform.python_version()}
    for key, dist in ENVIRONMENT_PACKAGES.items():
        try:
            env[key] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            env[key] = "not installed"
    env["openblas"] = _openblas()
    env["cpu"] = _cpu_model()
    env["machine"] = platform.machine()
    env["numba_cpu"] = _numba_cpu()
    return env


def environment_differences(
    reference: dict[str, Any], current: dict[str, Any], label: str = "recorded"
) -> list[str]:
    """``"key a (<label> b)"`` for every key whose value differs between two environments.

    ``a`` is the value in ``current``, ``b`` the one in ``reference``; a key present in only
    one of them shows ``"unrecorded"`` on the other side.
    """
    out = []
    for key in list(reference) + [k for k in current if k not in reference]:
        a, b = current.get(key, "unrecorded"), reference.get(key, "unrecorded")
        if a != b:
            out.append(f"{key} {a} ({label} {b})")
    return out


def _openblas() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover - a dependency; an old environment may lack it
        return "unknown (threadpoolctl not installed)"
    # NumPy and SciPy each bundle one, and threadpoolctl sees only the loaded ones: load
    # both, so that the record does not depend on what the command happened to import
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    libs = {
        f"{i.get('version')} {i.get('architecture')}"
        for i in threadpool_info()
        if i.get("internal_api") == "openblas"
    }
    return " + ".join(sorted(libs)) if libs else "none"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _numba_cpu() -> str:
    name = os.environ.get("NUMBA_CPU_NAME")
    if name:
        return name
    try:
        import llvmlite.binding as llvm
    except ImportError:  # pragma: no cover
        return "unknown"
    return f"host ({llvm.get_host_cpu_name()})"
