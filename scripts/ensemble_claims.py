"""The README's headline claims as measured rates over seeds, engines and CPU targets.

Run (about 40 min on 2 cores): ``.venv/bin/python scripts/ensemble_claims.py
[--repeats 20] [--env NAME=VENV[:NUMBA_CPU]]... [-o docs/results/ensemble.md]``.

Each ``--env`` is a virtual environment with posedyn installed from this tree (``.venv``,
the lock; ``build/latest/venv`` after ``make test-latest``, the newest versions) and the
CPU numba compiles for (``generic``, or nothing for the host). For each one the script
builds, in ``build/ensemble/NAME``, the chains of ``pipelines/layup.toml``,
``pipelines/paper.toml`` and ``pipelines/realistic.toml`` with ``--repeats`` seeded repeats
per planner × scenario (the Makefile's own targets, ``make runs``), and the real-style UR
recording of the tests (``tests/ur_recordings.py``: import-rtde, init-pipeline, fit,
``--repeats`` reproductions); chains already built are reused. Then every claim is
evaluated on every run:

* a claim holds in k of n runs (or seeds, for a comparison of two planners), with the 95 %
  Wilson score interval of k/n;
* where the claim is a threshold on a continuous figure, the margin is the run nearest to
  it (the smallest distance to the threshold on the side the claim needs; negative when the
  claim fails there).

Prints the Markdown table (per environment and pooled) and writes it with ``-o``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

#: The done distance and the on-path distance of the shipped pipelines, m.
DONE_DISTANCE = 0.003
ON_PATH = 0.005


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def runs_of(chain: Path, row: str) -> list[dict]:
    """The metrics.json of every repeat of ``chain/runs/row``, by seed."""
    out = []
    for p in sorted((chain / "runs" / row).glob("rep-*/metrics.json")):
        out.append(json.loads(p.read_text()))
    return out


@dataclass
class Outcome:
    """One claim in one environment: holds in k of n, nearest margin (report units)."""

    k: int
    n: int
    margin: float = math.nan
    unit: str = ""


def completes(chain: str, row: str) -> Callable[[dict[str, Path]], Outcome]:
    """Every run of the row ends done; margin: the nearest incomplete's miss (mm)."""

    def f(chains: dict[str, Path]) -> Outcome:
        rs = runs_of(chains[chain], row)
        k = sum(bool(r["completed"]) and not r["aborted"] for r in rs)
        misses = [
            r.get("final_tangent_distance_m", r["final_distance_m"]) - DONE_DISTANCE
            for r in rs
            if not r["completed"] and not r["aborted"]
        ]
        return Outcome(k, len(rs), -min(misses) * 1e3 if misses else math.nan, "mm")

    return f


def never_stops(chain: str, rows: list[str]) -> Callable[[dict[str, Path]], Outcome]:
    """No run of the rows is stopped by a safety limit."""

    def f(chains: dict[str, Path]) -> Outcome:
        rs = [r for row in rows for r in runs_of(chains[chain], row)]
        return Outcome(sum(not r["aborted"] for r in rs), len(rs))

    return f


def stops(chain: str, row: str) -> Callable[[dict[str, Path]], Outcome]:
    """The rate of runs a safety stop ends (a rate, no direction)."""

    def f(chains: dict[str, Path]) -> Outcome:
        rs = runs_of(chains[chain], row)
        return Outcome(sum(bool(r["aborted"]) for r in rs), len(rs))

    return f


def resumes_nearer(chain: str) -> Callable[[dict[str, Path]], Outcome]:
    """Per seed, the DS's largest |resume distance| is below the DMP's; margin: min gap.

    Seeds whose DMP run stopped before recontacting are left out (n counts the others).
    """

    def f(chains: dict[str, Path]) -> Outcome:
        ds = {r["seed"]: r for r in runs_of(chains[chain], "ds-interaction")}
        dmp = {r["seed"]: r for r in runs_of(chains[chain], "dmp-interaction")}
        gaps = []
        for seed in sorted(set(ds) & set(dmp)):
            a, b = ds[seed].get("resume_distance_max_m"), dmp[seed].get("resume_distance_max_m")
            if a is None and b is not None:
                gaps.append(-math.inf)  # the DS never recontacted: the claim fails there
            elif a is not None and b is not None:
                gaps.append(b - a)
            # the DMP run stopped before recontact: nothing to compare for that seed
        k = sum(g > 0 for g in gaps)
        return Outcome(k, len(gaps), min(gaps) * 1e3 if gaps else math.nan, "mm")

    return f


