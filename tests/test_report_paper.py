"""The paper's figures are data (report/paper_figures.py), read by report/paper.py, shown
by window (report/tables.py) and written to docs by scripts/paper_table.py."""

from __future__ import annotations

import ast
import importlib.util
import inspect
import math
from pathlib import Path
from types import ModuleType

import pytest
from run_dir_fakes import make_run_dir

from posedyn_cli.io.run_dir import read_run_dir
from posedyn_cli.report import paper_figures
from posedyn_cli.report.paper import PAPER_FIGURES, UNIT_SCALES, load_paper_figures
from posedyn_cli.report.statistics import Row, aggregate
from posedyn_cli.report.tables import paper_apart_table, paper_table

REPO = Path(__file__).resolve().parents[1]


def test_the_figures_module_holds_only_literals() -> None:
    tree = ast.parse(inspect.getsource(paper_figures))
    for node in tree.body:
        if isinstance(node, ast.Expr):  # the docstring
            continue
        assert isinstance(node, ast.Assign | ast.AnnAssign), ast.dump(node)
        assert node.value is not None
        names = {n.id for n in ast.walk(node.value) if isinstance(n, ast.Name)}
        # the windows shared by several figures are named strings of the same module
        assert names <= {"WHOLE_RUN", "WHOLE_PROCESS", "MOTION_START", "INDEPENDENT"}
        assert not any(isinstance(n, ast.Call) for n in ast.walk(node.value))


def test_every_figure_is_read_with_the_scale_of_its_unit() -> None:
    assert len(PAPER_FIGURES) == len(paper_figures.FIGURES) == 28
    for f, e in zip(PAPER_FIGURES, paper_figures.FIGURES, strict=True):
        assert f.scale == UNIT_SCALES[str(e["unit"])]
        assert f.source.endswith(("_m", "_rad", "_n", "_s", "end_reached")) or not f.source
    ds_orientation = PAPER_FIGURES[1]
    assert ds_orientation.source == "orientation_rmse_all_rad"
    assert ds_orientation.scale == 180.0 / math.pi


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"unit": "inch"}, "unit 'inch'"),
        ({"digits": -1}, "digits must be an int >= 0"),
        ({"digits": True}, "digits must be an int >= 0"),
        ({"figure": 3}, "figure must be a string"),
        ({"extra": "x"}, r"unknown keys \['extra'\]"),
        ({"source": ""}, "a compared figure needs its source and samples"),
        ({"samples": ""}, "a compared figure needs its source and samples"),
        ({"apart": "why", "versus": "dmp"}, "a figure listed apart has no versus or where"),
        ({"apart": 1}, "apart must be a string"),
    ],
)
def test_a_bad_entry_is_refused_by_index(change: dict[str, object], message: str) -> None:
    good = dict(paper_figures.FIGURES[0])
    with pytest.raises(ValueError, match=rf"paper figure 1: .*{message}"):
        load_paper_figures([good, {**good, **change}])
    missing = {k: v for k, v in good.items() if k != "source"}
    with pytest.raises(ValueError, match=r"paper figure 0: missing or unknown keys \['source'\]"):
        load_paper_figures([missing])


def test_the_windows_of_the_issue_are_the_papers() -> None:
    """Issue 20's four mixed windows, each now the paper's own."""
    by = {(f.planner, f.scenario, f.figure): f for f in PAPER_FIGURES}
    inter = by[("ds", "interaction", "max abs force error (N), and where")]
    assert inter.source == "max_force_error_independent_n"
    assert inter.where == "max_force_error_independent_at"
    dmp_max = by[("dmp", "nominal", "max abs force error (N)")]
    assert dmp_max.source == "max_force_error_process_n"
    assert by[("dmp", "interaction", "resume distance (mm)")].source == (
        "operator_resume_distance_max_m"
    )
    assert by[("ds", "free-start", "time to reach contact (s)")].apart
    assert not any(f.source == "coverage" for f in PAPER_FIGURES)


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> list[Row]:
    base = tmp_path_factory.mktemp("paper-table")
    dirs = []
    ds = [(0.01, 4.0, 0.9), (0.05, 5.0, 0.95), (0.02, 6.0, 1.0)]
    back = [[0.5, 0.7], [0.7, 0.9], [0.6, None]]
    for seed, (resume, force, at) in enumerate(ds):
        dirs.append(
            make_run_dir(
                base / "runs" / "ds-interaction" / f"rep-{seed:02d}",
                "ds",
                "interaction",
                seed=seed,
                overrides={
                    "operator_resume_distance_max_m": resume,
                    "max_force_error_independent_n": force,
                    "max_force_error_independent_at": at,
                    "release_to_recontact_s": back[seed],
                },
            )
        )
    for seed, (resume, end) in enumerate([(0.08, True), (0.03, False), (None, True)]):
        dirs.append(
            make_run_dir(
                base / "runs" / "dmp-interaction" / f"rep-{seed:02d}",
                "dmp",
                "interaction",
                seed=seed,
                overrides={"operator_resume_distance_max_m": resume, "end_reached": end},
            )
        )
    for seed, (mx, first) in enumerate([(3.0, 1.5), (4.0, 2.5)]):
        dirs.append(
            make_run_dir(
                base / "runs" / "dmp-nominal" / f"rep-{seed:02d}",
                "dmp",
                "nominal",
                seed=seed,
                overrides={"max_force_error_process_n": mx, "first_contact_time_s": first},
            )
        )
    dirs.append(
        make_run_dir(
            base / "runs" / "ds-free-start" / "rep-00",
            "ds",
            "free-start",
            overrides={"first_contact_time_s": 1.25},
        )
    )
    return aggregate([read_run_dir(d, load_tables=False) for d in dirs])


