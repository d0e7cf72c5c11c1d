"""``posedyn compare``: tables, repeats, aborted runs, bad inputs and the golden check."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from run_dir_fakes import make_run_dir

from posedyn_cli.cli import cli
from posedyn_cli.io.golden import read_golden
from posedyn_cli.io.provenance import environment
from posedyn_cli.stages.compare import GOLDEN_KEYS


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args))


def row_of(markdown: str, planner: str, scenario: str) -> list[str]:
    for line in markdown.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[:2] == [planner, scenario]:
            return cells
    raise AssertionError(f"no row {planner}/{scenario} in\n{markdown}")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Path]]:
    base = tmp_path_factory.mktemp("runs")
    ds = [
        make_run_dir(
            base / f"ds-nominal-{i}",
            "ds",
            "nominal",
            seed=i,
            overrides={"force_rmse_n": f, "position_rmse_m": p},
        )
        for i, (f, p) in enumerate([(0.4, 0.0010), (0.5, 0.0012), (0.6, 0.0014)])
    ]
    aborted = make_run_dir(
        base / "ds-nominal-3",
        "ds",
        "nominal",
        seed=3,
        aborted=True,
        abort_reason="contact force 52.1 N over the sensor range (50 N)",
        overrides={"force_rmse_n": 9.0},
    )
    dmp = [
        make_run_dir(
            base / f"dmp-interaction-{i}",
            "dmp",
            "interaction",
            seed=i,
            overrides={
                "force_rmse_n": 1.0 + 0.1 * i,
                "completed": i == 0,
                "resume_distance_max_m": 0.08 + 0.01 * i,
            },
        )
        for i in range(2)
    ]
    other = make_run_dir(base / "other-pipeline", "ds", "nominal", pipeline_sha256="f" * 64)
    degraded = [
        make_run_dir(
            base / f"ds-degraded-{i}",
            "ds",
            "nominal",
            seed=i,
            overrides={"force_rmse_n": 1.5 + 0.1 * i, "position_rmse_m": 0.0012},
        )
        for i in range(3)
    ]
    return {"ds": ds, "aborted": [aborted], "dmp": dmp, "other": [other], "degraded": degraded}


def test_table_mean_std_and_aborted(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    out = tmp_path / "comparison.md"
    dirs = [str(p) for p in runs["ds"] + runs["aborted"] + runs["dmp"]]
    res = invoke(
        "compare",
        *dirs,
        "-o",
        str(out),
        "--csv",
        str(tmp_path / "c.csv"),
        "--parquet",
        str(tmp_path / "c.parquet"),
    )
    assert res.exit_code == 0, res.output
    md = out.read_text()
    ds = row_of(md, "ds", "nominal")
    # planner, scenario, runs, aborted, position, orientation, force, max, completion, ...
    assert ds[2:4] == ["3", "1"]
    assert ds[4] == "1.20 ± 0.20"  # mm
    assert ds[6] == "0.50 ± 0.10"  # the aborted run's 9 N is not averaged in
    assert ds[8] == "3/3"
    assert ds[10] == "—"  # no interaction: no resume distance
    dmp = row_of(md, "dmp", "interaction")
    assert dmp[8] == "1/2" and dmp[10] == "85.0 ± 7.1"
    assert "contact force 52.1 N over the sensor range (50 N)" in md
    assert "ds-nominal-3" in md
    # the paper's figures, each in the paper's window, and those that cannot be compared
    assert (
        "| ds | nominal | force RMSE (N) | 1.04 | 'the whole process of the experiment' "
        "(Fig. 9) | " in md
    )
    inter = "| ds | interaction | max abs force error (N), and where | 4.50, near the endpoint |"
    assert inter in md
    assert "| ds | interaction | max position error (mm) | 20 |" in md
    assert "| ds | interaction | max orientation error (deg) | 2.0 |" in md
    assert "| ds | free-start | max abs force error (N) | 4.44 |" in md
    apart = md.index("Figures that cannot be compared with ours, and why:")
    assert md.index("| ds | free-start | time to reach contact (s) | 7 |") > apart
    assert "0.50 ± 0.10" in res.output  # the table is printed too
    assert md.index("| ds | nominal | 3 | 1 |") < md.index("| dmp | interaction |")
    csv = pd.read_csv(tmp_path / "c.csv")
    pq = pd.read_parquet(tmp_path / "c.parquet")
    for frame in (csv, pq):
        r = frame[(frame.planner == "ds") & (frame.scenario == "nominal")].iloc[0]
        assert r.force_rmse_n_mean == pytest.approx(0.5)
        assert r.force_rmse_n_std == pytest.approx(0.1)
        assert r.force_rmse_n_n == 3 and r.aborted == 1 and r.runs == 3
        assert r.position_rmse_mm_mean == pytest.approx(1.2)


def test_single_run_shows_no_spread(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    res = invoke("compare", str(runs["ds"][0]), "-o", str(tmp_path / "c.md"))
    assert res.exit_code == 0, res.output
    assert row_of((tmp_path / "c.md").read_text(), "ds", "nominal")[6] == "0.40"


def test_mixed_pipelines_refused(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    out = tmp_path / "comparison.md"
    res = invoke(
        "compare",
        str(runs["ds"][0]),
        str(runs["other"][0]),
        "-o",
        str(out),
        "--csv",
        str(tmp_path / "c.csv"),
    )
    assert res.exit_code == 1
    assert "different pipelines" in res.output and "other-pipeline" in res.output
    assert "Traceback" not in res.output
    assert not out.exists() and not (tmp_path / "c.csv").exists()


def test_missing_files_refused(tmp_path: Path) -> None:
    d = make_run_dir(tmp_path / "broken")
    (d / "events.parquet").unlink()
    out = tmp_path / "comparison.md"
    res = invoke("compare", str(d), "-o", str(out))
    assert res.exit_code == 1
    assert f"{d}: run directory is missing events.parquet" in res.output
    assert not out.exists()
    res = invoke("compare", str(tmp_path / "nowhere"), "-o", str(out))
    assert res.exit_code == 1 and "no such directory" in res.output
    assert not out.exists()


def test_golden_write_then_pass_then_fail(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    golden = tmp_path / "golden" / "metrics.toml"
    dirs = [str(p) for p in runs["ds"] + runs["dmp"]]
    res = invoke("compare", *dirs, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden))
    assert res.exit_code == 0, res.output
    g = read_golden(golden, GOLDEN_KEYS)
    e = g.row("ds", "nominal").metrics["force_rmse_n"]
    assert (e.mean, e.sd, e.n) == (pytest.approx(0.5), pytest.approx(0.1), 3)
    # k = 4 standard deviations of the difference of two means of 3 runs
    assert e.tolerance(3) == pytest.approx(4 * 0.1 * math.sqrt(2 / 3))
    assert e.tolerance(1) == pytest.approx(4 * 0.1 * math.sqrt(4 / 3))
    assert g.row("ds", "nominal").metrics["position_rmse_mm"].sd == pytest.approx(0.2)
    assert g.row("ds", "nominal").metrics["aborted_share"].mean == 0.0
    assert g.row("ds", "nominal").metrics["aborted_share"].tolerance(2) == 0.0
    assert "real_time_factor" not in g.row("ds", "nominal").metrics
    assert "resume_distance_mm" not in g.row("ds", "nominal").metrics
    assert "abort_time_s" not in g.row("ds", "nominal").metrics
    assert "make golden-update" in golden.read_text()

    res = invoke("compare", *dirs, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output
    assert re.search(r"(\d+) of \1 checks within tolerance", res.output)

    # A regression: force RMSE 1.6 N instead of 0.5 N.
    bad = [str(p) for p in runs["degraded"] + runs["dmp"]]
    res = invoke("compare", *bad, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1
    assert re.search(
        r"FAIL ds/nominal force_rmse_n \[force RMSE \(N\)\]: measured 1\.6 "
        r"\(mean of 3\), expected 0\.5 ± 0\.327 \(off by \+1\.1",
        res.output,
    ), res.output
    assert "position_rmse_mm" not in res.output  # unchanged metrics pass silently
    assert "make golden-update" in res.output
    assert "Traceback" not in res.output


def test_golden_tolerance_shrinks_with_the_seed_spread(tmp_path: Path) -> None:
    """A shift of 2.5 sd passes with a wide spread and fails once the spread is small."""

    def rows(name: str, values: list[float]) -> list[str]:
        return [
            str(
                make_run_dir(
                    tmp_path / f"{name}-{i}", "ds", "nominal", seed=i, overrides={"force_rmse_n": v}
                )
            )
            for i, v in enumerate(values)
        ]

    golden = tmp_path / "g.toml"
    base = rows("base", [0.4, 0.5, 0.6, 0.5, 0.4, 0.6])  # sd 0.089
    assert (
        invoke(
            "compare", *base, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    shifted = rows("shift", [0.7, 0.72])  # +0.21 = 2.4 sd
    res = invoke("compare", *shifted, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output  # tolerance 0.21 x 4 x 0.645
    tight = rows("tight", [0.50, 0.501, 0.499, 0.5, 0.5005, 0.4995])
    assert (
        invoke(
            "compare", *tight, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    res = invoke(
        "compare",
        *rows("near", [0.52, 0.52]),
        "-o",
        str(tmp_path / "c.md"),
        "--golden",
        str(golden),
    )
    assert res.exit_code == 1 and "FAIL ds/nominal force_rmse_n" in res.output


def test_golden_aborted_run_and_missing_row_fail(
    runs: dict[str, list[Path]], tmp_path: Path
) -> None:
    golden = tmp_path / "metrics.toml"
    dirs = [str(p) for p in runs["ds"] + runs["dmp"]]
    assert (
        invoke(
            "compare", *dirs, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    res = invoke(
        "compare",
        *[str(p) for p in runs["ds"] + runs["aborted"]],
        "-o",
        str(tmp_path / "c.md"),
        "--golden",
        str(golden),
    )
    assert res.exit_code == 1
    assert "FAIL ds/nominal aborted_share" in res.output
    assert (
        "FAIL ds/nominal: a run stopped for a reason the golden row does not list: "
        "contact force 52.1 N over the sensor range (50 N)" in res.output
    )
    assert "FAIL dmp/interaction: the golden file expects this row" in res.output


def test_golden_abort_rows_check_when_and_why(tmp_path: Path) -> None:
    def stops(name: str, reason: str, ends: list[float]) -> list[str]:
        out = []
        for i, end in enumerate(ends):
            d = make_run_dir(
                tmp_path / f"{name}-{i}",
                "dmp",
                "interaction",
                seed=i,
                aborted=True,
                abort_reason=reason.format(40 + i),
                overrides={"duration_s": end},
            )
            out.append(str(d))
        return out

    golden = tmp_path / "g.toml"
    made = stops("made", "contact force {} N over the sensor range (50 N)", [12.6, 13.0, 13.4])
    assert (
        invoke(
            "compare", *made, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    text = golden.read_text()
    assert 'abort_reasons = ["contact force # N over the sensor range (# N)"]' in text
    assert "abort_time_s = { mean = 13.0, sd = 0.4, n = 3" in text
    # same kind of stop, other numbers, about the same time: passes
    same = stops("same", "contact force {} N over the sensor range (50 N)", [12.9, 13.1])
    res = invoke("compare", *same, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output
    # the same stop 5 s earlier fails on the time
    early = stops("early", "contact force {} N over the sensor range (50 N)", [8.0, 8.1])
    res = invoke("compare", *early, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1 and "FAIL dmp/interaction abort_time_s" in res.output
    # another cause at the same time fails on the reason
    other = stops("other", "no progress along the demo for {} s (stuck at sample 3)", [12.9, 13.1])
    res = invoke("compare", *other, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1
    assert "a run stopped for a reason the golden row does not list: no progress" in res.output


def test_golden_refuses_stale_runs_and_another_pipeline(
    runs: dict[str, list[Path]], tmp_path: Path
) -> None:
    golden = tmp_path / "g.toml"
    dirs = [str(p) for p in runs["ds"]]
    assert (
        invoke(
            "compare", *dirs, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    stale = [
        str(
            make_run_dir(
                tmp_path / f"stale-{i}",
                "ds",
                "nominal",
                seed=i,
                overrides={"force_rmse_n": 0.4 + 0.1 * i, "position_rmse_m": 0.0010 + 0.0002 * i},
                code_sha256="0" * 64,
            )
        )
        for i in range(3)
    ]
    res = invoke("compare", *stale, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1
    assert "FAIL 3 of 3 run(s) were not made by the installed code" in res.output
    res = invoke(
        "compare",
        *stale,
        "-o",
        str(tmp_path / "c.md"),
        "--golden",
        str(golden),
        "--allow-code-change",
    )
    assert res.exit_code == 0, res.output
    other = [
        str(
            make_run_dir(
                tmp_path / f"other-{i}",
                "ds",
                "nominal",
                seed=i,
                overrides={"force_rmse_n": 0.4 + 0.1 * i, "position_rmse_m": 0.0010 + 0.0002 * i},
                pipeline_sha256="b" * 64,
            )
        )
        for i in range(3)
    ]
    res = invoke("compare", *other, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1
    assert "FAIL the golden file was made from pipeline sha256 aaaaaaaaaaaa" in res.output
    assert "--allow-pipeline-change" in res.output
    res = invoke(
        "compare",
        *other,
        "-o",
        str(tmp_path / "c.md"),
        "--golden",
        str(golden),
        "--allow-pipeline-change",
    )
    assert res.exit_code == 0, res.output


def test_golden_records_its_environment_and_names_what_differs(
    runs: dict[str, list[Path]], tmp_path: Path
) -> None:
    golden = tmp_path / "g.toml"
    dirs = [str(p) for p in runs["ds"]]
    res = invoke("compare", *dirs, "-o", str(tmp_path / "c.md"), "--write-golden", str(golden))
    assert res.exit_code == 0, res.output
    here = environment()
    assert read_golden(golden, GOLDEN_KEYS).meta["environment"] == here
    res = invoke("compare", *dirs, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0 and "environment differs" not in res.output, res.output
    # the same figures from another engine: passes, and says which versions differ
    moved = {**here, "mujoco": "9.9.9", "cpu": "Another CPU"}

    def three_runs(name: str, force: float) -> list[str]:
        return [
            str(
                make_run_dir(
                    tmp_path / f"{name}-{i}",
                    "ds",
                    "nominal",
                    seed=i,
                    overrides={
                        "force_rmse_n": force + 0.1 * i,
                        "position_rmse_m": 0.0010 + 0.0002 * i,
                    },
                    environment=moved,
                )
            )
            for i in range(3)
        ]

    other = three_runs("env", 0.4)
    res = invoke("compare", *other, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output
    line = next(x for x in res.output.splitlines() if "environment differs" in x)
    assert f"mujoco 9.9.9 (golden {here['mujoco']})" in line
    assert f"cpu Another CPU (golden {here['cpu']})" in line and "numpy" not in line
    # and before the first FAIL line when the figures move as well
    worse = three_runs("env-bad", 1.6)
    res = invoke("compare", *worse, "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 1
    lines = res.output.splitlines()
    first_fail = next(i for i, x in enumerate(lines) if "FAIL" in x)
    env_line = next(i for i, x in enumerate(lines) if "environment differs" in x)
    assert env_line < first_fail and "mujoco 9.9.9" in lines[env_line]
    # a golden file without an environment says so
    bare = tmp_path / "bare.toml"
    bare.write_text(
        "\n".join(x for x in golden.read_text().splitlines() if not x.startswith("environment"))
    )
    res = invoke("compare", *dirs, "-o", str(tmp_path / "c.md"), "--golden", str(bare))
    assert res.exit_code == 0 and "records no environment" in res.output, res.output
    assert "environment differs" not in res.output
    # runs of two environments make no golden file
    res = invoke(
        "compare", dirs[0], other[1], "-o", str(tmp_path / "c2.md"), "--write-golden",
        str(tmp_path / "mixed.toml"),
    )  # fmt: skip
    assert res.exit_code == 1 and "different environments" in res.output, res.output
    assert not (tmp_path / "mixed.toml").exists()


def test_golden_file_errors(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    golden = tmp_path / "metrics.toml"
    head = (
        '[meta]\nschema = "golden-metrics/2"\n\n[[rows]]\nplanner = "ds"\n'
        'scenario = "nominal"\n[rows.metrics]\n'
    )
    golden.write_text(head + "speed = { mean = 1, sd = 0.1, n = 3 }\n")
    out = tmp_path / "c.md"
    res = invoke("compare", str(runs["ds"][0]), "-o", str(out), "--golden", str(golden))
    assert res.exit_code == 1
    assert "unknown metric rows[0].metrics.speed" in res.output
    assert not out.exists()
    golden.write_text(head + "force_rmse_n = { mean = 1, sd = -1, n = 3 }\n")
    res = invoke("compare", str(runs["ds"][0]), "-o", str(out), "--golden", str(golden))
    assert res.exit_code == 1 and "sd and floor must be >= 0" in res.output
    golden.write_text(head + "force_rmse_n = { mean = nan, sd = 1, n = 3 }\n")
    res = invoke("compare", str(runs["ds"][0]), "-o", str(out), "--golden", str(golden))
    assert res.exit_code == 1 and "rows[0].metrics.force_rmse_n.mean must be finite" in res.output
    golden.write_text(
        head.replace("/2", "/1") + "force_rmse_n = { expected = 1, tolerance = 0.1 }\n"
    )
    res = invoke("compare", str(runs["ds"][0]), "-o", str(out), "--golden", str(golden))
    assert res.exit_code == 1 and "meta.schema must be 'golden-metrics/2'" in res.output
    res = invoke(
        "compare", str(runs["ds"][0]), "-o", str(out), "--golden", str(tmp_path / "none.toml")
    )
    assert res.exit_code == 1 and "no such golden-metrics file" in res.output


def test_usage_errors(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    res = invoke(
        "compare",
        str(runs["ds"][0]),
        "-o",
        str(tmp_path / "c.md"),
        "--golden",
        str(tmp_path / "a.toml"),
        "--write-golden",
        str(tmp_path / "b.toml"),
    )
    assert res.exit_code == 2 and "not both" in res.output
    res = invoke("compare", "-o", str(tmp_path / "c.md"))
    assert res.exit_code == 2 and "Missing argument 'RUN_DIRS...'" in res.output
    res = invoke(
        "compare", str(runs["ds"][0]), "-o", str(tmp_path / "c.md"), "--tolerance-factor", "0"
    )
    assert res.exit_code == 2 and "--tolerance-factor" in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "c.md").exists()


def test_run_given_twice_refused(runs: dict[str, list[Path]], tmp_path: Path) -> None:
    out = tmp_path / "c.md"
    res = invoke("compare", str(runs["ds"][0]), str(runs["ds"][0]) + "/", "-o", str(out))
    assert res.exit_code == 1 and "given twice" in res.output
    assert not out.exists()


def test_directory_of_repeats_is_expanded(tmp_path: Path) -> None:
    for k in range(2):
        make_run_dir(
            tmp_path / "ds-nominal" / f"rep-{k:02d}",
            seed=k,
            overrides={"force_rmse_n": 0.4 + 0.2 * k},
        )
    (tmp_path / "ds-nominal" / "repeats.json").write_text("{}")
    out = tmp_path / "c.md"
    res = invoke("compare", str(tmp_path / "ds-nominal"), "-o", str(out))
    assert res.exit_code == 0, res.output
    assert row_of(out.read_text(), "ds", "nominal")[2:7] == [
        "2",
        "0",
        "1.00 ± 0.00",
        "0.00 ± 0.00",
        "0.50 ± 0.14",
    ]
    res = invoke("compare", str(tmp_path), "-o", str(out))  # no run dirs directly below
    assert res.exit_code == 1 and "missing run.parquet" in res.output


def test_golden_rare_stop_not_drawn_checks_the_share_not_the_time(tmp_path: Path) -> None:
    # 1 of 10 runs stopped when the golden file was made; a 2-run check without a stop passes
    # on the aborted share, and the abort time is noted, not failed
    made = [
        make_run_dir(
            tmp_path / f"m{i}",
            "offline",
            "free-start",
            seed=i,
            aborted=i == 9,
            abort_reason="contact force 50.1 N over the sensor range (50 N)" if i == 9 else None,
            overrides={"duration_s": 18.5 if i == 9 else 20.0},
        )
        for i in range(10)
    ]
    golden = tmp_path / "g.toml"
    assert (
        invoke(
            "compare", *map(str, made), "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
        ).exit_code
        == 0
    )
    fresh = [
        make_run_dir(
            tmp_path / f"f{i}", "offline", "free-start", seed=i, overrides={"duration_s": 20.0}
        )
        for i in range(2)
    ]
    res = invoke("compare", *map(str, fresh), "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output
    assert "no run stopped, abort time not checked" in res.output
    # every run stopping when none did is still a failure (the share)
    all_stop = [
        make_run_dir(
            tmp_path / f"s{i}",
            "offline",
            "free-start",
            seed=i,
            aborted=True,
            abort_reason="contact force 60.0 N over the sensor range (50 N)",
            overrides={"duration_s": 18.5},
        )
        for i in range(10)
    ]
    res = invoke(
        "compare", *map(str, all_stop), "-o", str(tmp_path / "c.md"), "--golden", str(golden)
    )
    assert res.exit_code == 1 and "aborted_share" in res.output


def test_golden_metric_of_some_runs_only_is_noted_when_a_short_check_has_none(
    tmp_path: Path,
) -> None:
    # 1 of 10 golden runs saw an interaction and has a resume distance; a 2-run check whose
    # runs saw none cannot measure it: noted, not failed. Absent where every golden run had
    # it, it still fails.
    def resumed(d: float) -> dict[str, object]:
        return {"n_interactions": 1, "resume_distances_m": [d], "resume_distance_max_m": d}

    none: dict[str, object] = {"n_interactions": 0, "resume_distances_m": []}
    made = [
        make_run_dir(
            tmp_path / f"m{i}",
            "ds",
            "free-start",
            seed=i,
            overrides=resumed(0.004) if i == 3 else none,
        )
        for i in range(10)
    ]
    golden = tmp_path / "g.toml"
    res = invoke(
        "compare", *map(str, made), "-o", str(tmp_path / "c.md"), "--write-golden", str(golden)
    )
    assert res.exit_code == 0, res.output
    fresh = [
        make_run_dir(tmp_path / f"f{i}", "ds", "free-start", seed=i, overrides=none)
        for i in range(2)
    ]
    res = invoke("compare", *map(str, fresh), "-o", str(tmp_path / "c.md"), "--golden", str(golden))
    assert res.exit_code == 0, res.output
    assert (
        "resume_distance_mm not measured in these runs (the golden file has it from 1 of its 10"
        in res.output
    )
    always = [
        make_run_dir(tmp_path / f"a{i}", "ds", "free-start", seed=i, overrides=resumed(0.004))
        for i in range(10)
    ]
    golden2 = tmp_path / "g2.toml"
    res = invoke(
        "compare", *map(str, always), "-o", str(tmp_path / "c.md"), "--write-golden", str(golden2)
    )
    assert res.exit_code == 0, res.output
    res = invoke(
        "compare", *map(str, fresh), "-o", str(tmp_path / "c.md"), "--golden", str(golden2)
    )
    assert (
        res.exit_code == 1
        and "resume_distance_mm" in res.output
        and "no value measured" in res.output
    )


def test_golden_row_that_often_stops_all_stopped_checks_the_share(tmp_path: Path) -> None:
    # 5 of 10 runs stopped when the golden file was made; a 2-run check in which both stop
    # has no completed run to measure: its metrics are noted, the aborted share is checked
    reason = "contact force 55.0 N over the sensor range (50 N)"
    made = [
        make_run_dir(
            tmp_path / f"m{i}",
            "ds",
            "interaction",
            seed=i,
            aborted=i % 2 == 1,
            abort_reason=reason if i % 2 == 1 else None,
            overrides={"duration_s": 1.5 if i % 2 == 1 else 12.0},
        )
        for i in range(10)
    ]
    golden = tmp_path / "g.toml"
    args = ("-o", str(tmp_path / "c.md"))
    assert invoke("compare", *map(str, made), *args, "--write-golden", str(golden)).exit_code == 0
    both_stop = [
        make_run_dir(
            tmp_path / f"f{i}",
            "ds",
            "interaction",
            seed=i,
            aborted=True,
            abort_reason=reason,
            overrides={"duration_s": 1.5},
        )
        for i in range(2)
    ]
    res = invoke("compare", *map(str, both_stop), *args, "--golden", str(golden))
    assert res.exit_code == 0, res.output
    assert "every run stopped, so position_rmse_mm" in res.output
    assert res.output.count("every run stopped") == 1  # one note for the row
    # a row whose golden runs never stopped still fails when every run stops
    never = [make_run_dir(tmp_path / f"n{i}", "ds", "nominal", seed=i) for i in range(10)]
    golden2 = tmp_path / "g2.toml"
    assert invoke("compare", *map(str, never), *args, "--write-golden", str(golden2)).exit_code == 0
    stops = [
        make_run_dir(
            tmp_path / f"s{i}",
            "ds",
            "nominal",
            seed=i,
            aborted=True,
            abort_reason=reason,
            overrides={"duration_s": 1.5},
        )
        for i in range(2)
    ]
    res = invoke("compare", *map(str, stops), *args, "--golden", str(golden2))
    assert res.exit_code == 1 and "aborted_share" in res.output
    assert "no value measured" in res.output  # and its metrics are failures, not notes
