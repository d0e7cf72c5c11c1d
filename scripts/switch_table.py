"""The effect of every departure from the paper, each switch on and off (DS nominal and
interaction).

Usage::

    python scripts/switch_table.py [--pipeline pipelines/layup.toml] [--build build]
        [--repeats 10] [--jobs 2] [--out docs/results/switches-layup.md]

Takes the pipeline as it is (the base row), then flips one switch at a time (on → off for
the project's pipeline, off → on for pipelines/paper.toml) and runs the DS on
``BUILD/demo2.parquet`` on the scenarios ``nominal`` and ``interaction`` with ``--repeats``
seeded repeats (seeds 1 …, as ``make demo``). The DS of each configuration is fitted from
``BUILD/demo2.parquet`` under that configuration's ``[fit]`` table (``posedyn fit
--pipeline``, as the Makefile's chains fit it), so a fit-time switch (``Switch.fit``) is
measured on its own model; configurations with the same ``[fit]`` table share one fit.
``--only`` takes switch names separated by commas. Prints a Markdown table and writes it to
``--out``. Any pipeline with the same tables can be measured, e.g. another cell:
``--pipeline pipelines/other.toml``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pipeline_toml as pt  # noqa: E402

from posedyn_cli.io.golden import reason_pattern  # noqa: E402
from posedyn_cli.stages.fit import run_fit  # noqa: E402
from posedyn_cli.stages.reproduce import reproduce  # noqa: E402


@dataclass(frozen=True)
class Switch:
    """A departure from the paper: its name, key, value when on (project) and off (paper);
    ``fit``: the key is read by ``posedyn fit`` (a ``[fit]`` key), so flipping it refits."""

    name: str
    key: str
    on: Any
    off: Any
    planner: str = "ds"
    fit: bool = False


SWITCHES = (
    Switch("command base", "reproduce.command_base", "commanded", "measured"),
    Switch(
        "eq. 17 discretisation",
        "control.admittance_c.discretisation",
        "implicit",
        "explicit-correction",
    ),
    Switch("resume gate", "reproduce.resume_gate", pt.ABSENT, 0.0),
    Switch("release dwell", "supervisor.release_dwell", 0.4, 0.0),
    Switch("reach force floor", "supervisor.reach_force_floor", 4.5, 0.0),
    Switch("planner speed caps", "reproduce.planner_speed_caps", True, False),
    Switch("controller speed caps", "reproduce.controller_speed_caps", True, False),
    Switch("g1/g2 form", "fit.orientation_maps", pt.ABSENT, "iterative", fit=True),
    Switch("gamma1 count", "fit.gamma1_divisor", pt.ABSENT, "N", fit=True),
    Switch("latent P", "fit.p_ratio", pt.ABSENT, 1.0, fit=True),
    Switch("start pin", "fit.start_pin", pt.ABSENT, False, fit=True),
    Switch("eq. 13 lookup", "reproduce.force_lookup", pt.ABSENT, "nearest"),
    Switch("interaction wrench", "supervisor.interaction_wrench", "operator", "inner"),
    Switch("offline playback", "reproduce.offline_playback", "reference", "printed", "offline"),
)
SCENARIOS = ("nominal", "interaction")


def state(data: dict[str, Any], sw: Switch) -> str:
    """``"on"`` when the pipeline holds the switch's project value, else ``"off"``."""
    value = pt.get(data, sw.key)
    return "off" if value == sw.off and value is not pt.ABSENT else "on"


def _mean(values: list[float]) -> float:
    v = np.array([x for x in values if isinstance(x, int | float) and math.isfinite(x)])
    return float(v.mean()) if v.size else math.nan


def _fmt(v: float, digits: int) -> str:
    return "—" if not math.isfinite(v) else f"{v:.{digits}f}"


def fit_model(pipeline: Path, demo: Path, models: dict[str, Path], tmp: Path) -> Path:
    """The DS fitted from ``demo`` under the pipeline's ``[fit]`` table (one fit per table)."""
    table = json.dumps(pt.load(pipeline).get("fit", {}), sort_keys=True)
    if table not in models:
        out = tmp / f"model-ds-{len(models)}.npz"
        run_fit(demo, out, method="ds", pipeline=pipeline)
        models[table] = out
    return models[table]


def measure(
    pipeline: Path,
    build: Path,
    scenario: str,
    repeats: int,
    jobs: int,
    out: Path,
    model: Path | None = None,
    planner: str = "ds",
) -> dict[str, float]:
    """Run a planner on one scenario and average the figures of the table over the repeats:
    the DS (``model``: its model file; default ``BUILD/model-ds.npz``), or the offline
    playback for a switch of its own (no model file)."""
    if planner == "ds":
        model_file: Path | None = model if model is not None else build / "model-ds.npz"
    else:
        model_file = None
    res = reproduce(
        pipeline,
        build / "demo2.parquet",
        model_file,
        planner,
        scenario,
        out,
        seed=1,
        repeats=repeats,
        jobs=jobs,
        allow_aborted=True,
    )
    ms = [m for m in res.metrics if not m.get("aborted")]
    reasons = sorted(
        {
            reason_pattern(str(m.get("abort_reason") or "")).split(" (")[0]
            for m in res.metrics
            if m.get("aborted")
        }
    )
    # a let-go never followed by a recontact has no resume distance (None): not averaged
    resume = [
        [math.nan if r is None else abs(r) for r in m.get("operator_resume_distances_m", [])]
        for m in ms
    ]
    return {
        "aborted": float(sum(bool(m.get("aborted")) for m in res.metrics)),
        "runs": float(len(res.metrics)),
        "force_rmse": _mean([m.get("force_rmse_n") for m in ms]),
        "force_rmse_process": _mean([m.get("force_rmse_process_n") for m in ms]),
        "max_force_error": _mean([m.get("max_force_error_n") for m in ms]),
        "position_rmse_mm": 1e3 * _mean([m.get("position_rmse_m") for m in ms]),
        "coverage_pct": 100 * _mean([m.get("coverage") for m in ms]),
        "completed": float(sum(bool(m.get("completed")) for m in ms)),
        "resume_1_mm": 1e3 * _mean([r[0] if len(r) > 0 else math.nan for r in resume]),
        "resume_2_mm": 1e3 * _mean([r[1] if len(r) > 1 else math.nan for r in resume]),
        "grabs": _mean([m.get("n_interactions") for m in ms]),
        "duration": _mean([m.get("duration_s") for m in ms]),
        "why": "; ".join(reasons),
    }


