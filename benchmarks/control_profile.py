"""Where the time of one reproduction goes: the control loop profiled, part by part.

Runs the DS on the nominal scenario of the shipped demo 2 (``--control-period``, default
the UR's 0.002 s) once to warm up, then once under cProfile, and prints each part's share
of the control loop (``run_episode``): the cell (IK, physics, contacts, sensor readings),
the planner step, the motion controllers (admittance C / A, speed caps, integration), the
supervisor rules, the sensing (wrenches about the tip), the non-finite checks, the
logging, and the rest of the loop body. Also prints the real-time factor of an unprofiled
run (median of ``--runs``) and the wall time of one control period it implies. cProfile
adds its own overhead per Python call, so the shares, not the profiled times, are the
figures; the "≈ µs per period" column spreads the unprofiled period's time by the shares
(a guide: parts made of many small Python calls are inflated more than compiled ones).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/control_profile.py [--model M]
[--control-period 0.002] [--runs 3]`` (without ``--model`` it fits the DS to demo 2).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO2 = ROOT / "datasets" / "demos" / "layup-demo2.parquet"
PIPELINE = ROOT / "pipelines" / "layup.toml"

#: Part of the loop -> (file suffix, functions) whose time, called from the loop, it is.
PARTS = {
    "cell: IK + physics + contacts + readings": ("sim/cell.py", ("command", "read")),
    "planner step": ("pose_ds.py", ("step",)),
    "motion controllers (contact, interaction)": ("control/motion.py", ("command",)),
    "supervisor rules": ("control/supervisor.py", ("update",)),
    "sensing: the tip wrenches": (
        "control/sensing.py",
        ("tip_wrenches", "operator_wrench", "contact_wrench", "inner_wrench"),
    ),
    "non-finite checks": (
        "control/episode.py",
        ("_non_finite", "_non_finite_step", "_non_finite_command"),
    ),
    "desired force lookup": ("learning/pose_ds.py", ("desired_force",)),
    "logging: episode row": ("control/episode.py", ("append", "append_row")),
    "logging: arm poses (hook)": ("stages/reproduce_run.py", ("hook",)),
}


def _cumulative(stats: pstats.Stats, suffix: str, names: tuple[str, ...]) -> float:
    """Cumulative time of the named functions in files ending with ``suffix``, counting
    only their calls made by ``run_episode`` itself (so that a helper called through
    another part is not counted twice)."""
    total = 0.0
    for (path, _, func), (_, _, _, _, callers) in stats.stats.items():  # type: ignore[attr-defined]
        if func not in names or not path.replace("\\", "/").endswith(suffix):
            continue
        for (caller_path, _, caller), (_, _, _, ct) in callers.items():
            if caller == "run_episode" and caller_path.endswith("episode.py"):
                total += ct
    return total


def _loop_time(stats: pstats.Stats) -> float:
    for (path, _, func), (_, _, _, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        if func == "run_episode" and path.replace("\\", "/").endswith("control/episode.py"):
            return float(ct)
    raise RuntimeError("run_episode was not profiled")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None)
    parser.add_argument("--control-period", type=float, default=0.002)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    from posedyn_cli.stages.reproduce_run import RunRequest, simulate

    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            model = Path(tmp) / "model-ds.npz"
            subprocess.run(
                [sys.executable, "-m", "posedyn_cli", "fit", str(DEMO2), "-o", str(model)],
                check=True,
                capture_output=True,
            )
        request = RunRequest(PIPELINE, DEMO2, model, "ds", "nominal", 0, False, args.control_period)
        rtfs = []
        for _ in range(max(1, args.runs)):
            outcome = simulate(request)
            rtfs.append(outcome.metrics["duration_s"] / outcome.wall_time)
        profiler = cProfile.Profile()
        profiler.enable()
        simulate(request)
        profiler.disable()
    stats = pstats.Stats(profiler)
    loop = _loop_time(stats)
    rtf = statistics.median(rtfs)
    period_us = 1e6 * args.control_period / rtf
    print(
        f"DS, nominal, control period {args.control_period} s: "
        f"{rtf:.1f}x real time (median of {len(rtfs)} runs), {period_us:.0f} µs per period\n"
    )
    print("| part of the control loop | share | ≈ µs per period |")
    print("|---|---:|---:|")
    named = 0.0
    for label, (suffix, names) in PARTS.items():
        t = _cumulative(stats, suffix, names)
        named += t
        print(f"| {label} | {100 * t / loop:.0f} % | {period_us * t / loop:.0f} |")
    rest = (loop - named) / loop
    label = "rest of the loop body (copies, branches)"
    print(f"| {label} | {100 * rest:.0f} % | {period_us * rest:.0f} |")


if __name__ == "__main__":
    main()
