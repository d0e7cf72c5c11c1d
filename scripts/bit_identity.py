"""Bit-identity of the reproductions: this checkout against another revision.

A refactoring must not change a single bit of what a run computes. This script fits the
models from the shipped demo 2 and runs the bit-identity set in-process, then digests
every number of every result (model arrays, run table, events, metrics) with SHA-256,
leaving out only what depends on the clock (``step_time``, wall and fit times, the
real-time factor) and on the code's identity (``code_sha256``, command lines, paths):

- 4 planners (``ds``, ``dmp``, ``dmp-cartesian``, ``offline``) × 3 scenarios (``nominal``,
  ``free-start``, ``interaction``) × 2 cells (``pipelines/layup.toml`` and
  ``pipelines/realistic.toml``) at the pipeline's period: 24 runs;
- the 4 planners nominal in the layup cell at 2 ms: 4 runs more.

Usage::

    .venv/bin/python scripts/bit_identity.py --out build/bits-new.json [--against REV]

With ``--against REV`` the same set runs on ``git archive REV`` (exported to a temporary
directory and imported first on ``PYTHONPATH``, with this venv) and the two digests are
compared entry by entry; the exit code is 1 when any differs. Each run takes its seed from
its place in the set; the variations are drawn (``vary``) in the interaction runs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The tree whose inputs (demo, pipelines) a recording reads: its own revision's.
INPUTS = Path(os.environ.get("POSEDYN_BITS_TREE", ROOT))
DEMO2 = INPUTS / "datasets" / "demos" / "layup-demo2.parquet"
CELLS = {
    "layup": INPUTS / "pipelines" / "layup.toml",
    "realistic": INPUTS / "pipelines" / "realistic.toml",
}
PLANNERS = ("ds", "dmp", "dmp-cartesian", "offline")
SCENARIOS = ("nominal", "free-start", "interaction")

#: Metric and model-header keys that depend on the clock, the code's identity or paths.
VOLATILE = {
    "wall_time_s",
    "real_time_factor",
    "step_time_median_s",
    "step_time_max_s",
    "code_sha256",
    "command",
    "environment",
    "pipeline",
    "demo",
    "model",
    "fit_time",
    "force_fit_time",
    "jit_time",
    "posedyn",
}


def _digest(value: Any) -> str:
    return hashlib.sha256(value).hexdigest()[:16]


def _frame_digest(df: Any) -> dict[str, str]:
    """One digest per column (``step_time`` left out): numbers by their bytes."""
    import numpy as np

    out = {}
    for c in df.columns:
        if c == "step_time":
            continue
        v = df[c].to_numpy()
        if v.dtype.kind in "fiub":
            out[c] = _digest(np.ascontiguousarray(v).tobytes())
        else:
            out[c] = _digest("\x1f".join(map(str, v)).encode())
    return out


def _clean(obj: Any) -> Any:
    """JSON-ready, volatile keys dropped (nested), floats kept exactly (repr)."""
    if isinstance(obj, dict):
        return {
            k: _clean(v)
            for k, v in sorted(obj.items())
            if k not in VOLATILE and not k.endswith("fit_time")
        }
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


def record() -> dict[str, Any]:
    """Fit, run and digest the set with the posedyn found first on ``sys.path``."""
    import numpy as np

    from posedyn_cli.stages.fit import run_fit
    from posedyn_cli.stages.reproduce_run import RunRequest, simulate

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        models = {
            "ds": run_fit(DEMO2, Path(tmp) / "ds.npz", method="ds").path,
            "dmp": run_fit(DEMO2, Path(tmp) / "dmp.npz", method="dmp", dmp_variant="joint7").path,
            "dmp-cartesian": run_fit(
                DEMO2, Path(tmp) / "dmpc.npz", method="dmp", dmp_variant="cartesian"
            ).path,
        }
        for name, path in models.items():
            with np.load(path, allow_pickle=False) as z:
                out[f"model {name}"] = {
                    k: _digest(z[k].tobytes()) for k in sorted(z.files) if k != "__header__"
                }
                if "__header__" in z.files:  # JSON: its fit times and command left out
                    header = json.loads(z["__header__"].tobytes().decode())
                    out[f"model {name}"]["__header__"] = _digest(
                        json.dumps(_clean(header), sort_keys=True).encode()
                    )
        runs = [
            (cell, planner, scenario, None)
            for cell in CELLS
            for planner in PLANNERS
            for scenario in SCENARIOS
        ] + [("layup", planner, "nominal", 0.002) for planner in PLANNERS]
        for seed, (cell, planner, scenario, period) in enumerate(runs):
            request = RunRequest(
                CELLS[cell],
                DEMO2,
                models.get(planner),
                "dmp" if planner.startswith("dmp") else planner,
                scenario,
                seed=seed,
                vary=scenario == "interaction",
                control_period=period,
            )
            res = simulate(request)
            key = f"run {cell} {planner} {scenario} {period or 'pipeline'}"
            out[key] = {
                "run": _frame_digest(res.run),
                "events": _frame_digest(res.events),
                "metrics": _digest(json.dumps(_clean(res.metrics), sort_keys=True).encode()),
                "end_state": res.end_state,
                "abort_reason": res.abort_reason,
                "extra": _digest(json.dumps(_clean(res.extra), sort_keys=True).encode()),
            }
            print(f"{key}: {res.end_state}", file=sys.stderr)
    return out


def _export(rev: str, into: Path) -> Path:
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def _differences(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            out.append(f"{prefix}{k}: only in {'the other' if k not in a else 'this'} revision")
        elif isinstance(a[k], dict) and isinstance(b[k], dict):
            out += _differences(a[k], b[k], f"{prefix}{k} / ")
        elif a[k] != b[k]:
            out.append(f"{prefix}{k}: {a[k]} != {b[k]}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="digest JSON of this checkout")
    ap.add_argument("--against", metavar="REV", help="a git revision to compare with")
    ap.add_argument("--record-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.record_only:
        args.out.write_text(json.dumps(record(), indent=1, sort_keys=True))
        return 0
    mine = subprocess.run(
        [sys.executable, __file__, "--record-only", "--out", str(args.out)],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    if mine.returncode:
        return mine.returncode
    if not args.against:
        print(f"wrote {args.out}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tree = _export(args.against, Path(tmp))
        theirs_path = args.out.with_name(args.out.stem + f"-{args.against}.json")
        theirs = subprocess.run(
            [sys.executable, __file__, "--record-only", "--out", str(theirs_path.resolve())],
            env={**os.environ, "PYTHONPATH": str(tree), "POSEDYN_BITS_TREE": str(tree)},
            cwd=tree,
        )
        if theirs.returncode:
            return theirs.returncode
    diff = _differences(json.loads(args.out.read_text()), json.loads(theirs_path.read_text()))
    n = len(json.loads(args.out.read_text()))
    if diff:
        print(f"{len(diff)} difference(s) against {args.against} over {n} entries:")
        print("\n".join(diff[:60]))
        return 1
    print(f"bit-identical to {args.against}: {n} entries (3 models, 28 runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