def cannot_return(chain: str) -> Callable[[dict[str, Path]], Outcome]:
    """The DMP runs to its end without a safety stop and recontacts off the path (> 5 mm
    from the let-go point): whether it then counts as completed is the outcome's business
    (it does not cover 90 % of the path)."""

    def f(chains: dict[str, Path]) -> Outcome:
        rs = runs_of(chains[chain], "dmp-interaction")
        resume = [r.get("resume_distance_max_m") for r in rs]
        ok = [
            not r["aborted"] and d is not None and d > ON_PATH
            for r, d in zip(rs, resume, strict=True)
        ]
        finite = [d for d in resume if d is not None]
        return Outcome(
            sum(ok), len(rs), (min(finite) - ON_PATH) * 1e3 if finite else math.nan, "mm"
        )

    return f


def real_style_covers(chains: dict[str, Path]) -> Outcome:
    """The real-style recording completes and covers what its demo covers (see the test)."""
    from test_ur_recordings import demo_coverage_bound

    from posedyn_cli.io.trajectory import read_trajectory

    chain = chains["real-style"]
    bound = demo_coverage_bound(read_trajectory(chain / "demo.parquet"), DONE_DISTANCE)
    rs = runs_of(chain, "ds-nominal")
    ok = [bool(r["completed"]) and r["coverage"] >= bound for r in rs]
    margin = min(r["coverage"] - bound for r in rs) * 100 if rs else math.nan
    return Outcome(sum(ok), len(rs), margin, "% of the path")


CLAIMS: list[tuple[str, Callable[[dict[str, Path]], Outcome]]] = [
    ("layup: no run stops (DS, DMP, offline; 3 scenarios)", never_stops(
        "layup", [f"{p}-{s}" for p in ("ds", "dmp", "offline")
                  for s in ("nominal", "free-start", "interaction")])),
    ("layup: DS nominal completes", completes("layup", "ds-nominal")),
    ("layup: DS under interaction completes", completes("layup", "ds-interaction")),
    ("layup: DS resumes nearer the let-go point than the DMP (per seed)", resumes_nearer("layup")),
    ("layup: DMP under interaction: no stop, recontacts > 5 mm away", cannot_return("layup")),
    ("realistic: DS nominal completes", completes("realistic", "ds-nominal")),
    ("realistic: DS under interaction completes", completes("realistic", "ds-interaction")),
    ("realistic: DS resumes nearer the let-go point than the DMP (per seed)",
     resumes_nearer("realistic")),
    ("real-style recording: completes and covers its demo's contact", real_style_covers),
    ("paper: DS nominal stops (rate)", stops("paper", "ds-nominal")),
    ("paper: DS interaction stops (rate)", stops("paper", "ds-interaction")),
    ("paper: DMP nominal stops (rate)", stops("paper", "dmp-nominal")),
    ("paper: DMP interaction stops (rate)", stops("paper", "dmp-interaction")),
    ("paper: offline nominal stops (rate)", stops("paper", "offline-nominal")),
]  # fmt: skip


def _run(cmd: list[str], env: dict[str, str], log: Path) -> None:
    with open(log, "a") as fh:
        fh.write("$ " + " ".join(cmd) + "\n")
        fh.flush()
        res = subprocess.run(cmd, cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT)
    if res.returncode != 0:
        raise SystemExit(f"ensemble: {' '.join(cmd[:4])}... failed (exit {res.returncode}); {log}")