def _stops(cell: dict[str, Any]) -> str:
    text = f"{cell['aborted']:.0f}/{cell['runs']:.0f}"
    return text + (f" ({cell['why']})" if cell["why"] else "")


def table(rows: list[tuple[str, dict[str, dict[str, float]]]], pipeline: Path, repeats: int) -> str:
    """The Markdown table: one line per configuration, nominal then interaction figures."""
    head = [
        "configuration",
        "nominal: force RMSE execute / whole (N)",
        "max force error (N)",
        "position RMSE (mm)",
        "duration (s)",
        "stopped (why)",
        "interaction: force RMSE execute / whole (N)",
        "coverage (%)",
        "resume 1 / 2 (mm)",
        "supervisor grabs",
        "completed",
        "stopped (why)",
    ]
    lines = [
        f"DS, `{pipeline}`, {repeats} repeats per cell (mean over the runs that were not "
        "aborted; resume distances |arc| from the hand's let-go to the recontact).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for label, r in rows:
        n, i = r["nominal"], r["interaction"]
        lines.append(
            "| "
            + " | ".join(
                [
                    label,
                    f"{_fmt(n['force_rmse'], 2)} / {_fmt(n['force_rmse_process'], 2)}",
                    _fmt(n["max_force_error"], 2),
                    _fmt(n["position_rmse_mm"], 2),
                    _fmt(n["duration"], 1),
                    _stops(n),
                    f"{_fmt(i['force_rmse'], 2)} / {_fmt(i['force_rmse_process'], 2)}",
                    _fmt(i["coverage_pct"], 1),
                    f"{_fmt(i['resume_1_mm'], 1)} / {_fmt(i['resume_2_mm'], 1)}",
                    _fmt(i["grabs"], 1),
                    f"{i['completed']:.0f}/{i['runs'] - i['aborted']:.0f}",
                    _stops(i),
                ]
            )
            + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the configurations and print (and write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pipeline", type=Path, default=Path("pipelines/layup.toml"))
    ap.add_argument(
        "--build",
        type=Path,
        default=Path("build"),
        help="directory holding demo2.parquet (the DS is fitted from it per configuration)",
    )
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--only", default=None, help="comma-separated switch names to flip (default: all)"
    )
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args(argv)
    base = pt.load(args.pipeline)
    names = None if args.only is None else [n.strip() for n in args.only.split(",")]
    unknown = sorted(set(names or ()) - {s.name for s in SWITCHES})
    if unknown:
        ap.error(
            f"--only: no switch {unknown[0]!r} (switches: {', '.join(s.name for s in SWITCHES)})"
        )
    chosen = [s for s in SWITCHES if names is None or s.name in names]
    models: dict[str, Path] = {}
    rows: list[tuple[str, dict[str, dict[str, float]]]] = []
    with tempfile.TemporaryDirectory(prefix="posedyn-switches-") as tmp:
        configs = [
            (
                "as in the file ("
                + ", ".join(f"{s.name} {state(base, s)}" for s in SWITCHES)
                + ")",
                base,
                "ds",
            )
        ]
        for sw in chosen:
            now = state(base, sw)
            flipped = pt.with_value(base, sw.key, sw.off if now == "on" else sw.on)
            who = "" if sw.planner == "ds" else f", {sw.planner}"
            label = f"{sw.name} {'off' if now == 'on' else 'on'} (only{who})"
            configs.append((label, flipped, sw.planner))
        for k, (label, data, planner) in enumerate(configs):
            path = pt.write(data, Path(tmp) / f"config-{k}.toml")
            model = fit_model(path, args.build / "demo2.parquet", models, Path(tmp))
            cells = {
                sc: measure(
                    path,
                    args.build,
                    sc,
                    args.repeats,
                    args.jobs,
                    Path(tmp) / f"runs-{k}-{sc}",
                    model,
                    planner,
                )
                for sc in SCENARIOS
            }
            rows.append((label, cells))
            print(f"measured: {label}", file=sys.stderr, flush=True)
    text = table(rows, args.pipeline, args.repeats)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(
            f"<!-- python scripts/switch_table.py --pipeline {args.pipeline} "
            f"--build {args.build} --repeats {args.repeats}"
            + ("" if args.only is None else f' --only "{args.only}"')
            + " -->\n"
            + text
            + "\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
