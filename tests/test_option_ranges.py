"""Every command-line number has a physical range; malformed inputs are one-line errors.

Issue 23, audit cases 5 (absurd finite numbers on the command line) and 6 (malformed
templates, mold-pose files, STLs and metrics.json), each as a named test; then Hypothesis
property tests over every ranged option of the command tree: in-process through the
option's click type (many examples, fast), and through the CLI on a few commands (exit 2,
one line, no traceback, nothing written).
"""

from __future__ import annotations

import json
import math
import re
import struct
import tempfile
from collections.abc import Iterator
from pathlib import Path

import click
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner, Result
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from run_dir_fakes import make_run_dir
from test_import_rtde import write_rtde_csv

from posedyn_cli.cli import cli
from posedyn_cli.commands.options import FiniteFloat, RangedFloat, RangedList
from posedyn_cli.config import load_pipeline
from posedyn_cli.ranges import Range
from posedyn_cli.stages.pipeline_tables import check_pipeline
from posedyn_cli.workspace import CONTROL_PERIOD, POSITION, ROTATION, TOOL_OFFSET

REPO = Path(__file__).resolve().parents[1]
DEMO1 = REPO / "datasets" / "demos" / "layup-demo1.parquet"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
STL = REPO / "datasets" / "mold.stl"
LAYUP = REPO / "pipelines" / "layup.toml"


def invoke(args: list[str | Path]) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line_error(res: Result, code: int, *words: str) -> str:
    """The single stderr line of a refused command (no traceback, nothing on stdout)."""
    assert res.exit_code == code, (res.exit_code, res.output, res.exception)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.output and res.stdout == "", res.output
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ---------------------------------------------------------------- the audit's named cases
def _reproduce(out: Path, *extra: str) -> list[str | Path]:
    return [
        "reproduce",
        "--pipeline",
        LAYUP,
        "--demo",
        DEMO2,
        "--planner",
        "offline",
        "--scenario",
        "nominal",
        "-o",
        out,
        *extra,
    ]


def test_control_period_1e9_is_refused_with_its_range(tmp_path: Path) -> None:
    out = tmp_path / "run"
    line = one_line_error(
        invoke(_reproduce(out, "--control-period", "1e9")), 2, "'--control-period'"
    )
    assert CONTROL_PERIOD.describe() in line and CONTROL_PERIOD.why in line
    assert not out.exists()
    batch = ["reproduce-batch", "--pipeline", LAYUP, "--demo", DEMO2]
    sweep = ["sweep", "--pipeline", LAYUP, "--demo", DEMO2, "--planner", "offline"]
    for args in (
        [*batch, "--row", "offline", "nominal", "-", out],
        [*sweep, "--scenario", "nominal", "-o", out],
    ):
        res = invoke([*args, "--control-period", "1e9"])
        one_line_error(res, 2, "'--control-period'", CONTROL_PERIOD.describe())
        assert not out.exists()


def test_mold_pose_1e300_is_refused_with_its_range(tmp_path: Path) -> None:
    out = tmp_path / "run"
    line = one_line_error(
        invoke(_reproduce(out, "--mold-pose", "1e300,0,0,0,0,0")), 2, "'--mold-pose'"
    )
    assert "x is 1e+300" in line and POSITION.describe() in line
    one_line_error(
        invoke(_reproduce(out, "--mold-pose", "0.5,0,0,0,0,1e300")), 2, "rz", ROTATION.describe()
    )
    # each component within pi, the vector longer: still not a rotation of at most pi
    one_line_error(invoke(_reproduce(out, "--mold-pose", "0.5,0,0,3,3,0")), 2, "at most pi")
    assert not out.exists()
    pipe = tmp_path / "p.toml"
    res = invoke(["init-pipeline", DEMO2, "--mold", STL, "-o", pipe, "--mold-pose", "1e300,0,0"])
    one_line_error(res, 2, "'--mold-pose'", POSITION.describe())
    assert not pipe.exists()


