"""Every number of a pipeline file has a physical range, checked when the file is read.

The registry (:mod:`posedyn_cli.stages.pipeline_tables`) lists every numeric key; each must
declare a :class:`~posedyn_cli.ranges.Range`. Hypothesis draws values inside and outside
each key's range through :func:`posedyn_cli.config.section` (fast, in process), and a
smaller set through the CLI (``posedyn normals``: exit 2, one line, no traceback, nothing
written). The audit's cases of issue 23 are named tests: each is refused at load with a
one-line error naming the file and the dotted key.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from posedyn_cli.cli import cli
from posedyn_cli.config import KNOWN_TABLES, PipelineFile, load_pipeline, section
from posedyn_cli.errors import ConfigError
from posedyn_cli.io.toml_write import dumps
from posedyn_cli.ranges import Range
from posedyn_cli.stages.pipeline_tables import (
    SCENARIO,
    TABLES,
    NumericKey,
    PipelineTable,
    check_pipeline,
    numeric_keys,
)

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted((REPO / "pipelines").glob("*.toml"))
#: The base of the drawn pipelines: the shipped file that holds every table.
BASE = REPO / "pipelines" / "realistic.toml"
DEMO1 = REPO / "datasets" / "demos" / "layup-demo1.parquet"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
KEYS = numeric_keys()
#: The scenario whose table the scenario keys are drawn in (it holds interactions).
SCENARIO_NAME = "interaction"


# ------------------------------------------------------------------ helpers


def _base_data() -> dict[str, Any]:
    data = tomllib.loads(BASE.read_text())
    data["mold"]["stl"] = str(REPO / "datasets" / "mold.stl")
    return data


BASE_DATA = _base_data()


def _concrete(key: NumericKey) -> str:
    """The key with the scenario named and every ``[i]``/``[j]`` at element 1 or 0."""
    dotted = key.dotted.replace(SCENARIO, SCENARIO_NAME)
    # element 1 of a force-knot list (element 0's fraction must be 0); else element 0
    dotted = dotted.replace("force_knots[i]", "force_knots[1]")
    return re.sub(r"\[[ijk]\]", "[0]", dotted)


def _table_of(key: NumericKey) -> PipelineTable:
    return next(t for t in TABLES if key.dotted.startswith(t.dotted + "."))


def _parts(dotted: str) -> list[str | int]:
    out: list[str | int] = []
    for chunk in dotted.split("."):
        name, *idx = chunk.split("[")
        out.append(name)
        out += [int(i.rstrip("]")) for i in idx]
    return out


def _fill(key: NumericKey) -> Any:
    """A valid value for an array key that the base file leaves out (its default)."""
    if isinstance(key.default, tuple | list):
        return list(key.default)
    assert key.range is not None
    mid = key.range.min + 0.5 * (key.range.max - key.range.min)
    return [mid] * 6  # the optional arrays are the 6-axis admittances (dmp_mass, dmp_damping)


def _with_value(key: NumericKey, value: Any) -> tuple[dict[str, Any], str]:
    """The base data with ``value`` at the key; returns it and the concrete dotted key."""
    dotted = _concrete(key)
    parts = _parts(dotted)
    # only the key's own top-level table is copied (the others are not changed)
    data = dict(BASE_DATA)
    data[str(parts[0])] = copy.deepcopy(BASE_DATA.get(str(parts[0]), {}))
    node: Any = data
    for here, nxt in zip(parts[:-1], parts[1:], strict=True):
        if isinstance(here, str) and here not in node:
            node[here] = [] if isinstance(nxt, int) else {}
            if isinstance(nxt, int):
                node[here] = _fill(key)
        node = node[here]
    node[parts[-1]] = value
    return data, dotted


def _read(data: dict[str, Any], key: NumericKey) -> Any:
    table = _table_of(key)
    dotted = table.dotted.replace(SCENARIO, SCENARIO_NAME)
    return section(PipelineFile(BASE, data), dotted, table.cls)


def _get(obj: Any, parts: list[str | int]) -> Any:
    for p in parts:
        obj = obj[p] if isinstance(p, int) else getattr(obj, p)
    return obj


def inside(rng: Range) -> st.SearchStrategy[float]:
    """Values in the range (integers for an integer key)."""
    if rng.integer:
        return st.integers(math.ceil(rng.min), min(math.floor(rng.max), 2**62))
    return st.floats(
        rng.min, rng.max, exclude_min=rng.min_open, exclude_max=rng.max_open, allow_nan=False
    )


def outside(rng: Range) -> st.SearchStrategy[float]:
    """NaN, ±inf, huge, just past either bound, anywhere past them; non-integers."""
    low = rng.min if rng.min_open else math.nextafter(rng.min, -math.inf)
    high = rng.max if rng.max_open else math.nextafter(rng.max, math.inf)
    options = [
        st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, low, high]),
        st.floats(max_value=low, allow_nan=False, allow_infinity=False),
        st.floats(min_value=high, allow_nan=False, allow_infinity=False),
    ]
    if rng.integer:
        options.append(st.just(rng.min + 0.5))
    return st.one_of(options)


def _assert_refused(exc: ConfigError, dotted: str, rng: Range) -> None:
    msg = str(exc)
    assert "\n" not in msg, msg
    assert msg.startswith(f"{BASE}: {dotted} "), msg
    assert rng.describe() in msg and rng.why in msg, msg
    assert exc.exit_code == 2


def _ids(keys: list[NumericKey]) -> list[str]:
    return [k.dotted for k in keys]


# ------------------------------------------------------------------ the registry


def test_every_numeric_key_of_every_table_declares_a_range() -> None:
    missing = [k.dotted for k in KEYS if k.range is None]
    assert not missing, f"numbers without a Range: {missing}"
    assert len(KEYS) > 120  # the walk reaches nested tables and arrays of tables
    for dotted in (
        "cell.kp[i]",
        "cell.solref[1]",
        "stroke.waypoints[i][j]",
        "demo2.force_knots[i][1]",
        f"scenarios.{SCENARIO}.interactions[i].pull[j]",
        "realism.servo.latency_periods",
        "realism.operator.directions_deg[i]",
        "supervisor.enter_force_x",
        "control.interaction.dmp_mass[i]",
    ):
        assert dotted in _ids(KEYS), dotted


def test_the_registry_covers_every_known_table() -> None:
    tops = {t.dotted.split(".")[0] for t in TABLES}
    assert tops == set(KNOWN_TABLES)
    controls = {t.dotted.split(".")[1] for t in TABLES if t.dotted.startswith("control.")}
    assert controls == set(KNOWN_TABLES["control"] or ())


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_pipeline_loads_whole(path: Path) -> None:
    pipeline = load_pipeline(path)
    check_pipeline(pipeline)
    assert pipeline.data["cell"]["tool_mass"] > 0


def test_the_safety_limits_are_capped_by_the_arm_and_its_sensors() -> None:
    by_key = {k.dotted: k.range for k in KEYS if k.range is not None}
    assert by_key["supervisor.max_contact_force"].max <= 145  # S_out's largest range
    assert by_key["cell.max_contact_force"].max <= 180  # 150 N·m at the 0.85 m reach
    assert by_key["reproduce.max_linear_speed"].max <= 1.0  # the UR5e's TCP speed
    assert by_key["reproduce.max_angular_speed"].max <= math.pi  # 180 deg/s joints
    assert by_key["supervisor.stall_time"].max <= 600
    assert by_key["cell.tool_mass"].max <= 5.0  # the payload
    assert by_key["cell.timestep"].min >= 1e-4 and by_key["cell.timestep"].max <= 1e-2
    # the height field: a 1.7 m square (the reach both ways) at the finest cell
    assert (1.7 / by_key["cell.hfield_cell"].min) ** 2 <= 3e6


# ------------------------------------------------------------------ property tests


@pytest.mark.parametrize("key", KEYS, ids=_ids(KEYS))
@settings(max_examples=40, deadline=None, derandomize=True)
@given(data=st.data())
def test_a_value_in_range_is_never_refused_for_its_range(key: NumericKey, data) -> None:
    assert key.range is not None
    value = data.draw(inside(key.range))
    table, dotted = _with_value(key, value)
    try:
        built = _read(table, key)
    except ConfigError as exc:
        # a relation with another key may refuse it (e.g. timestep <= control_period),
        # never the key's own range
        assert f"{dotted} is " not in str(exc) and f"{dotted} must be" not in str(exc), exc
    else:
        tail = dotted.removeprefix(_table_of(key).dotted.replace(SCENARIO, SCENARIO_NAME) + ".")
        assert _get(built, _parts(tail)) == value


@pytest.mark.parametrize("key", KEYS, ids=_ids(KEYS))
@settings(max_examples=40, deadline=None, derandomize=True)
@given(data=st.data())
def test_a_value_out_of_range_is_refused_by_key_and_range(key: NumericKey, data) -> None:
    assert key.range is not None
    value = data.draw(outside(key.range))
    table, dotted = _with_value(key, value)
    with pytest.raises(ConfigError) as e:
        _read(table, key)
    _assert_refused(e.value, dotted, key.range)


#: Keys of the CLI property test: one per table (the CLI is slower than section()).
CLI_KEYS = [next(k for k in KEYS if _table_of(k) is t) for t in TABLES]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    key=st.sampled_from(CLI_KEYS),
    data=st.data(),
)
def test_normals_refuses_an_out_of_range_key_of_any_table(tmp_path_factory, key, data) -> None:
    assert key.range is not None
    value = data.draw(outside(key.range))
    table, dotted = _with_value(key, value)
    tmp = tmp_path_factory.mktemp("cli")
    path = tmp / "p.toml"
    path.write_text(dumps(table))
    out = tmp / "ref.parquet"
    res = CliRunner().invoke(cli, ["normals", str(DEMO1), "--pipeline", str(path), "-o", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    assert dotted in lines[0] and key.range.describe() in lines[0], lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp.iterdir()) == ["p.toml"]


# ------------------------------------------------------------------ the audit's cases


def _edited(tmp_path: Path, table: str, key: str, value: str, src: Path = BASE) -> Path:
    """A copy of a shipped pipeline with ``key = value`` set in ``[table]`` (text edit)."""
    from posedyn_cli.stages.init_pipeline import set_key

    text = src.read_text().replace('"../datasets/mold.stl"', f'"{REPO}/datasets/mold.stl"')
    path = tmp_path / "pipeline.toml"
    path.write_text(set_key(text, table, key, value))
    return path


def _one_line_exit_2(res, path: Path, dotted: str) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    assert str(path) in lines[0] and dotted in lines[0], lines[0]
    return lines[0]


AUDIT = [
    ("cell", "tool_mass", "1e308", "cell.tool_mass", "[0.01, 5] kg"),
    ("cell", "pad_stiffness", "1e400", "cell.pad_stiffness", "must be a finite number"),
    ("cell", "hfield_cell", "1e-6", "cell.hfield_cell", "[0.001, 0.05] m"),
    ("stroke", "speed", "1e-9", "stroke.speed", "[0.001, 1] m/s"),
    ("stroke", "settle_time", "1e308", "stroke.settle_time", "[0, 60] s"),
    ("operator", "stiffness", "1e308", "operator.stiffness", "[0, 10000] N/m"),
    ("supervisor", "max_contact_force", "1e308", "supervisor.max_contact_force", "(0, 145] N"),
    ("cell", "max_contact_force", "1e308", "cell.max_contact_force", "(0, 180] N"),
    ("reproduce", "max_linear_speed", "1e308", "reproduce.max_linear_speed", "(0, 1] m/s"),
    ("supervisor", "stall_time", "1e308", "supervisor.stall_time", "(0, 600] s"),
    ("cell", "kp", "[1e308, 20000.0, 20000.0, 5000.0, 5000.0, 5000.0]", "cell.kp[0]", "N·m/rad"),
]


@pytest.mark.parametrize(("table", "key", "value", "dotted", "needle"), AUDIT)
@pytest.mark.parametrize("command", ["demo-record", "reproduce", "normals"])
def test_audit_case_is_refused_at_load(tmp_path, command, table, key, value, dotted, needle):
    path = _edited(tmp_path, table, key, value)
    out = tmp_path / "out"
    args = {
        "demo-record": ["demo-record", "--pipeline", path, "--stage", "1", "-o", out],
        "reproduce": [
            *("reproduce", "--pipeline", path, "--demo", DEMO2, "--planner", "offline"),
            *("--scenario", "nominal", "-o", out, "--no-progress"),
        ],
        "normals": ["normals", DEMO1, "--pipeline", path, "-o", out],
    }[command]
    res = CliRunner().invoke(cli, [str(a) for a in args])
    line = _one_line_exit_2(res, path, dotted)
    assert needle in line, line
    assert "demo" not in line.split(":", 1)[0]  # the pipeline is blamed, not the demo file
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipeline.toml"]


def test_normals_refuses_a_typo_in_a_table_it_does_not_read(tmp_path) -> None:
    path = _edited(tmp_path, "cell", "frictoin", "0.1")
    out = tmp_path / "ref.parquet"
    res = CliRunner().invoke(cli, ["normals", str(DEMO1), "--pipeline", str(path), "-o", str(out)])
    line = _one_line_exit_2(res, path, "cell.frictoin")
    assert "unknown key" in line
    assert not out.exists()


def test_reproduce_refuses_a_run_above_the_step_cap_before_settling(tmp_path) -> None:
    # 1e-4 s periods (the option's floor) over a settle of 60 s and a margin of an hour
    path = _edited(tmp_path, "cell", "timestep", "0.0001")
    text = path.read_text()
    path.write_text(
        text.replace("duration_margin = 20.0", "duration_margin = 3600.0").replace(
            "[scenarios.nominal]\n", "[scenarios.nominal]\nsettle_time = 60.0\n"
        )
    )
    out = tmp_path / "run"
    res = CliRunner().invoke(
        cli,
        [
            *("reproduce", "--pipeline", str(path), "--demo", str(DEMO2), "--planner"),
            *("offline", "--scenario", "nominal", "-o", str(out), "--no-progress"),
            *("--control-period", "0.0001"),
        ],
    )
    assert res.exit_code == 2, res.output
    line = res.stderr.strip()
    assert "\n" not in line and "settle_time 60 s" in line and "above the limit" in line, line
    assert not out.exists()


def test_demo_record_refuses_a_stroke_above_the_step_cap_before_recording(tmp_path) -> None:
    # the slowest stroke at the finest period
    path = _edited(tmp_path, "cell", "timestep", "0.0001", src=REPO / "pipelines" / "layup.toml")
    text = path.read_text().replace("control_period = 0.02\n", "control_period = 0.0001\n", 1)
    text = text.replace("speed = 0.04\n", "speed = 0.001\n", 1)
    # seven legs up and down the mold (corners rounded): over 1 m at 1 mm/s, above 1e7
    # periods of 0.1 ms
    zigzag = "[" + ", ".join(["[-0.06, -0.20], [0.04, 0.20]"] * 4) + "]"
    path.write_text(re.sub(r"(?m)^waypoints = .*$", f"waypoints = {zigzag}", text))
    out = tmp_path / "d1.parquet"
    res = CliRunner().invoke(
        cli, ["demo-record", "--pipeline", str(path), "--stage", "1", "-o", str(out)]
    )
    assert res.exit_code == 2, res.output
    line = res.stderr.strip()
    assert "\n" not in line and "demo 1" in line and "above the limit" in line, line
    assert not out.exists()
