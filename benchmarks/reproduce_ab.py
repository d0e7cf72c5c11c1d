"""Real-time factor of reproductions, this checkout against another revision, interleaved.

Runs ``simulate`` (the whole control loop: planner, controllers, supervisor, cell, logging)
on the shipped demo 2 for each planner and control period, in fresh processes, alternating
between this checkout and ``--against REV`` (exported with ``git archive`` into a temporary
directory) round after round, so that both see the same machine load. Each process runs
one warm-up reproduction, then ``--runs`` timed ones; a figure is the median over the
rounds of each process's median. The real-time factor is simulated time over the wall
time of the control loop (``RunOutcome.wall_time``: the compile and set-up excluded).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/reproduce_ab.py [--against 9ec0d16]
        [--periods 0.002 0.02] [--planners ds dmp offline] [--scenario nominal]
        [--rounds 3] [--runs 3]

Both trees reproduce with the same model files (fitted once by this checkout), the same
pipeline (``pipelines/layup.toml``) and the same seeds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO2 = ROOT / "datasets" / "demos" / "layup-demo2.parquet"

#: Run inside each measuring process: prints {"planner period": median RTF}.
_MEASURE = """
import json, statistics, sys
from pathlib import Path
from posedyn_cli.stages.reproduce_run import RunRequest, simulate
args = json.loads(sys.argv[1])
out = {}
for planner in args["planners"]:
    for period in args["periods"]:
        model = args["models"].get(planner)
        req = RunRequest(Path(args["pipeline"]), Path(args["demo"]),
                         None if model is None else Path(model), planner, args["scenario"],
                         0, False, period)
        simulate(req)  # warm-up: caches, JIT loads
        rtf = []
        for _ in range(args["runs"]):
            o = simulate(req)
            rtf.append(o.metrics["duration_s"] / o.wall_time)
        out[f"{planner} {period}"] = statistics.median(rtf)
print(json.dumps(out))
"""


def export_revision(rev: str, dest: Path) -> Path:
    """``git archive`` of ``rev`` unpacked into ``dest``; returns the tree's root."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")
    return dest


def measure(tree: Path, args: dict) -> dict[str, float]:
    """One measuring process on ``tree``'s package; its medians by ``"planner period"``."""
    env = {"PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    res = subprocess.run(
        [sys.executable, "-c", _MEASURE, json.dumps(args)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=None, help="git revision to compare with")
    ap.add_argument("--periods", type=float, nargs="+", default=[0.002, 0.02])
    ap.add_argument("--planners", nargs="+", default=["ds", "dmp", "offline"])
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="posedyn-ab-") as tmp_name:
        tmp = Path(tmp_name)
        models: dict[str, str] = {}
        for planner, extra in (("ds", []), ("dmp", ["--dmp-variant", "joint7"])):
            if planner in a.planners:
                path = tmp / f"model-{planner}.npz"
                cmd = [sys.executable, "-m", "posedyn_cli", "fit", str(DEMO2), "--method"]
                subprocess.run([*cmd, planner, *extra, "-o", str(path)], check=True)
                models[planner] = str(path)
        trees = {"this checkout": ROOT}
        if a.against:
            trees[a.against] = export_revision(a.against, tmp / "against")
        args = {
            "planners": a.planners,
            "periods": a.periods,
            "scenario": a.scenario,
            "runs": a.runs,
            "models": models,
            "pipeline": str(ROOT / "pipelines" / "layup.toml"),
            "demo": str(DEMO2),
        }
        results: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for _ in range(max(1, a.rounds)):
            for name, tree in trees.items():
                results[name].append(measure(tree, args))
    names = list(trees)
    print(
        f"{a.scenario}, demo 2, {a.rounds} rounds x {a.runs} runs; real-time factor, "
        "median of the rounds' medians"
    )
    print("| planner | period (s) | " + " | ".join(names) + (" | ratio |" if a.against else " |"))
    print("|---|---:|" + "---:|" * (len(names) + (1 if a.against else 0)))
    for planner in a.planners:
        for period in a.periods:
            key = f"{planner} {period}"
            med = [statistics.median(r[key] for r in results[n]) for n in names]
            cells = " | ".join(f"{m:.1f}×" for m in med)
            ratio = f" | {med[0] / med[1]:.2f} |" if a.against else " |"
            print(f"| {planner} | {period:g} | {cells}{ratio}")


if __name__ == "__main__":
    main()
