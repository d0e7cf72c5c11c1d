"""Reapply known one-line bugs ("mutants") one at a time and check that the tests catch each.

Every mutant is a realistic one-line bug in the package: ``(file, exact old text, new text,
description, tests)``. For each, the script copies the repository's files (``git ls-files``,
tracked and untracked-not-ignored) to a temporary tree once, replaces the old text (which must
occur exactly once) in the copy, runs ``pytest -x`` on the mutant's test files there with
``PYTHONPATH`` pointing at the copy, restores the file and checks that it is byte-identical
to the original again. The working tree itself is never modified.

numba caches compiled kernels on disk, keyed by the source file of the kernel only: a kernel
that calls a mutated kernel of another file would load stale code. Mutants in a file with
numba kernels therefore run with an empty ``NUMBA_CACHE_DIR`` of their own (a cold compile);
the others share one cache in the temporary tree.

Usage::

    python scripts/known_mutants.py            # all mutants, table, exit 1 if any survives
    python scripts/known_mutants.py --list     # the mutants, without running anything
    python scripts/known_mutants.py -k gate    # only mutants whose id contains "gate"
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: Seconds a mutant's test run may take; a run that hangs counts as killed (timeout).
TIMEOUT = 600.0


@dataclass(frozen=True)
class Mutant:
    """One known bug: ``old`` (exactly once in ``file``) replaced by ``new``."""

    id: str
    file: str
    old: str
    new: str
    description: str
    tests: tuple[str, ...]


ADM = ("tests/test_admittance.py",)
TRAJ = ("tests/test_trajectory_checks.py", "tests/test_io_trajectory.py")
ATOMIC = ("tests/test_atomic.py", "tests/test_atomic_cleanup.py")
DS = ("tests/test_ds_step.py", "tests/test_pose_ds.py")
METRICS = ("tests/test_metrics.py",)
CELL = ("tests/test_sim_cell.py",)
SUPERVISOR = ("tests/test_supervisor.py",)

MUTANTS: tuple[Mutant, ...] = (
    Mutant(
        "admittance-b-damping-sign",
        "posedyn_cli/control/admittance.py",
        "(float(force) - p.damping * self.velocity)",
        "(float(force) + p.damping * self.velocity)",
        "admittance B: damping -b·v becomes +b·v",
        ADM,
    ),
    Mutant(
        "admittance-b-mass",
        "posedyn_cli/control/admittance.py",
        "- p.damping * self.velocity) / p.mass",
        "- p.damping * self.velocity) * p.mass",
        "admittance B: divides by the mass -> multiplies",
        ADM,
    ),
    Mutant(
        "admittance-a-damping-sign",
        "posedyn_cli/control/admittance.py",
        "vi + dt * (fi - bi * vi) / mi",
        "vi + dt * (fi + bi * vi) / mi",
        "admittance A: damping -B·v becomes +B·v",
        ADM + SUPERVISOR,
    ),
    Mutant(
        "cell-contact-moment",
        "posedyn_cli/sim/cell_jit.py",
        "        tout0 += r1 * f2 - r2 * f1\n        tout1 += r2 * f0 - r0 * f2\n"
        "        tout2 += r0 * f1 - r1 * f0\n",
        "        tout0 += r2 * f1 - r1 * f2\n        tout1 += r0 * f2 - r2 * f0\n"
        "        tout2 += r1 * f0 - r0 * f1\n",
        "sensor model: contact moment r×f -> f×r",
        CELL,
    ),
    Mutant(
        "cell-contact-force-sign",
        "posedyn_cli/sim/cell_jit.py",
        "sign = -1.0 if geom1[i] == tip else 1.0",
        "sign = 1.0 if geom1[i] == tip else -1.0",
        "contact force: geom1/geom2 reversal sign swapped",
        CELL,
    ),
    Mutant(
        "trajectory-extra-columns-unchecked",
        "posedyn_cli/io/trajectory.py",
        "    for c in numeric_check:\n",
        "    for c in needed:\n",
        "reader: only the pose columns checked (NaN in fz reaches fit)",
        TRAJ,
    ),
    Mutant(
        "trajectory-quat-tolerance",
        "posedyn_cli/io/trajectory.py",
        "QUAT_NORM_TOLERANCE = 1e-3",
        "QUAT_NORM_TOLERANCE = 1e-2",
        "reader: quaternion-norm tolerance 1e-3 -> 1e-2",
        TRAJ,
    ),
    Mutant(
        "trajectory-repeated-time",
        "posedyn_cli/io/trajectory.py",
        "if np.any(dt <= 0):",
        "if np.any(dt < 0):",
        "reader: repeated time stamps accepted",
        TRAJ,
    ),
    Mutant(
        "trajectory-no-continuity",
        "posedyn_cli/io/trajectory.py",
        "q = make_continuous(q / norms[:, None])",
        "q = q / norms[:, None]",
        "reader: quaternions not made hemisphere-continuous",
        TRAJ,
    ),
    Mutant(
        "atomic-path-temp-left",
        "posedyn_cli/io/atomic.py",
        "            os.replace(tmp_path, target)\n"
        "    finally:\n        shutil.rmtree(staging, ignore_errors=True)\n",
        "            os.replace(tmp_path, target)\n    finally:\n        pass\n",
        "atomic_path: staging directory not removed on a failed write",
        ATOMIC,
    ),
    Mutant(
        "atomic-directory-temp-left",
        "posedyn_cli/io/atomic.py",
        "                raise\n    finally:\n        shutil.rmtree(staging, ignore_errors=True)\n",
        "                raise\n    finally:\n        pass\n",
        "staged_directory: staging directory not removed on a failed write",
        ATOMIC,
    ),
    Mutant(
        "staging-marker-ignored",
        "posedyn_cli/io/atomic.py",
        '        if doc is None or _pid_alive(int(doc["pid"])):\n            continue\n',
        '        if doc is not None and _pid_alive(int(doc["pid"])):\n            continue\n',
        "clean_stale: removes unmarked lookalike directories",
        ATOMIC,
    ),
    Mutant(
        "ds-gate-exponent",
        "posedyn_cli/learning/pose_ds_step.py",
        "(ww / (gate * gate)) ** 2",
        "(ww / (gate * gate))",
        "resume gate: (d/d0)^4 -> (d/d0)^2",
        DS,
    ),
    Mutant(
        "ds-orientation-gain",
        "posedyn_cli/learning/pose_ds_step.py",
        "f = math.exp(beta * dt)",
        "f = math.exp(0.5 * beta * dt)",
        "latent orientation DS: exp(beta dt) -> exp(beta dt / 2)",
        DS,
    ),
    Mutant(
        "ds-return-rate",
        "posedyn_cli/learning/pose_ds_step.py",
        "wr = ratio**p_ratio",
        "wr = ratio",
        "latent position DS: off-line part not a times faster",
        DS,
    ),
    Mutant(
        "ds-latent-speed",
        "posedyn_cli/learning/pose_ds.py",
        'n_div = n - 1 if model.settings.gamma1_divisor == "N-1" else n',
        "n_div = n",
        "latent speed v0: (N-1) dt -> N dt in the project's form",
        DS,
    ),
    Mutant(
        "diffeo-first-map-not-inverted",
        "posedyn_cli/learning/diffeo.py",
        "for j in range(rhos.shape[0] - 1, -1, -1):",
        "for j in range(rhos.shape[0] - 1, 0, -1):",
        "diffeomorphism inverse: the first map never inverted",
        ("tests/test_diffeo.py",),
    ),
    Mutant(
        "metrics-polyline-candidates",
        "posedyn_cli/metrics.py",
        "np.clip(np.concatenate([idx - 1, idx], axis=1), 0, n - 2)",
        "np.clip(idx, 0, n - 2)",
        "path projection: segments [i-1, i] -> i of the nearest samples",
        METRICS,
    ),
    Mutant(
        "metrics-rmse-is-mean",
        "posedyn_cli/metrics.py",
        '"position_rmse_m": _rms(pos_err[execute])',
        '"position_rmse_m": float(np.mean(pos_err[execute]))',
        "run metrics: position RMSE -> mean",
        METRICS,
    ),
    Mutant(
        "metrics-settle-window",
        "posedyn_cli/metrics.py",
        "_max(np.abs(ferr[settled]))",
        "_max(np.abs(ferr[execute]))",
        "run metrics: max force error counts the settle window",
        METRICS,
    ),
    Mutant(
        "supervisor-contact-abs",
        "posedyn_cli/control/supervisor.py",
        "if self.subtask == REACH and abs(float(fc[2])) >= p.contact_force:",
        "if self.subtask == REACH and float(fc[2]) >= p.contact_force:",
        "supervisor: contact rule on f_z without abs",
        SUPERVISOR,
    ),
    Mutant(
        "supervisor-release-swapped",
        "posedyn_cli/control/supervisor.py",
        "if not (fx < p.release_force_x and fy < p.release_force_y):",
        "if not (fx < p.release_force_y and fy < p.release_force_x):",
        "supervisor: release thresholds x/y swapped",
        SUPERVISOR,
    ),
)


def repo_files(repo: Path) -> list[str]:
    """Tracked and untracked-not-ignored files of the repository (what a mutant run sees)."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=repo,
        check=True,
        capture_output=True,
    ).stdout
    return [f for f in out.decode().split("\0") if f and (repo / f).is_file()]