def cells(table: str, planner: str, scenario: str, figure: str) -> list[str]:
    for line in table.splitlines():
        c = [x.strip() for x in line.strip().strip("|").split(" | ")]
        if c[:3] == [planner, scenario, figure]:
            return c
    raise AssertionError(f"no row {planner}/{scenario}/{figure} in\n{table}")


def test_the_table_names_each_window_and_takes_ours_over_it(rows: list[Row]) -> None:
    table = paper_table(rows)
    assert table.splitlines()[0] == (
        "| planner | scenario | figure | paper | paper's window | ours over | ours | key |"
    )
    c = cells(table, "ds", "interaction", "max abs force error (N), and where")
    assert c[4] == "'when the robot executed a task independently' (Fig. 15)"
    assert c[5].startswith("execute, less each hand interaction from its grab to its recontact")
    assert c[6] == "5.00 ± 1.00, at 95 % of the path (sd 5 %)"
    assert c[7] == "`max_force_error_independent_n`"
    assert cells(table, "dmp", "nominal", "max abs force error (N)")[6] == "3.50 ± 0.71"
    # resume distances in mm; the DMP's run that never recontacted has none
    assert cells(table, "ds", "interaction", "resume distance (mm)")[6] == "26.7 ± 20.8"
    assert cells(table, "dmp", "interaction", "resume distance (mm)")[6] == "55.0 ± 35.4"
    # seed 0: 10 < 80 mm; seed 1: 50 > 30 mm; seed 2: the DMP never came back
    nearer = "recontacts nearer the release than the DMP (repeats)"
    assert cells(table, "ds", "interaction", nearer)[6] == "2/3 (paired by seed)"
    assert cells(table, "dmp", "interaction", "reaches the demo's end point (repeats)")[6] == "2/3"
    # a row without runs shows none; the apart figures are not in this table
    assert cells(table, "offline", "nominal", "force RMSE (N)")[6] == "—"
    assert "time to reach contact" not in table
    # no cell breaks the table
    lines = table.splitlines()
    assert all(line.count(" | ") == 7 for line in lines[:1] + lines[2:])


def test_the_apart_list_says_why_and_shows_ours_for_information(rows: list[Row]) -> None:
    table = paper_apart_table(rows)
    assert "why not compared" in table.splitlines()[0]
    c = cells(table, "ds", "free-start", "time to reach contact (s)")
    assert c[3] == "7" and c[5].startswith("another start pose and demo")
    assert c[6].startswith("1.25 (`first_contact_time_s`: run start to the first entry")
    assert cells(table, "ds", "free-start", "α when contact is reached")[6] == "—"
    # one value per interaction: each one's mean ± sd (the run that never came back: none)
    back = cells(table, "ds", "interaction", "release to recontact (s)")[6]
    assert back.startswith("0.60 ± 0.10 and 0.80 ± 0.14 (`release_to_recontact_s`: ")
    assert cells(table, "dmp", "interaction", "release to recontact (s)")[6] == "—"
    apart = [f for f in PAPER_FIGURES if f.apart]
    assert len(table.splitlines()) == 2 + len(apart) and len(apart) == 5
    lines = table.splitlines()
    assert all(line.count(" | ") == 6 for line in lines[:1] + lines[2:])


def _script() -> ModuleType:
    path = REPO / "scripts" / "paper_table.py"
    spec = importlib.util.spec_from_file_location("paper_table", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_script_writes_both_tables_and_names_its_command(
    rows: list[Row], tmp_path: Path
) -> None:
    build = rows[0].runs[0].path.parents[2]
    out = tmp_path / "paper-table.md"
    made = ["--made-by", "make paper REPEATS=2"]
    assert _script().main(["--build", str(build), "-o", str(out), *made]) == 0
    text = out.read_text()
    command = (
        f"python scripts/paper_table.py --build {build} -o {out} --made-by 'make paper REPEATS=2'"
    )
    assert text.startswith(f"<!-- {command} -->")
    assert "from 9 run(s) (made by `make paper REPEATS=2`) of pipeline" in text
    assert "## Figures compared, each in the paper's window" in text
    assert "## Figures that cannot be compared, and why" in text
    assert "| ds | interaction | 3 | 3 | 0 | 0 |" in text
    assert paper_table(rows) in text and paper_apart_table(rows) in text


def test_the_script_refuses_a_build_without_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t.md"
    assert _script().main(["--build", str(tmp_path / "none"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --build {tmp_path / 'none'}: no run directories")
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_the_script_refuses_an_output_in_a_missing_directory(
    rows: list[Row], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    build = rows[0].runs[0].path.parents[2]
    out = tmp_path / "missing" / "t.md"
    assert _script().main(["--build", str(build), "-o", str(out)]) == 2
    assert capsys.readouterr().err.startswith(f"error: -o {out}: directory")
