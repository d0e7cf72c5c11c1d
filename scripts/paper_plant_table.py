"""Paper mode's plant: which properties of the simulated cell the printed method needs, the
two forms of eq. 17, and the baselines in their printed form.

Usage::

    python scripts/paper_plant_table.py [--pipeline pipelines/paper.toml] [--build build/paper]
        [--repeats 4] [--jobs 2] [--only sensitivity,eq17,baselines]
        [--out docs/results/paper-plant.md]

Takes the pipeline as it is and changes one thing per row (the pipeline file is rewritten in
a temporary directory; the demo and the fitted models of ``--build`` are reused, seeds 1 …,
as ``make paper``). Three tables:

``sensitivity``
    DS nominal over pad stiffness × pad damping × servo model: the pipeline's UR plant
    (``[realism]``, servoJ look-ahead/gain, RTDE and compute latency, the joints' integral
    action, the two sensor models) against the ideal cell (``[realism]`` removed: the
    cell's PD joint servos followed at once).
``eq17``
    DS nominal and interaction with each step of admittance C: eq. 17 as printed (on the
    measured tool, low-passed and raw), the explicit and the implicit Euler step of eq. 16
    on the accumulated correction; on the UR plant and on the ideal cell.
``baselines``
    The offline playback as printed (the demo as the reference of a classic admittance
    loop) and as the project's reference-with-feedback, and the DMP with and without the
    joints' integral action (the creep of a PD servo under eq. 15), nominal and
    interaction.

Every cell is the mean over the repeats that did not stop; "stops" counts the safety stops.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pipeline_toml as pt  # noqa: E402

from posedyn_cli.io.golden import reason_pattern  # noqa: E402
from posedyn_cli.stages.reproduce import reproduce  # noqa: E402

Edit = Callable[[dict[str, Any]], dict[str, Any]]

#: Pad stiffness (N/m): the ideal cell's pad, a middle value, the realistic cell's roller.
PAD_STIFFNESS = (2500.0, 15000.0, 42000.0)
#: Pad damping (N·s/m): none, the ideal cell's, four times it.
PAD_DAMPING = (0.0, 10.0, 40.0)
MODEL_FILES = {"ds": "model-ds.npz", "dmp": "model-dmp.npz", "offline": None}


def _set(key: str, value: Any) -> Edit:
    return lambda data: pt.with_value(data, key, value)


def _ideal(data: dict[str, Any]) -> dict[str, Any]:
    """The ideal cell: no ``[realism]`` table."""
    return {k: v for k, v in data.items() if k != "realism"}


def _chain(*edits: Edit) -> Edit:
    def apply(data: dict[str, Any]) -> dict[str, Any]:
        for e in edits:
            data = e(data)
        return data

    return apply


def _mean(values: list[Any]) -> float:
    v = np.array([x for x in values if isinstance(x, int | float) and math.isfinite(x)])
    return float(v.mean()) if v.size else math.nan


def _fmt(v: float, digits: int = 2) -> str:
    return "—" if not math.isfinite(v) else f"{v:.{digits}f}"


def measure(
    pipeline: Path, build: Path, planner: str, scenario: str, repeats: int, jobs: int, out: Path
) -> dict[str, Any]:
    """Run one planner on one scenario and summarise the repeats."""
    model = MODEL_FILES[planner]
    res = reproduce(
        pipeline,
        build / "demo2.parquet",
        None if model is None else build / model,
        planner,
        scenario,
        out,
        seed=1,
        repeats=repeats,
        jobs=jobs,
        allow_aborted=True,
    )
    ms = res.metrics
    ok = [m for m in ms if not m.get("aborted")]
    reasons = sorted(
        {
            reason_pattern(str(m.get("abort_reason") or "")).split(" (")[0]
            for m in ms
            if m.get("aborted")
        }
    )
    # a let-go never followed by a recontact has no resume distance (None): counted apart
    dists = [r for m in ok for r in m.get("operator_resume_distances_m", [])]
    resume = [abs(r) for r in dists if r is not None]
    return {
        "stops": sum(bool(m.get("aborted")) for m in ms),
        "runs": len(ms),
        "why": "; ".join(reasons),
        "completed": sum(bool(m.get("completed")) for m in ok),
        "force_rmse": _mean([m.get("force_rmse_process_n") for m in ok]),
        "position_mm": 1e3 * _mean([m.get("position_rmse_m") for m in ok]),
        "coverage": 100 * _mean([m.get("coverage") for m in ok]),
        "resume_mm": 1e3 * float(np.median(resume)) if resume else math.nan,
        "never_recontacted": sum(r is None for r in dists),
    }


def _cell(r: dict[str, Any]) -> list[str]:
    stops = f"{r['stops']}/{r['runs']}" + (f" ({r['why']})" if r["why"] else "")
    return [
        stops,
        f"{r['completed']}/{r['runs'] - r['stops']}",
        _fmt(r["force_rmse"]),
        _fmt(r["position_mm"]),
        _fmt(r["coverage"], 1),
    ]


def _resume(r: dict[str, Any]) -> str:
    text = _fmt(r["resume_mm"], 1)
    n = r["never_recontacted"]
    return text + (f" ({n} never recontacted)" if n else "")


CELL_HEAD = ["stops", "completed", "force RMSE, whole (N)", "position RMSE (mm)", "coverage (%)"]


def _markdown(head: list[str], rows: list[list[str]]) -> list[str]:
    return [
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(r) + " |" for r in rows),
    ]


def sensitivity_rows() -> list[tuple[list[str], Edit]]:
    """(labels, edit) of the pad × damping × servo grid."""
    rows = []
    for servo, base in (("UR servoJ plant", lambda d: d), ("ideal cell", _ideal)):
        for k in PAD_STIFFNESS:
            for b in PAD_DAMPING:
                edit = _chain(base, _set("cell.pad_stiffness", k), _set("cell.pad_damping", b))
                rows.append(([f"{k:.0f}", f"{b:.0f}", servo], edit))
    return rows


EQ17_FORMS: tuple[tuple[str, Edit], ...] = (
    (
        "eq. 17 as printed, measured ẋ_e, ẍ_e low-passed at 10 Hz",
        _chain(
            _set("control.admittance_c.discretisation", "printed"),
            _set("control.admittance_c.derivative_cutoff", 10.0),
        ),
    ),
    (
        "eq. 17 as printed, raw differences",
        _chain(
            _set("control.admittance_c.discretisation", "printed"),
            _set("control.admittance_c.derivative_cutoff", 0.0),
        ),
    ),
    (
        "explicit Euler of eq. 16 on the correction (`explicit-correction`)",
        _set("control.admittance_c.discretisation", "explicit-correction"),
    ),
    (
        "implicit Euler of eq. 16 on the correction (`implicit`)",
        _set("control.admittance_c.discretisation", "implicit"),
    ),
)


def baseline_rows() -> list[tuple[str, str, Edit]]:
    """(label, planner, edit) of the baselines' forms."""
    return [
        ("offline as printed (reference of an admittance loop)", "offline",
         _set("reproduce.offline_playback", "printed")),
        ("offline, reference + 5 1/s feedback on eq. 15", "offline",
         _set("reproduce.offline_playback", "reference")),
        ("DMP, joints with integral action (T_i 0.1 s)", "dmp",
         _set("realism.servo.joint_integral_time", 0.1)),
        ("DMP, PD joints (creep)", "dmp", _set("realism.servo.joint_integral_time", 0.0)),
        ("DS, joints with integral action (T_i 0.1 s)", "ds",
         _set("realism.servo.joint_integral_time", 0.1)),
        ("DS, PD joints", "ds", _set("realism.servo.joint_integral_time", 0.0)),
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the chosen tables and print (and write) them."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pipeline", type=Path, default=Path("pipelines/paper.toml"))
    ap.add_argument("--build", type=Path, default=Path("build/paper"))
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="sensitivity,eq17,baselines")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    base = pt.load(args.pipeline)
    chosen = set(args.only.split(","))
    text = [
        f"<!-- python scripts/paper_plant_table.py --pipeline {args.pipeline} --build "
        f"{args.build} --repeats {args.repeats} --only {args.only} -->",
        f"`{args.pipeline}`, {args.repeats} repeats per cell (seeds 1 …); means over the "
        "runs that did not stop; force RMSE over the whole process (reach + execute, outside "
        "the holds); resume distance: median |arc| from the let-go to the recontact.",
    ]
    with tempfile.TemporaryDirectory(prefix="posedyn-plant-") as tmp:
        counter = iter(range(10**6))

        def run(edit: Edit, planner: str, scenario: str) -> dict[str, Any]:
            k = next(counter)
            path = pt.write(edit(base), Path(tmp) / f"config-{k}.toml")
            r = measure(
                path, args.build, planner, scenario, args.repeats, args.jobs,
                Path(tmp) / f"runs-{k}",
            )  # fmt: skip
            print(f"measured {k}: {planner} {scenario}", file=sys.stderr, flush=True)
            return r

        if "sensitivity" in chosen:
            rows = []
            for labels, edit in sensitivity_rows():
                rows.append(labels + _cell(run(edit, "ds", "nominal")))
            text += ["", "### Plant sensitivity: DS nominal", ""]
            text += _markdown(["pad k (N/m)", "pad b (N·s/m)", "servo", *CELL_HEAD], rows)
        if "eq17" in chosen:
            rows = []
            for plant, plant_edit in (("UR servoJ plant", lambda d: d), ("ideal cell", _ideal)):
                for label, edit in EQ17_FORMS:
                    for scenario in ("nominal", "interaction"):
                        r = run(_chain(plant_edit, edit), "ds", scenario)
                        rows.append([label, plant, scenario, *_cell(r), _resume(r)])
            text += ["", "### The steps of admittance C: DS", ""]
            text += _markdown(["step", "plant", "scenario", *CELL_HEAD, "resume (mm)"], rows)
        if "baselines" in chosen:
            rows = []
            for label, planner, edit in baseline_rows():
                for scenario in ("nominal", "interaction"):
                    r = run(edit, planner, scenario)
                    rows.append([label, scenario, *_cell(r), _resume(r)])
            text += ["", "### The baselines' forms (UR servoJ plant)", ""]
            text += _markdown(["form", "scenario", *CELL_HEAD, "resume (mm)"], rows)
    out = "\n".join(text) + "\n"
    print(out)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp_out = args.out.with_suffix(".tmp")
        tmp_out.write_text(out)
        tmp_out.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