def test_normals_mold_position_1e300_is_refused_with_its_range(tmp_path: Path) -> None:
    out = tmp_path / "ref.parquet"
    res = invoke(["normals", DEMO1, "--mold", STL, "-o", out, "--mold-position", "1e300,0,0"])
    one_line_error(res, 2, "'--mold-position'", "x is 1e+300", POSITION.describe())
    res = invoke(["normals", DEMO1, "--mold", STL, "-o", out, "--mold-position", "0,0,-3"])
    one_line_error(res, 2, "'--mold-position'", "z is -3.0", POSITION.describe())
    assert not out.exists()


def test_register_guess_1e300_is_refused_with_its_range(tmp_path: Path) -> None:
    out = tmp_path / "pose.json"
    res = invoke(["register", DEMO2, "--mold", STL, "-o", out, "--guess", "1e300,0,0"])
    one_line_error(res, 2, "'--guess'", "x is 1e+300", POSITION.describe())
    res = invoke(["register", DEMO2, "--mold", STL, "-o", out, "--guess", "0.5,0,0,1e300"])
    one_line_error(res, 2, "'--guess'", "yaw_deg is 1e+300", "[-360, 360] deg")
    assert not out.exists()


def test_import_rtde_tool_offset_1e300_is_refused_with_its_range(tmp_path: Path) -> None:
    # the audit's case wrote "path length inf m" with exit 0; the CSV need not exist, as
    # the option is refused before the recording is read
    out = tmp_path / "demo.parquet"
    res = invoke(["import-rtde", tmp_path / "rec.csv", "-o", out, "--tool-offset", "1e300,0,0"])
    one_line_error(res, 2, "'--tool-offset'", "x is 1e+300", TOOL_OFFSET.describe())
    res = invoke(["import-rtde", tmp_path / "rec.csv", "-o", out, "--tool-offset", "0,0,0.1,4,0,0"])
    one_line_error(res, 2, "'--tool-offset'", "rx is 4.0", ROTATION.describe())
    assert not out.exists()


@pytest.mark.parametrize(
    ("column", "value", "words"),
    [
        ("actual_TCP_force_2", 1e300, "'actual_TCP_force_2' is 1e+300 at row 7"),
        ("actual_TCP_force_4", -2e4, "'actual_TCP_force_4' is -20000 at row 7"),
        ("actual_TCP_pose_0", 1e300, "from the base at row 7, expected metres within 10 m"),
    ],
)
def test_a_recording_with_absurd_numbers_is_a_data_error(
    tmp_path: Path, column: str, value: float, words: str
) -> None:
    csv = tmp_path / "rec.csv"
    write_rtde_csv(csv)
    df = pd.read_csv(csv)
    df.loc[7, column] = value
    df.to_csv(csv, index=False)
    out = tmp_path / "demo.parquet"
    one_line_error(invoke(["import-rtde", csv, "-o", out]), 1, f"{csv}:", words)
    assert not out.exists()
    df.loc[7, column] = df.loc[6, column]  # the same file without the bad value imports
    df.to_csv(csv, index=False)
    res = invoke(["import-rtde", csv, "-o", out, "--tool-offset", "0,0,0.1"])
    assert res.exit_code == 0 and out.exists(), res.output
    assert "path length inf" not in res.output