def build(name: str, venv: Path, numba_cpu: str, repeats: int) -> dict[str, Path]:
    """Build (or reuse) the four chains of one environment; their directories by name."""
    base = ROOT / "build" / "ensemble" / name
    base.mkdir(parents=True, exist_ok=True)
    log = base / "build.log"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if numba_cpu:
        env["NUMBA_CPU_NAME"] = numba_cpu
        # a cache of its own: kernels compiled for one CPU are not reused for another
        env["NUMBA_CACHE_DIR"] = str(base / "numba-cache")
    chains = {
        "layup": ("pipelines/layup.toml", "ds dmp offline"),
        "paper": ("pipelines/paper.toml", "ds dmp offline"),
        "realistic": ("pipelines/realistic.toml", "ds dmp"),
    }
    out: dict[str, Path] = {}
    for chain, (pipeline, planners) in chains.items():
        d = base / chain
        _run(
            ["make", "--no-print-directory", f"VENV={venv}", f"BUILD={d}", f"PIPELINE={pipeline}",
             f"PLANNERS={planners}", f"REPEATS={repeats}", "runs"],
            env, log,
        )  # fmt: skip
        out[chain] = d
    out["real-style"] = real_style(base / "real-style", venv, env, repeats, log)
    return out


def real_style(d: Path, venv: Path, env: dict[str, str], repeats: int, log: Path) -> Path:
    """The tests' real-style UR recording over a flat table, ``repeats`` reproductions."""
    if (d / "runs" / "ds-nominal.done").is_file():
        return d
    from ur_recordings import flat_table_stl, table_recording, write_record_py

    d.mkdir(parents=True, exist_ok=True)
    table = flat_table_stl(d / "table.stl")
    src = write_record_py(d / "rec.txt", table_recording(seed=1))
    exe = str(venv / "bin" / "posedyn")
    demo, pipe, model = d / "demo.parquet", d / "pipeline.toml", d / "model.npz"
    run_dir = d / "runs" / "ds-nominal"
    for cmd in (
        [exe, "import-rtde", str(src), "-o", str(demo), "--contact-only"],
        [exe, "init-pipeline", str(demo), "--mold", str(table), "-o", str(pipe)],
        [exe, "fit", str(demo), "-o", str(model)],
        [exe, "reproduce", "--pipeline", str(pipe), "--model", str(model), "--demo", str(demo),
         "--planner", "ds", "--scenario", "nominal", "--repeats", str(repeats),
         "--allow-aborted", "--no-progress", "-o", str(run_dir)],
    ):  # fmt: skip
        _run(cmd, env, log)
    (d / "runs" / "ds-nominal.done").touch()
    return d


def table(results: dict[str, dict[str, Outcome]]) -> str:
    """The Markdown: one row per claim, one column per environment, then the pool."""
    names = list(results)
    head = "| claim | " + " | ".join(names) + " | all | 95 % interval (all) | nearest margin |"
    lines = [head, "|---|" + "---:|" * (len(names) + 1) + "---|---|"]
    for claim, _ in CLAIMS:
        cells, k_all, n_all, margins, unit = [], 0, 0, [], ""
        for name in names:
            o = results[name][claim]
            cells.append(f"{o.k}/{o.n}")
            k_all, n_all = k_all + o.k, n_all + o.n
            if math.isfinite(o.margin):
                margins.append(o.margin)
            unit = o.unit or unit
        lo, hi = wilson(k_all, n_all)
        margin = f"{min(margins):+.2f} {unit}" if margins else "—"
        lines.append(
            f"| {claim} | " + " | ".join(cells) + f" | {k_all}/{n_all} | "
            f"{100 * lo:.0f}–{100 * hi:.0f} % | {margin} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--env", action="append", metavar="NAME=VENV[:NUMBA_CPU]")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    envs = args.env or ["lock=.venv", "lock-generic=.venv:generic"]
    results: dict[str, dict[str, Outcome]] = {}
    for spec in envs:
        name, _, rest = spec.partition("=")
        venv, _, cpu = rest.partition(":")
        chains = build(name, (ROOT / venv).resolve(), cpu, args.repeats)
        results[name] = {claim: f(chains) for claim, f in CLAIMS}
        mujoco = runs_of(chains["layup"], "ds-nominal")[0]["environment"]["mujoco"]
        print(f"{name}: MuJoCo {mujoco}, numba CPU {cpu or 'host'}", flush=True)
    text = table(results)
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.output.with_name(args.output.name + ".tmp")
        tmp.write_text(
            f"<!-- python scripts/ensemble_claims.py --repeats {args.repeats} "
            + " ".join(f"--env {e}" for e in envs)
            + " -->\n"
            + text
        )
        tmp.replace(args.output)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
