"""Figures of reproductions (paper Figs. 8–14 style) from run directories, as PNG files.

    .venv/bin/python benchmarks/reproduce_figures.py --demo DEMO2 -o OUT_DIR RUN_DIR [RUN_DIR ...]

For the runs given (e.g. ds, dmp and offline on one scenario) it writes
``OUT_DIR/paths.png`` (the tool-tip path over the demo path seen from above, grabs and
releases marked), ``OUT_DIR/force.png`` (measured vs desired normal force over time, the
interaction periods shaded) and ``OUT_DIR/errors.png`` (distance to the demo path and
progress along it over time). Needs matplotlib (the ``bench`` extra).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from posedyn_cli.io.run_dir import read_run_dir  # noqa: E402
from posedyn_cli.io.trajectory import read_trajectory  # noqa: E402
from posedyn_cli.metrics import DemoPath  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo", type=Path, required=True)
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("runs", type=Path, nargs="+")
    args = ap.parse_args()
    demo = read_trajectory(args.demo)
    path = DemoPath.from_trajectory(demo)
    runs = [read_run_dir(r) for r in args.runs]
    args.output.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(demo.positions[:, 0], demo.positions[:, 1], "k-", lw=3, alpha=0.3, label="demo")
    for rd in runs:
        d = rd.run.data
        (line,) = ax.plot(d["x"], d["y"], lw=1, label=f"{rd.planner} ({rd.metrics['end_state']})")
        for o in rd.metrics.get("operator_interactions", []):
            for key, marker in (("t_grab_s", "o"), ("t_release_s", "x")):
                t = o.get(key)
                if t is None or not np.isfinite(t) or t > d["t"].iloc[-1]:
                    continue
                i = int(np.searchsorted(d["t"], t))
                ax.plot(d["x"].iloc[i], d["y"].iloc[i], marker, color=line.get_color())
    ax.set_xlabel("x (m, {B})")
    ax.set_ylabel("y (m, {B})")
    ax.set_aspect("equal")
    ax.set_title(f"{runs[0].scenario}: tool tip from above (o grab, x release)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output / "paths.png", dpi=120)

    fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.4 * len(runs)), sharex=True,
                             squeeze=False)
    for ax, rd in zip(axes[:, 0], runs, strict=True):
        d = rd.run.data
        ax.plot(d["t"], d["fn"], lw=0.8, label="measured f_n")
        ax.plot(d["t"], d["fd"], lw=1.2, label="desired f_d")
        inter = (d["subtask"] == 3).to_numpy()
        ax.fill_between(d["t"], 0, 1, where=inter, color="orange", alpha=0.25,
                        transform=ax.get_xaxis_transform(), label="interaction")
        ax.set_ylabel(f"{rd.planner}\nN")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{runs[0].scenario}: normal force")
    fig.tight_layout()
    fig.savefig(args.output / "force.png", dpi=120)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for rd in runs:
        d = rd.run.data
        pos = d[["x", "y", "z"]].to_numpy()
        err, _, arc = path.errors(pos, d[["qw", "qx", "qy", "qz"]].to_numpy())
        a1.plot(d["t"], 1e3 * err, lw=1, label=rd.planner)
        a2.plot(d["t"], arc / path.length, lw=1, label=rd.planner)
    a1.set_ylabel("distance to demo path (mm)")
    a2.set_ylabel("progress along demo")
    a2.set_xlabel("t (s)")
    a1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output / "errors.png", dpi=120)
    print(f"wrote {args.output}/paths.png, force.png, errors.png")


if __name__ == "__main__":
    main()