def test_the_library_checks_the_ranges_the_options_check() -> None:
    from posedyn_cli.errors import ConfigError
    from posedyn_cli.stages.import_rtde import ImportOptions, parse_tool_offset
    from posedyn_cli.stages.refixture import parse_mold_pose

    with pytest.raises(ConfigError, match=r"--tool-offset: y is 1e\+300"):
        parse_tool_offset("0,1e300,0")
    with pytest.raises(ConfigError, match="--tool-offset z"):
        ImportOptions(tool_offset=np.array([0.0, 0.0, 1e300, 0.0, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="--contact-force is 1e\\+300"):
        ImportOptions(contact_force=1e300)
    with pytest.raises(ConfigError, match=r"--mold-pose: mold pose: z is 1e\+300"):
        parse_mold_pose("0,0,1e300")
    assert parse_mold_pose("0.5,0,0.01") == ((0.5, 0.0, 0.01), (0.0, 0.0, 0.0))


# ------------------------------------------------------------ init-pipeline's templates
def _without_table(text: str, table: str) -> str:
    """``text`` without the ``[table]`` header and its keys (up to the next header)."""
    return re.sub(rf"(?ms)^\[{re.escape(table)}\]\n.*?(?=^\[)", "", text)


TEMPLATES = {
    "empty": (lambda t: "", "is empty"),
    "invalid TOML": (lambda t: t + "\n[mold\n", "not valid TOML"),
    "not UTF-8": (lambda t: "\udcff", "not UTF-8"),
    "no [mold]": (lambda t: _without_table(t, "mold"), "has no [mold] table"),
    "unknown key": (
        lambda t: t.replace("\nfriction = ", "\nfrictoin = ", 1),
        "unknown key cell.frictoin",
    ),
    "unknown table": (lambda t: t + "\n[bogus]\nx = 1\n", "unknown table [bogus]"),
    "value out of range": (
        lambda t: re.sub(r"(?m)^tool_mass = .*$", "tool_mass = 1e308", t, count=1),
        "cell.tool_mass",
    ),
}


@pytest.mark.parametrize("case", TEMPLATES)
def test_a_bad_template_is_a_one_line_config_error_and_writes_nothing(
    tmp_path: Path, case: str
) -> None:
    make, words = TEMPLATES[case]
    text = make(LAYUP.read_text(encoding="utf-8"))
    assert text != LAYUP.read_text(encoding="utf-8")  # the case did change the template
    tpl = tmp_path / "template.toml"
    tpl.write_bytes(text.encode("utf-8", "surrogateescape"))
    out = tmp_path / "pipe.toml"
    res = invoke(
        ["init-pipeline", DEMO2, "--mold", STL, "-o", out, "--mold-pose", "0.5,0,0"]
        + ["--template", tpl]
    )
    one_line_error(res, 2, str(tpl), words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["template.toml"]


def test_the_written_pipeline_loads_in_every_stage(tmp_path: Path) -> None:
    # a template whose first line is a key (no title comment) keeps that key
    tpl = tmp_path / "template.toml"
    text = re.sub(r"\A(?:\s*#.*\n|\s*\n)*", "", LAYUP.read_text(encoding="utf-8"))
    assert text.startswith("[mold]")
    tpl.write_text(text)
    out = tmp_path / "pipe.toml"
    res = invoke(
        ["init-pipeline", DEMO2, "--mold", STL, "-o", out, "--mold-pose", "0.5,0.01,0"]
        + ["--template", tpl]
    )
    assert res.exit_code == 0, res.output
    pipeline = load_pipeline(out)
    check_pipeline(pipeline)
    assert pipeline.data["mold"]["position"] == [0.5, 0.01, 0.0]
    # the pipeline's one control period is [cell]'s (the template has no [reproduce] one)
    assert pipeline.data["cell"]["control_period"] == 0.002
    assert "control_period" not in pipeline.data["reproduce"]


# ------------------------------------------------------------------ --mold-pose files
POSE_FILES = {
    "a JSON list": ("[0.5, 0, 0]", "a JSON list, expected an object"),
    "not JSON": ("{position", "not JSON"),
    "position 1e300": (
        {"schema": "mold-pose/1", "position": [1e300, 0, 0], "rotation": [0, 0, 0]},
        "x is 1e+300",
    ),
    "rotation NaN": (
        '{"schema": "mold-pose/1", "position": [0.5, 0, 0], "rotation": [0, NaN, 0]}',
        "ry is nan",
    ),
    "position of strings": (
        {"schema": "mold-pose/1", "position": ["0.5", 0, 0], "rotation": [0, 0, 0]},
        "expected a list of 3 numbers",
    ),
    "another schema": ({"schema": "pose/9", "position": [0, 0, 0]}, "schema 'pose/9'"),
}


@pytest.mark.parametrize("case", POSE_FILES)
def test_a_bad_mold_pose_file_is_a_one_line_usage_error(tmp_path: Path, case: str) -> None:
    body, words = POSE_FILES[case]
    pose = tmp_path / "pose.json"
    pose.write_text(body if isinstance(body, str) else json.dumps(body))
    run = tmp_path / "run"
    one_line_error(invoke(_reproduce(run, "--mold-pose", str(pose))), 2, "'--mold-pose'", words)
    pipe = tmp_path / "pipe.toml"
    res = invoke(["init-pipeline", DEMO2, "--mold", STL, "-o", pipe, "--mold-pose", pose])
    one_line_error(res, 2, "'--mold-pose'", words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pose.json"]


# ------------------------------------------------------------------------- broken STLs
def _binary_stl(triangles: np.ndarray, count: int | None = None) -> bytes:
    rec = np.zeros(len(triangles), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = triangles
    n = len(triangles) if count is None else count
    return b"binary STL".ljust(80, b" ") + struct.pack("<I", n) + rec.tobytes()


def _square() -> np.ndarray:
    """Two triangles of a 0.3 m square at the mold's place (in {M})."""
    a, b, c, d = (0, 0, 0), (0.3, 0, 0), (0.3, 0.3, 0), (0, 0.3, 0)
    return np.array([[a, b, c], [a, c, d]], dtype=np.float32)


def _nan_vertex() -> bytes:
    tri = _square()
    tri[1, 2, 1] = np.nan
    return _binary_stl(tri)


STLS = {
    "a NaN vertex": (_nan_vertex, "vertex [0.0, nan, 0.0] of triangle 1"),
    "a vertex 1 km out": (
        lambda: _binary_stl(_square() * np.float32(4000.0)),
        "within 100 m",
    ),
    "a lying triangle count": (
        lambda: _binary_stl(_square(), count=7),
        "declares 7 triangles (434 bytes) but the file has 184 bytes",
    ),
    "a lying count, header 'solid'": (
        lambda: b"solid" + _binary_stl(_square(), count=7)[5:],
        "not ASCII STL text",
    ),
    "a NaN vertex in ASCII": (
        lambda: (
            b"solid m\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.3 0 0\n"
            b"   vertex 0.3 nan 0\n  endloop\n endfacet\nendsolid m\n"
        ),
        "vertex [0.3, nan, 0.0] of triangle 0",
    ),
}


@pytest.mark.parametrize("case", STLS)
def test_a_broken_stl_is_a_data_error_naming_the_stl(tmp_path: Path, case: str) -> None:
    make, words = STLS[case]
    stl = tmp_path / "mold.stl"
    stl.write_bytes(make())
    out = tmp_path / "ref.parquet"
    res = invoke(["normals", DEMO1, "--mold", stl, "-o", out])
    line = one_line_error(res, 1, f"{stl}:", words)
    assert "charset" not in line and "demo" not in line.split(":", 2)[-1]
    pose = tmp_path / "pose.json"
    one_line_error(invoke(["register", DEMO2, "--mold", stl, "-o", pose]), 1, f"{stl}:", words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mold.stl"]


def test_a_good_binary_stl_still_loads(tmp_path: Path) -> None:
    from posedyn_cli.geometry.mold import MoldSurface

    stl = tmp_path / "square.stl"
    stl.write_bytes(_binary_stl(_square()))
    mold = MoldSurface.from_stl(stl)
    assert mold.n_faces == 2 and np.allclose(mold.bounds[1], [0.3, 0.3, 0.0])


# ------------------------------------------------------------- metrics.json for golden
def _runs(base: Path, n: int = 3) -> list[Path]:
    return [make_run_dir(base / f"rep-{k:02d}", seed=k) for k in range(n)]


@pytest.mark.parametrize("value", [None, math.nan])
def test_a_null_rmse_in_metrics_json_refuses_write_golden(tmp_path: Path, value: object) -> None:
    dirs = _runs(tmp_path / "runs")
    m = dirs[1] / "metrics.json"
    doc = json.loads(m.read_text())
    doc["position_rmse_m"] = value
    doc["orientation_rmse_rad"] = value
    m.write_text(json.dumps(doc))  # NaN is written as the literal NaN, None as null
    out, golden = tmp_path / "c.md", tmp_path / "golden.toml"
    res = invoke(["compare", *dirs, "-o", out, "--write-golden", golden])
    one_line_error(res, 1, f"{m}:", "'position_rmse_m'", "position_rmse_mm of ds/nominal")
    assert not out.exists() and not golden.exists()


def test_complete_metrics_still_write_golden(tmp_path: Path) -> None:
    from posedyn_cli.io.golden import read_golden
    from posedyn_cli.stages.compare import GOLDEN_KEYS

    dirs = _runs(tmp_path / "runs")
    out, golden = tmp_path / "c.md", tmp_path / "golden.toml"
    res = invoke(["compare", *dirs, "-o", out, "--write-golden", golden])
    assert res.exit_code == 0, res.output
    (row,) = read_golden(golden, GOLDEN_KEYS).rows
    # no interaction in these runs: the resume distance is the one metric left out
    assert "resume_distance_mm" not in row.metrics
    assert {"position_rmse_mm", "orientation_rmse_deg", "force_rmse_n"} <= set(row.metrics)
    assert row.metrics["position_rmse_mm"].n == 3


# ---------------------------------------------------------------- the option table
def _commands() -> Iterator[tuple[str, click.Command]]:
    ctx = click.Context(cli)
    for name in cli.list_commands(ctx):
        cmd = cli.get_command(ctx, name)
        assert cmd is not None
        yield name, cmd


def _float_like(p: click.Parameter) -> bool:
    return isinstance(p.type, FiniteFloat | click.types.FloatParamType | click.FloatRange)


COMMANDS = dict(_commands())
RANGED: list[tuple[str, click.Option]] = [
    (name, p)
    for name, cmd in COMMANDS.items()
    for p in cmd.params
    if isinstance(p, click.Option) and isinstance(p.type, RangedFloat)
]
LISTS: list[tuple[str, click.Option]] = [
    (name, p)
    for name, cmd in COMMANDS.items()
    for p in cmd.params
    if isinstance(p, click.Option) and isinstance(p.type, RangedList)
]


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_float_option_has_a_physical_range(name: str) -> None:
    params = [p for p in COMMANDS[name].params if isinstance(p, click.Option)]
    loose = [p.opts[-1] for p in params if _float_like(p) and not isinstance(p.type, RangedFloat)]
    assert not loose, f"{name}: float options without a Range: {loose}"
    ints = [p for p in params if isinstance(p.type, click.types.IntParamType)]
    unbounded = [p.opts[-1] for p in ints if not isinstance(p.type, click.IntRange)]
    assert not unbounded, f"{name}: int options without bounds: {unbounded}"
    for p in ints:
        assert isinstance(p.type, click.IntRange) and p.type.min is not None
        assert p.type.max is not None, (name, p.opts)


def test_the_table_holds_the_audits_options() -> None:
    ranged = {(n, p.opts[-1]) for n, p in RANGED}
    assert {
        ("reproduce", "--control-period"),
        ("reproduce-batch", "--control-period"),
        ("sweep", "--control-period"),
        ("import-rtde", "--rate"),
        ("register", "--max-residual"),
        ("compare", "--tolerance-factor"),
        ("normals", "--max-distance"),
    } <= ranged
    lists = {(n, p.opts[-1]) for n, p in LISTS}
    assert {
        ("normals", "--mold-position"),
        ("register", "--guess"),
        ("import-rtde", "--tool-offset"),
    } <= lists
    for _, p in RANGED:
        rng = p.type.range  # type: ignore[attr-defined]
        assert rng.why and math.isfinite(rng.min) and math.isfinite(rng.max)
        # the default (if any) lies in its own range
        if p.default is not None and not callable(p.default):
            assert rng.contains(float(p.default)), (p.opts, p.default)


# --------------------------------------------------------------- property tests
def _inside(rng: Range) -> st.SearchStrategy[float]:
    return st.floats(
        rng.min,
        rng.max,
        exclude_min=rng.min_open,
        exclude_max=rng.max_open,
        allow_nan=False,
        allow_infinity=False,
    )


def _outside(rng: Range) -> st.SearchStrategy[float]:
    """NaN, ±inf, ±1e300, the bounds themselves when open, just past them, far past them."""
    edges = [math.nextafter(rng.max, math.inf), math.nextafter(rng.min, -math.inf)]
    edges += [rng.min] if rng.min_open else []
    edges += [rng.max] if rng.max_open else []
    far = st.floats(min_value=rng.max, exclude_min=True, allow_infinity=False) | st.floats(
        max_value=rng.min, exclude_max=True, allow_infinity=False
    )
    return st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, *edges]) | far


def _text(x: float) -> str:
    return repr(x) if math.isfinite(x) else {"nan": "nan", "inf": "inf", "-inf": "-inf"}[str(x)]


IDS = [f"{n} {p.opts[-1]}" for n, p in RANGED]
OPTION = st.sampled_from(RANGED)


@settings(deadline=None, derandomize=True, max_examples=5000)
@given(option=OPTION, data=st.data())
def test_a_value_inside_the_range_is_accepted(option, data) -> None:
    name, p = option
    rng: Range = p.type.range
    x = data.draw(_inside(rng))
    ctx = click.Context(COMMANDS[name])
    assert p.type.convert(_text(x), p, ctx) == x
    assert p.type.convert(x, p, ctx) == x


@settings(deadline=None, derandomize=True, max_examples=5000)
@given(option=OPTION, data=st.data())
def test_a_value_outside_the_range_is_a_one_line_usage_error(option, data) -> None:
    name, p = option
    rng: Range = p.type.range
    x = data.draw(_outside(rng))
    assert not rng.contains(x)
    ctx = click.Context(COMMANDS[name])
    with pytest.raises(click.BadParameter) as info:
        p.type.convert(_text(x), p, ctx)
    msg = info.value.format_message()
    assert "\n" not in msg and rng.describe() in msg and rng.why in msg
    assert f"'{p.opts[-1]}'" in msg or p.opts[-1] in msg


LIST_OPTION = st.sampled_from(LISTS)


@settings(deadline=None, derandomize=True, max_examples=2000)
@given(option=LIST_OPTION, data=st.data())
def test_a_comma_list_is_checked_component_by_component(option, data) -> None:
    name, p = option
    t: RangedList = p.type  # type: ignore[assignment]
    n = data.draw(st.sampled_from(sorted(t.lengths)))
    values = [data.draw(_inside(r)) for r in t.ranges[:n]]
    ctx = click.Context(COMMANDS[name])
    assert t.convert(",".join(map(repr, values)), p, ctx) == tuple(values)
    k = data.draw(st.integers(0, n - 1))
    values[k] = data.draw(_outside(t.ranges[k]))
    with pytest.raises(click.BadParameter) as info:
        t.convert(",".join(map(_text, values)), p, ctx)
    msg = info.value.format_message()
    assert "\n" not in msg and f"{t.names[k]} is" in msg and t.ranges[k].describe() in msg


#: A few commands through the CLI: the option, the arguments that make the rest valid.
CLI_CASES = {
    "reproduce --control-period": (
        lambda out: [str(a) for a in _reproduce(out)],
        "--control-period",
    ),
    "normals --max-distance": (
        lambda out: ["normals", str(DEMO1), "--mold", str(STL), "-o", str(out)],
        "--max-distance",
    ),
    "register --max-residual": (
        lambda out: ["register", str(DEMO2), "--mold", str(STL), "-o", str(out)],
        "--max-residual",
    ),
    "import-rtde --contact-settle": (
        lambda out: ["import-rtde", str(DEMO2), "-o", str(out)],
        "--contact-settle",
    ),
    "compare --tolerance-factor": (
        lambda out: ["compare", str(REPO), "-o", str(out)],
        "--tolerance-factor",
    ),
}


@settings(
    deadline=None,
    derandomize=True,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(case=st.sampled_from(sorted(CLI_CASES)), data=st.data())
def test_out_of_range_on_the_command_line_exits_2_and_writes_nothing(case, data) -> None:
    make, option = CLI_CASES[case]
    name = case.split()[0]
    (p,) = [q for q in COMMANDS[name].params if option in q.opts]
    rng: Range = p.type.range  # type: ignore[attr-defined]
    x = data.draw(_outside(rng))
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        res = invoke([*make(out), option, _text(x)])
        one_line_error(res, 2, f"'{option}'", rng.describe())
        assert list(Path(d).iterdir()) == []