def copy_tree(repo: Path, dest: Path) -> None:
    """Copy the repository's files to ``dest``, times kept (numba keys its cache on them)."""
    for f in repo_files(repo):
        target = dest / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(repo / f, target)


def apply(text: str, m: Mutant) -> str:
    """The file text with the mutant applied; raises if ``m.old`` is not there exactly once."""
    n = text.count(m.old)
    if n != 1:
        raise SystemExit(
            f"known_mutants: {m.id}: the old text occurs {n} times in {m.file}, "
            f"expected exactly once: {m.old!r}"
        )
    return text.replace(m.old, m.new)


def check_mutants(repo: Path, mutants: tuple[Mutant, ...]) -> None:
    """Fail loudly before running anything if a mutant no longer applies."""
    ids = [m.id for m in mutants]
    if len(set(ids)) != len(ids):
        raise SystemExit("known_mutants: duplicate mutant ids")
    for m in mutants:
        apply((repo / m.file).read_text(), m)
        for t in m.tests:
            if not (repo / t).is_file():
                raise SystemExit(f"known_mutants: {m.id}: no test file {t}")


def _env(tree: Path, cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (
        os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else ""
    )
    env["NUMBA_CACHE_DIR"] = str(cache)
    env["OPENBLAS_NUM_THREADS"] = "1"
    env["OMP_NUM_THREADS"] = "1"
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def check_import_origin(tree: Path, cache: Path) -> None:
    """Make sure ``import posedyn_cli`` in a mutant run loads the copy, not the worktree."""
    out = subprocess.run(
        [sys.executable, "-c", "import posedyn_cli; print(posedyn_cli.__file__)"],
        cwd=tree,
        env=_env(tree, cache),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    if not Path(out).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(
            f"known_mutants: posedyn_cli imports from {out}, not from the copy in {tree}"
        )


def run_tests(
    tree: Path, tests: tuple[str, ...], cache: Path, write_bytecode: bool = True
) -> tuple[bool, str, float]:
    """Run pytest on ``tests`` in ``tree``: (passed, first failure or reason, seconds).

    Mutant runs write no bytecode: Python validates a ``.pyc`` by its source's mtime in
    whole seconds and its size, which two same-size mutants written within a second share.
    """
    env = _env(tree, cache)
    if not write_bytecode:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-rf", "-p", "no:cacheprovider", *tests]
    tic = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=TIMEOUT
        )
    except subprocess.TimeoutExpired:
        return False, f"timeout after {TIMEOUT:g} s", time.perf_counter() - tic
    seconds = time.perf_counter() - tic
    if proc.returncode == 0:
        return True, "", seconds
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, flags=re.M)
    if failed:
        return False, failed[0], seconds
    tail = (proc.stdout + proc.stderr).strip().splitlines()
    return False, f"pytest exit {proc.returncode}: {tail[-1] if tail else ''}", seconds


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    """Run the mutants; print one row each; exit status 1 if any survives."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", dest="select", default="", help="only mutants whose id contains this")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument(
        "--no-baseline",
        action="store_true",
        help="skip the check that the tests pass without a mutant",
    )
    args = ap.parse_args(argv)
    check_mutants(REPO, MUTANTS)
    mutants = tuple(m for m in MUTANTS if args.select in m.id)
    if not mutants:
        raise SystemExit(f"known_mutants: no mutant id contains {args.select!r}")
    if args.list:
        for m in mutants:
            print(f"{m.id:36s} {m.file:38s} {m.description}")
        return 0
    with tempfile.TemporaryDirectory(prefix="posedyn-mutants-") as tmp:
        tree = Path(tmp) / "tree"
        shared_cache = Path(tmp) / "numba-cache"
        copy_tree(REPO, tree)
        check_import_origin(tree, shared_cache)
        if not args.no_baseline:
            tests = tuple(dict.fromkeys(t for m in mutants for t in m.tests))
            ok, why, sec = run_tests(tree, tests, shared_cache)
            if not ok:
                print(
                    f"known_mutants: the tests fail without a mutant ({why}); nothing to measure",
                    file=sys.stderr,
                )
                return 2
            print(f"baseline: {len(tests)} test files pass without a mutant ({sec:.1f} s)")
        rows = []
        for i, m in enumerate(mutants, 1):
            path = tree / m.file
            original = path.read_bytes()
            stat = path.stat()
            text = original.decode()
            jitted = "njit" in text
            cache = Path(tmp) / f"numba-cache-{m.id}" if jitted else shared_cache
            try:
                path.write_text(apply(text, m))
                survived, why, sec = run_tests(tree, m.tests, cache, write_bytecode=False)
            finally:
                path.write_bytes(original)
                os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
                if jitted:
                    shutil.rmtree(cache, ignore_errors=True)
            if _sha(path) != _sha(REPO / m.file):
                raise SystemExit(f"known_mutants: {m.file} not restored after {m.id}")
            status = "SURVIVED" if survived else "killed"
            rows.append((m, status, why, sec))
            print(
                f"[{i:2d}/{len(mutants)}] {status:8s} {m.id:36s} {sec:5.1f} s  "
                f"{why if not survived else m.description}",
                flush=True,
            )
    # the worktree itself was never touched
    dirty = subprocess.run(
        ["git", "diff", "--quiet", "--", *{m.file for m in mutants}], cwd=REPO
    ).returncode
    if dirty:
        print(
            "known_mutants: note: the worktree has uncommitted changes in mutated files "
            "(made before this run; the run works on a copy)",
            file=sys.stderr,
        )
    killed = sum(1 for _, s, _, _ in rows if s == "killed")
    print()
    print("| # | mutant | file | bug | result | caught by |")
    print("|---|---|---|---|---|---|")
    for i, (m, status, why, _) in enumerate(rows, 1):
        print(
            f"| {i} | {m.id} | {m.file.removeprefix('posedyn_cli/')} | {m.description} | "
            f"{status} | {why.split('::')[-1] if why else '-'} |"
        )
    print()
    print(f"{killed}/{len(rows)} mutants killed")
    return 0 if killed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
