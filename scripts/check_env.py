"""Check that the running environment holds exactly the versions of a lock file.

Run: ``.venv/bin/python scripts/check_env.py [requirements/lock.txt]`` (``make venv`` runs
it after installing). Every ``name==version`` line of the lock whose environment marker
holds here must be installed at that version; anything else is listed, one line a package,
and the exit code is 1. Packages that are installed but not in the lock are listed too
(posedyn itself, installed from the working tree, is the one allowed).
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import re
import sys
from pathlib import Path

from packaging.markers import Marker
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?\s*$")
#: Installed but never in a lock: the project itself.
_OWN = {"posedyn"}


def locked_versions(lock: Path) -> dict[str, str]:
    """The ``name -> version`` pins of a hashed requirements file that apply here.

    Parameters
    ----------
    lock : Path
        A ``pip-compile``/``uv pip compile`` output: ``name==version [; marker] \\`` lines,
        each followed by its ``--hash`` lines.
    """
    pins: dict[str, str] = {}
    for line in lock.read_text().splitlines():
        m = _PIN.match(line)
        if m is None:
            continue
        name, version, marker = m.groups()
        if marker and not Marker(marker).evaluate():
            continue
        pins[canonicalize_name(name)] = version
    return pins


def installed_versions() -> dict[str, str]:
    """``name -> version`` of every distribution importable in this interpreter."""
    return {canonicalize_name(d.metadata["Name"]): d.version for d in md.distributions()}


def differences(lock: Path) -> list[str]:
    """One line per package whose installed version is not the lock's."""
    want, have = locked_versions(lock), installed_versions()
    out = []
    for name, version in sorted(want.items()):
        got = have.get(name)
        if got is None:
            out.append(f"{name}: not installed, the lock has {version}")
        elif got != version:
            out.append(f"{name}: {got} installed, the lock has {version}")
    for name in sorted(set(have) - set(want) - _OWN):
        out.append(f"{name}: {have[name]} installed, not in the lock")
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: 0 when the environment is the lock's, 1 (and the list) if not."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("lock", nargs="?", type=Path, default=ROOT / "requirements" / "lock.txt")
    args = parser.parse_args(argv)
    if not args.lock.is_file():
        print(f"check_env: {args.lock}: no such lock file", file=sys.stderr)
        return 2
    diff = differences(args.lock)
    if diff:
        print(
            f"check_env: this environment ({sys.prefix}) is not the one {args.lock} pins:",
            file=sys.stderr,
        )
        for d in diff:
            print(f"  {d}", file=sys.stderr)
        return 1
    print(f"environment matches {args.lock} ({len(locked_versions(args.lock))} packages)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
