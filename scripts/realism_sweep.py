"""One factor at a time: what each error source of the realistic cell costs the DS.

Starting from pipelines/realistic.toml, each variant turns ONE realism factor back to the
ideal cell's (or, for the last row, re-draws the calibration per repeat) and runs the DS
chain (demo 1, normals, demo 2, fit, reproduce nominal with N repeats) in its own build
directory; the table lists completed runs and the mean position / orientation / force
RMSE. The difference of a row to the "all on" row is what that factor costs.

Usage: python scripts/realism_sweep.py [--repeats N] [--build DIR] [-o FILE] [--only NAME]
       [--reuse]
It runs the chain once per row (~1-2 min each on 2 cores); the output is committed as
docs/results/realism-sweep.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "pipelines" / "realistic.toml"

IDEAL_SENSOR = (
    'name = "ideal"\nforce_noise = 0.0\ntorque_noise = 0.0\nforce_bias = 0.0\n'
    "torque_bias = 0.0\nforce_drift = 0.0\ntorque_drift = 0.0\ncutoff_hz = 0.0\n"
    "force_range = 1000.0\ntorque_range = 100.0\n"
)


def _table(text: str, name: str, body: str) -> str:
    """Replace the body of table [name] (up to the next table header)."""
    pat = re.compile(rf"(^\[{re.escape(name)}\]\n)(.*?)(?=^\[)", re.S | re.M)
    assert pat.search(text), name
    return pat.sub(lambda m: m.group(1) + body + "\n", text, count=1)


def variants() -> dict[str, str]:
    """Pipeline texts: name -> TOML."""
    base = BASE.read_text().replace(
        '"../datasets/mold.stl"', json.dumps(str(ROOT / "datasets" / "mold.stl"))
    )
    out = {"all on": base}
    out["servo: no UR model (ideal cell's ramp, no delay)"] = base.replace(
        'mode = "servoj"', 'mode = "ideal"'
    )
    out["servo: no compute delay"] = base.replace("compute_delay = 0.019", "compute_delay = 0.0")
    out["servo: ur_rtde example lookahead 0.1 s / gain 300"] = base.replace(
        "lookahead_time = 0.03", "lookahead_time = 0.1"
    ).replace("gain = 2000.0", "gain = 300.0")
    out["S_in: ideal sensor"] = _table(base, "realism.sensor_in", IDEAL_SENSOR)
    out["S_out: ideal sensor"] = _table(base, "realism.sensor_out", IDEAL_SENSOR)
    out["S_out: UR built-in class too"] = _table(
        base,
        "realism.sensor_out",
        re.search(r"^\[realism\.sensor_in\]\n(.*?)(?=^\[)", base, re.S | re.M).group(1),
    )
    out["calibration: none"] = _table(
        base,
        "realism.calibration",
        "mold_position = 0.0\nmold_rotation_deg = 0.0\ntcp_position = 0.0\nsurface_rms = 0.0\n"
        "surface_wavelength = 0.15\n",
    )
    out["calibration: one draw for demos and runs (vary_calibration = false)"] = base.replace(
        "vary_calibration = true", "vary_calibration = false"
    )
    # the controller-side choices of the realistic cell, one at a time back to the ideal's
    out["control: no DS rate bound (planner_max_rate = 0)"] = base.replace(
        "planner_max_rate = 15.0", "planner_max_rate = 0.0"
    )
    out["control: shared normal axis (eq. 14 as printed)"] = base.replace(
        'planner_input = "force-controlled"', 'planner_input = "measured"'
    )
    out["operator: no touch-off before the run"] = base.replace(
        "touch_off_speed = 0.005", "touch_off_speed = 0.0"
    )
    return out


def run(name: str, text: str, build: Path, repeats: int, reuse: bool = False) -> dict[str, str]:
    d = build / re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")
    d.mkdir(parents=True, exist_ok=True)
    p = d / "pipeline.toml"
    p.write_text(text)
    exe = str(ROOT / ".venv" / "bin" / "posedyn")
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    steps = [
        ["demo-record", "--pipeline", p, "--stage", "1", "--seed", "1", "-o", d / "demo1.parquet"],
        ["normals", d / "demo1.parquet", "--pipeline", p, "-o", d / "reference.parquet"],
        [
            "demo-record",
            "--pipeline",
            p,
            "--stage",
            "2",
            "--seed",
            "1",
            "--reference",
            d / "reference.parquet",
            "-o",
            d / "demo2.parquet",
        ],
        ["fit", d / "demo2.parquet", "--method", "ds", "-o", d / "model-ds.npz"],
        [
            "reproduce",
            "--pipeline",
            p,
            "--demo",
            d / "demo2.parquet",
            "--model",
            d / "model-ds.npz",
            "--planner",
            "ds",
            "--scenario",
            "nominal",
            "--repeats",
            str(repeats),
            "--allow-aborted",
            "--no-progress",
            "-o",
            d / "runs",
        ],
        ["compare", d / "runs", "-o", d / "comparison.md", "--csv", d / "comparison.csv"],
    ]
    if reuse and (d / "comparison.csv").is_file():
        steps = []
    for s in steps:
        r = subprocess.run([exe, *map(str, s)], env=env, capture_output=True, text=True)
        if r.returncode != 0:
            return {"error": (r.stderr.strip().splitlines() or ["?"])[-1]}
    import csv

    with (d / "comparison.csv").open() as fh:
        return next(csv.DictReader(fh))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--build", type=Path, default=ROOT / "build" / "realism-sweep")
    ap.add_argument("-o", "--output", type=Path)
    ap.add_argument("--only")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="tabulate a row from its build directory if it has been run already",
    )
    a = ap.parse_args(argv)
    lines = [
        f"DS nominal, {a.repeats} repeats per row (seeds 0-{a.repeats - 1}), "
        "pipelines/realistic.toml with one factor changed.\n",
        "| variant | completed | pos mm | ori deg | force N | coverage % |",
        "|---|---|---|---|---|---|",
    ]
    for name, text in variants().items():
        if a.only and a.only not in name:
            continue
        r = run(name, text, a.build, a.repeats, a.reuse)
        if "error" in r:
            lines.append(f"| {name} | error: {r['error']} | | | | |")
        else:
            # compare's "runs" are the runs not aborted; completion is over those
            n, ab = int(r["runs"]), int(r["aborted"])
            done = round(float(r["completion_mean"]) * n) if n and r.get("completion_mean") else 0

            def g(k: str, f: int, r: dict[str, str] = r) -> str:
                return f"{float(r[k]):.{f}f}" if r.get(k) else "-"

            lines.append(
                f"| {name} | {done}/{n + ab} | {g('position_rmse_mm_mean', 2)} | "
                f"{g('orientation_rmse_deg_mean', 2)} | {g('force_rmse_n_mean', 2)} | "
                f"{g('coverage_pct_mean', 1)} |"
            )
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if a.output:
        a.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
