"""Killed ``reproduce --repeats`` runs: exit codes, no temporaries, no orphan workers.

A real ``posedyn`` process runs six repeats of the offline planner on the whole shipped
demo 2 at the UR command rate, many seconds of work, so that it is still running when the
signal comes however loaded the machine is; the signal is sent once its temporary directory
and both pool workers exist. The runs that must complete use the first 3 s of the demo.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from posedyn_cli.cli import cli
from posedyn_cli.io.trajectory import read_trajectory, write_trajectory

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
DEADLINE = 120.0  # s; only a hung process hits it

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads /proc, worker death via prctl"
)


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    src = read_trajectory(REPO / "datasets" / "demos" / "layup-demo2.parquet")
    path = tmp_path_factory.mktemp("signals") / "demo.parquet"
    write_trajectory(
        path,
        src.data[src.data["t"] <= 3.0],
        kind="demo",
        meta=src.meta,
        wrench_frame=src.wrench_frame,
    )
    return path


def _args(demo: Path, out: Path, *extra: str) -> list[str]:
    return [
        "reproduce",
        "--pipeline",
        str(PIPELINE),
        "--demo",
        str(demo),
        "--planner",
        "offline",
        "--scenario",
        "nominal",
        "--no-progress",
        "-o",
        str(out),
        *extra,
    ]


def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _temporaries(parent: Path) -> list[str]:
    """posedyn's staging directories and output locks in ``parent``."""
    return sorted(
        p.name
        for p in parent.iterdir()
        if p.name.startswith(".") and (p.name.endswith((".tmp", ".posedyn-lock")))
    )


def _start_long_run(out: Path) -> tuple[subprocess.Popen, list[int]]:
    """Start 6 long repeats on 2 workers; return once the workers run, with their pids."""
    demo = REPO / "datasets" / "demos" / "layup-demo2.parquet"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "posedyn_cli",
            *_args(demo, out, "--repeats", "6", "--jobs", "2", "--control-period", "0.002"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=out.parent,
    )
    end = time.monotonic() + DEADLINE
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        kids = _children(proc.pid)
        if len(kids) == 2 and any(f".posedyn-{proc.pid}-" in n for n in _temporaries(out.parent)):
            return proc, kids
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run did not start its workers")


def _wait_gone(pids: list[int]) -> list[int]:
    end = time.monotonic() + DEADLINE
    while time.monotonic() < end and any(_running(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if _running(p)]


def _tree(path: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="module")
def good_run(demo: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("good") / "reps"
    res = CliRunner().invoke(cli, _args(demo, out, "--repeats", "2", "--jobs", "2"))
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
def test_an_interrupted_run_keeps_the_previous_one_and_leaves_nothing(
    demo: Path, good_run: Path, tmp_path: Path, sig: int, code: int, word: str
) -> None:
    out = tmp_path / "reps"
    shutil.copytree(good_run, out)
    before = _tree(out)
    proc, workers = _start_long_run(out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=DEADLINE)
    assert proc.returncode == code, err
    assert err.strip().splitlines() == [f"posedyn: {word}"]
    assert _wait_gone(workers) == []
    assert _temporaries(tmp_path) == []
    assert _tree(out) == before


def test_a_killed_run_leaves_no_worker_and_the_rerun_cleans_up(demo: Path, tmp_path: Path) -> None:
    out = tmp_path / "reps"
    proc, workers = _start_long_run(out)
    proc.kill()
    proc.communicate(timeout=DEADLINE)
    assert proc.returncode == -signal.SIGKILL
    assert _wait_gone(workers) == []  # the workers die with their parent
    stale = [n for n in _temporaries(tmp_path) if n.endswith(".tmp")]
    assert stale and all(n.startswith(f".posedyn-{proc.pid}-") for n in stale)
    assert not out.exists()
    # another process's live staging directory beside the output is not touched
    live = tmp_path / f".posedyn-{os.getppid()}-abcdefgh.tmp"
    live.mkdir()
    marker = {"posedyn_staging": 1, "pid": os.getppid(), "token": "abcdefgh", "target": "reps"}
    (live / ".posedyn-staging").write_text(json.dumps(marker))
    res = CliRunner().invoke(cli, _args(demo, out, "--repeats", "2", "--jobs", "2"))
    assert res.exit_code == 0, res.output
    assert _temporaries(tmp_path) == [live.name]
    assert sorted(p.name for p in out.iterdir()) == [
        ".posedyn-output",
        "rep-00",
        "rep-01",
        "repeats.json",
    ]


def test_an_error_after_a_signal_counts_as_interrupted(monkeypatch, tmp_path) -> None:
    # numba turns a KeyboardInterrupt raised inside a kernel into a SystemError
    import posedyn_cli.cli as cli_module
    from posedyn_cli.stages import fit as fit_stage  # the command imports run_fit from here

    def fit_interrupted(*args, **kwargs):
        cli_module._received.append(signal.SIGINT)
        raise SystemError("<numba dispatcher> returned a result with an exception set")

    monkeypatch.setattr(cli_module, "_received", [])
    monkeypatch.setattr(fit_stage, "run_fit", fit_interrupted)
    out = tmp_path / "model.npz"
    res = CliRunner().invoke(
        cli, ["fit", str(REPO / "datasets" / "demos" / "layup-demo2.parquet"), "-o", str(out)]
    )
    assert res.exit_code == 130
    assert res.stderr.strip().splitlines() == ["posedyn: interrupted"] and not out.exists()
