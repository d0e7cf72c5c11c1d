"""Run mutmut group by group on the core modules, each with its own fast unit tests.

mutmut 3 runs, for every mutant, all selected tests that call the mutated function. With
one selection for everything, a mutant of a quaternion helper reruns every DS and DMP test
that happens to rotate something. Here each group of ``[tool.posedyn-mutate.groups]`` in
pyproject.toml gets a working copy under ``build/mutate/<group>/`` (sources, tests, the
data the tests read, and a pyproject.toml whose ``[tool.mutmut]`` table names only that
group's modules and tests), and mutmut runs there. ``scripts/mutation_score.py`` then reads
the results of all groups.

Usage: ``python scripts/mutate.py [GROUP ...] [--keep | --retest-survivors] [--max-children N]
[--only-mutate PATH ...]``. ``--only-mutate`` replaces the modules of the (single) group named,
to measure a documented subset of a group that does not finish in the time at hand.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "mutate"
COPY = ("posedyn_cli", "tests", "datasets", "pipelines")


def _toml_list(values: list[str]) -> str:
    return "[" + ", ".join(json.dumps(v) for v in values) + "]"


def group_pyproject(base: dict, only_mutate: list[str], tests: list[str]) -> str:
    """The pyproject.toml of one group's working copy: its mutmut table and pytest's."""
    mm = dict(base["tool"]["mutmut"])
    lines = ["[tool.mutmut]"]
    lines.append(f"source_paths = {_toml_list(mm['source_paths'])}")
    lines.append(f"only_mutate = {_toml_list(only_mutate)}")
    lines.append(f"also_copy = {_toml_list(mm.get('also_copy', []))}")
    lines.append(f"pytest_add_cli_args = {_toml_list(mm.get('pytest_add_cli_args', []))}")
    lines.append(f"pytest_add_cli_args_test_selection = {_toml_list(tests)}")
    lines.append("")
    lines.append("[tool.pytest.ini_options]")
    for key, value in base["tool"]["pytest"]["ini_options"].items():
        text = _toml_list(value) if isinstance(value, list) else json.dumps(value)
        lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


def prepare(name: str, group: dict, base: dict, keep: bool) -> Path:
    """Lay out ``build/mutate/<name>`` (afresh unless ``keep``) and return it."""
    work = WORK / name
    if work.exists() and not keep:
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".numba_cache")
    for entry in COPY:
        target = work / entry
        if target.exists():
            shutil.rmtree(target)
        # copy2 keeps mtimes, which mutmut compares to know which files changed (--keep)
        shutil.copytree(ROOT / entry, target, ignore=ignore, copy_function=shutil.copy2)
    # test files that do not exist yet are left out; options such as "-k" pass through
    tests = [
        t
        for t in group["tests"]
        if t.startswith("-") or not t.startswith("tests/") or (ROOT / t).exists()
    ]
    (work / "pyproject.toml").write_text(group_pyproject(base, group["only_mutate"], tests))
    return work


def forget_survivors(work: Path) -> int:
    """Mark the surviving and untested mutants of ``work`` as not checked; return how many.

    mutmut keeps a mutant's verdict until its function changes, so after new tests were
    added it would not try them on the survivors; this makes the next run retry those only.
    """
    count = 0
    for meta in (work / "mutants").rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        codes = data["exit_code_by_key"]
        for name, code in codes.items():
            if code in (0, 5, 33):
                codes[name] = None
                count += 1
        meta.write_text(json.dumps(data, indent=4))
    return count


def run_group(work: Path, max_children: int) -> tuple[int, float]:
    """Run mutmut in ``work``; its spinner output goes to ``mutmut.log``. (exit code, s)."""
    mutmut = Path(sys.executable).parent / "mutmut"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    start = time.monotonic()
    with open(work / "mutmut.log", "w") as log:
        code = subprocess.call(
            ["nice", "-n", "10", str(mutmut), "run", "--max-children", str(max_children)],
            cwd=work,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    return code, time.monotonic() - start


def main(argv: list[str] | None = None) -> int:
    """Run the chosen groups (all by default) and record their run times."""
    base = tomllib.loads((ROOT / "pyproject.toml").read_text())
    groups = base["tool"]["posedyn-mutate"]["groups"]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "groups",
        nargs="*",
        metavar="GROUP",
        help=f"groups to run (default all: {', '.join(groups)})",
    )
    parser.add_argument(
        "--keep",
        action="store_true",
        help="keep earlier results; rerun only mutants of changed functions",
    )
    parser.add_argument(
        "--retest-survivors",
        action="store_true",
        help="like --keep, and retry the surviving mutants (after new tests)",
    )
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument(
        "--only-mutate",
        nargs="+",
        metavar="PATH",
        default=None,
        help="mutate only these files (globs) of the one group named",
    )
    args = parser.parse_args(argv)
    unknown = [g for g in args.groups if g not in groups]
    if unknown:
        parser.error(f"unknown group {unknown[0]!r}; expected one of {', '.join(groups)}")
    if args.only_mutate is not None:
        if len(args.groups) != 1:
            parser.error("--only-mutate needs exactly one group")
        name = args.groups[0]
        outside = [
            p
            for p in args.only_mutate
            if not any(p.startswith(m.rstrip("*")) for m in groups[name]["only_mutate"])
        ]
        if outside:
            parser.error(f"--only-mutate {outside[0]!r} is not a module of group {name!r}")
        groups = {name: dict(groups[name], only_mutate=list(args.only_mutate))}
    times_file = WORK / "times.json"
    times = json.loads(times_file.read_text()) if times_file.exists() else {}
    status = 0
    for name in args.groups or list(groups):
        work = prepare(name, groups[name], base, args.keep or args.retest_survivors)
        if args.retest_survivors:
            print(f"mutmut: group {name}: retrying {forget_survivors(work)} survivors", flush=True)
        print(f"mutmut: group {name} ...", flush=True)
        code, seconds = run_group(work, args.max_children)
        key = name if args.only_mutate is None else f"{name} (subset)"
        times[f"{key} (survivors retried)" if args.retest_survivors else key] = round(seconds, 1)
        print(f"mutmut: group {name} done in {seconds:.0f} s (exit {code})", flush=True)
        if code != 0:
            print(f"mutmut failed in {work}; see {work / 'mutmut.log'}", file=sys.stderr)
            status = 1
        WORK.mkdir(parents=True, exist_ok=True)
        times_file.write_text(json.dumps(times, indent=1) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
