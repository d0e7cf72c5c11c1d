"""No NaN reaches the arm: every number of a pipeline, an option or a model is checked.

Tables: NaN and ±inf in every numeric leaf of pipelines/layup.toml (walked, not listed) →
a ConfigError naming the dotted key; each bad option → exit 2 naming the option; each
tampered model → exit 1 naming the array or header key; a planner that returns NaN
mid-run → a named safety stop, nothing non-finite sent, ``reproduce`` exit 1; files that
would break the format contract (NaN rows, millimetres, a still demo) → one-line errors.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from motion_fakes import DOWN, FakeRobot, LinePlanner
from test_import_rtde import write_rtde_csv

import posedyn_cli.stages.reproduce_run as reproduce_run
from posedyn_cli.cli import cli
from posedyn_cli.config import load_pipeline, section
from posedyn_cli.control.admittance import Admittance1DParams, AdmittanceParams
from posedyn_cli.control.episode import EpisodeControllers, run_episode
from posedyn_cli.control.force_admittance import AdmittanceCParams
from posedyn_cli.control.motion import ContactMotion, InteractionMotion, SpeedLimits
from posedyn_cli.control.supervisor import EXECUTE, Supervisor, SupervisorParams
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.geometry.quaternion import quat_from_rotvec
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.model_file import load_model, save_model
from posedyn_cli.io.run_dir import COMMANDED_COLUMNS
from posedyn_cli.io.trajectory import pose_frame, read_trajectory, write_trajectory
from posedyn_cli.learning.force_profile import ForceProfile
from posedyn_cli.learning.rollout import RolloutError, rollout
from posedyn_cli.metrics import MetricSettings
from posedyn_cli.sim.config import CellConfig, Demo2Config, OperatorConfig, StrokeConfig
from posedyn_cli.stages.normals import NormalsSettings
from posedyn_cli.task.config import (
    InteractionParams,
    ReproduceConfig,
    ScenarioConfig,
    scenario_names,
)

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"

#: The tables the stages read, with the dataclass each is read into.
SECTIONS: dict[str, type] = {
    "mold": MoldConfig,
    "normals": NormalsSettings,
    "cell": CellConfig,
    "operator": OperatorConfig,
    "stroke": StrokeConfig,
    "demo2": Demo2Config,
    "reproduce": ReproduceConfig,
    "control.admittance_a": AdmittanceParams,
    "control.admittance_b": Admittance1DParams,
    "control.admittance_c": AdmittanceCParams,
    "control.interaction": InteractionParams,
    "supervisor": SupervisorParams,
    "metrics": MetricSettings,
}


def run(args: list[Any]) -> Any:
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line_error(res: Any, code: int, *needles: str) -> None:
    """Exit ``code`` with one line of output that holds every needle, no traceback."""
    assert res.exit_code == code, res.output
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert len(res.output.strip().splitlines()) == 1, res.output
    for n in needles:
        assert n in res.output, (n, res.output)


# ------------------------------------------------------------------ pipeline numbers


def _numeric_leaves(node: Any, where: str = "") -> list[str]:
    """Dotted paths (``a.b[0].c``) of every int/float leaf of a parsed TOML document."""
    if isinstance(node, dict):
        return [
            p for k, v in node.items() for p in _numeric_leaves(v, f"{where}.{k}" if where else k)
        ]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _numeric_leaves(v, f"{where}[{i}]")]
    if isinstance(node, int | float) and not isinstance(node, bool):
        return [where]
    return []


def _set_leaf(data: dict[str, Any], dotted: str, value: float) -> None:
    parts = [p for chunk in dotted.split(".") for p in chunk.replace("]", "").split("[")]
    node: Any = data
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    last = parts[-1]
    node[int(last) if isinstance(node, list) else last] = value


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml(data: dict[str, Any], prefix: str = "") -> str:
    """A minimal TOML writer: tables as [a.b] headers, arrays of tables inline."""
    lines, subs = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            subs.append((k, v))
        else:
            lines.append(f"{json.dumps(k)} = {_toml_value(v)}")
    out = (f"[{prefix}]\n" if prefix and lines else "") + "".join(f"{ln}\n" for ln in lines)
    for k, v in subs:
        out += _toml(v, f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k))
    return out


def _shipped() -> dict[str, Any]:
    data = load_pipeline(PIPELINE).data
    data["mold"]["stl"] = str(REPO / "datasets" / "mold.stl")
    return data


def read_every_section(path: Path) -> None:
    """Read every table a stage reads (each scenario too), as the stages do."""
    pipeline = load_pipeline(path)
    for dotted, cls in SECTIONS.items():
        section(pipeline, dotted, cls, required=dotted not in ("metrics", "normals"))
    for name in scenario_names(pipeline):
        section(pipeline, f"scenarios.{name}", ScenarioConfig)


LEAVES = _numeric_leaves(_shipped())


def test_the_walk_finds_the_keys_of_the_audit() -> None:
    assert len(LEAVES) > 80
    for key in (
        "control.admittance_c.damping",
        "control.interaction.mass[0]",
        "operator.stiffness",
        "supervisor.max_contact_force",
        "reproduce.max_linear_speed",
        "operator.max_force",
        "cell.kp[5]",
        "scenarios.interaction.interactions[1].pull[2]",
        "stroke.waypoints[3][1]",
    ):
        assert key in LEAVES, key


def test_the_rewritten_shipped_pipeline_reads_the_same(tmp_path) -> None:
    path = tmp_path / "p.toml"
    path.write_text(_toml(_shipped()))
    ours, shipped = load_pipeline(path), load_pipeline(PIPELINE)
    for dotted, cls in SECTIONS.items():
        a = section(ours, dotted, cls, required=False)
        b = section(shipped, dotted, cls, required=False)
        if dotted != "mold":
            assert a == b, dotted


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("key", LEAVES)
def test_non_finite_pipeline_number_is_refused_by_name(tmp_path, key, value) -> None:
    data = _shipped()
    _set_leaf(data, key, value)
    path = tmp_path / "p.toml"
    path.write_text(_toml(data))
    with pytest.raises(ConfigError) as e:
        read_every_section(path)
    msg = str(e.value)
    assert f"{key} must be " in msg and str(path) in msg and "\n" not in msg, msg
    assert e.value.exit_code == 2


@pytest.mark.parametrize(
    "key",
    [
        "control.admittance_c.damping",
        "control.interaction.mass[1]",
        "operator.stiffness",
        "supervisor.max_contact_force",
        "reproduce.max_linear_speed",
        "operator.max_force",
    ],
)
def test_reproduce_refuses_them_before_the_run(tmp_path, key) -> None:
    data = _shipped()
    _set_leaf(data, key, math.nan if "max" not in key else math.inf)
    path = tmp_path / "p.toml"
    path.write_text(_toml(data))
    out = tmp_path / "run"
    res = run(
        [
            "reproduce",
            "--pipeline",
            path,
            "--demo",
            DEMO2,
            "--planner",
            "offline",
            "--scenario",
            "interaction",
            "-o",
            out,
            "--no-progress",
        ]
    )
    one_line_error(res, 2, key, "must be a finite number")
    assert not out.exists()


def test_unknown_tables_are_refused(tmp_path) -> None:
    for extra, needle in (
        ("[supervisr]\nstall_time = 1.0\n", "unknown table [supervisr]"),
        ("[control.admittance_d]\nmass = 1.0\n", "unknown table [control.admittance_d]"),
    ):
        path = tmp_path / "p.toml"
        path.write_text(
            PIPELINE.read_text().replace("../datasets", str(REPO / "datasets")) + "\n" + extra
        )
        with pytest.raises(ConfigError, match=re.escape(needle)):
            load_pipeline(path)


@pytest.mark.parametrize(
    ("build", "what"),
    [
        (lambda: AdmittanceCParams(damping=math.nan), "damping"),
        (lambda: AdmittanceCParams(max_speed=math.inf), "max_speed"),
        (lambda: AdmittanceParams((math.nan,) * 6, (0.4,) * 6), "mass"),
        (lambda: Admittance1DParams(mass=1.0, damping=math.nan), "damping"),
        (lambda: SupervisorParams(max_contact_force=math.inf), "max_contact_force"),
        (lambda: SupervisorParams(reach_force_floor=math.nan), "reach_force_floor"),
        (lambda: ReproduceConfig(max_linear_speed=math.inf), "max_linear_speed"),
        (lambda: ReproduceConfig(duration_margin=math.nan), "duration_margin"),
        (lambda: ScenarioConfig(start_offset=math.nan), "start_offset"),
        (lambda: SpeedLimits(math.nan, 1.0), "speed limits"),
    ],
)
def test_dataclass_validators_refuse_nan_built_in_code(build, what) -> None:
    with pytest.raises(ValueError, match=what):
        build()


def test_operator_and_cell_validators_refuse_nan() -> None:
    p = load_pipeline(PIPELINE)
    op = section(p, "operator", OperatorConfig)
    for name in ("stiffness", "max_force"):
        with pytest.raises(ValueError, match="finite and >= 0"):
            dataclasses.replace(op, **{name: math.nan if name == "stiffness" else math.inf})
    cell = section(p, "cell", CellConfig)
    with pytest.raises(ValueError, match="max_contact_force"):
        dataclasses.replace(cell, max_contact_force=math.inf)
    with pytest.raises(ValueError):
        dataclasses.replace(cell, friction=math.nan)


# ------------------------------------------------------------------ options


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """DS and DMP fits of the shipped demo 2."""
    out = tmp_path_factory.mktemp("finite")
    for method in ("ds", "dmp"):
        res = run(["fit", DEMO2, "-o", out / f"{method}.npz", "--method", method])
        assert res.exit_code == 0, res.output
    return {"ds": out / "ds.npz", "dmp": out / "dmp.npz", "dir": out}


_REPRO = [
    "reproduce",
    "--pipeline",
    PIPELINE,
    "--demo",
    DEMO2,
    "--planner",
    "offline",
    "--scenario",
    "nominal",
    "-o",
    "RUN",
]
_FIT = ["fit", DEMO2, "-o", "M.npz"]

OPTION_CASES = [
    (_REPRO + ["--seed", "-5"], "--seed"),
    (_REPRO + ["--control-period", "inf"], "--control-period"),
    (_REPRO + ["--control-period", "nan"], "--control-period"),
    (_REPRO + ["--control-period", "0"], "--control-period"),
    (_REPRO + ["--repeats", "100000"], "--repeats"),
    (_REPRO + ["--jobs", "0"], "--jobs"),
    (_REPRO + ["--seed", str(2**32 - 1), "--repeats", "2"], "--seed"),
    (["plan", "MODEL", "-o", "P", "--dt", "inf"], "--dt"),
    (["plan", "MODEL", "-o", "P", "--dt", "nan"], "--dt"),
    (["plan", "MODEL", "-o", "P", "--max-time", "inf"], "--max-time"),
    (["plan", "MODEL", "-o", "P", "--max-linear-speed", "nan"], "--max-linear-speed"),
    (["plan", "MODEL", "-o", "P", "--max-angular-speed", "-inf"], "--max-angular-speed"),
    (["plan", "MODEL", "-o", "P", "--resume-gate", "inf"], "--resume-gate"),
    (["plan", "MODEL", "-o", "P", "--dt", "1e-6"], "--dt"),
    (["plan", "MODEL", "-o", "P", "--max-time", "1e9"], "--max-time"),
    (_FIT + ["--method", "dmp", "--dmp-weights", "100000"], "--dmp-weights"),
    (_FIT + ["--maps", "1000000"], "--maps"),
    (_FIT + ["--force-lam", "nan"], "--force-lam"),
    (_FIT + ["--force-lam", "inf"], "--force-lam"),
    (_FIT + ["--tolerance", "nan"], "--tolerance"),
    (_FIT + ["--beta", "nan"], "--beta"),
    (_FIT + ["--beta", "-inf"], "--beta"),
    (_FIT + ["--p-ratio", "inf"], "--p-ratio"),
    (_FIT + ["--match-beta", "nan"], "--match-beta"),
    (_FIT + ["--rho-fraction", "nan"], "--rho-fraction"),
    (_FIT + ["--resume-gate", "nan"], "--resume-gate"),
    (["normals", "D1", "-o", "R", "--max-distance", "nan"], "--max-distance"),
    (["normals", "D1", "-o", "R", "--min-speed", "inf"], "--min-speed"),
    (["normals", "D1", "-o", "R", "--smoothing", "nan"], "--smoothing"),
    (["normals", "D1", "-o", "R", "--mold-position", "nan,0,0"], "--mold-position"),
    (["compare", "RUNS", "-o", "C.md", "--spread-factor", "nan"], "--spread-factor"),
    (["compare", "RUNS", "-o", "C.md", "--spread-factor", "inf"], "--spread-factor"),
    (["demo-record", "--pipeline", PIPELINE, "--stage", "1", "-o", "D", "--seed", "-1"], "--seed"),
    (["import-rtde", "X.csv", "-o", "D", "--tool-offset", "0,0,nan"], "--tool-offset"),
]


@pytest.mark.parametrize(
    ("args", "option"),
    OPTION_CASES,
    ids=[f"{a[0]} {' '.join(map(str, a[-2:]))}" for a, _ in OPTION_CASES],
)
def test_bad_option_is_a_usage_error_naming_it(models, tmp_path, args, option) -> None:
    subst = {
        "RUN": tmp_path / "run",
        "MODEL": models["ds"],
        "P": tmp_path / "p.parquet",
        "M.npz": tmp_path / "m.npz",
        "D1": tmp_path / "d1.parquet",
        "R": tmp_path / "r.parquet",
        "RUNS": tmp_path,
        "C.md": tmp_path / "c.md",
        "D": tmp_path / "d.parquet",
        "X.csv": tmp_path / "x.csv",
    }
    res = run([subst.get(a, a) if isinstance(a, str) else a for a in args])
    one_line_error(res, 2, option)
    assert not any(p.exists() for k, p in subst.items() if k not in ("MODEL", "RUNS"))


def test_plan_step_cap_says_how_many_steps(models, tmp_path) -> None:
    # the shortest period --dt takes, over a time limit the step cap refuses
    args = ["--dt", "1e-5", "--max-time", "1000"]
    res = run(["plan", models["ds"], "-o", tmp_path / "p.parquet", *args])
    one_line_error(res, 2, "--dt", "above the limit of 10,000,000")


def test_rollout_refuses_too_many_steps() -> None:
    with pytest.raises(RolloutError, match="more than 10,000,000 steps"):
        rollout(LinePlanner(), np.zeros(3), DOWN, 1e-9, max_time=1.0)


# ------------------------------------------------------------------ models


def _tamper(
    src: Path,
    dst: Path,
    arrays: dict[str, Any] | None = None,
    meta: dict[str, Any] | None = None,
    drop: tuple[str, ...] = (),
) -> Path:
    m = load_model(src, ["model-ds", "model-dmp"])
    a = {k: v for k, v in m.arrays.items() if k not in drop}
    for k, f in (arrays or {}).items():
        a[k] = f(a.get(k))
    mt = dict(m.meta)
    for k, f in (meta or {}).items():
        mt[k] = f(mt.get(k))
    return save_model(dst, m.kind, m.version, a, mt)


def _with(index: tuple[int, ...], value: float):
    def f(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        a[index] = value
        return a

    return f


MODEL_CASES = [
    ("dmp", {"weights": _with((2, 5), np.nan)}, None, "'weights'"),
    ("dmp", {"start_y": _with((0,), np.inf)}, None, "'start_y'"),
    ("dmp", {"force": _with((7,), np.nan)}, None, "'force'"),
    ("ds", {"demo_positions": _with((3, 1), np.inf)}, None, "'demo_positions'"),
    ("ds", {"h1_rhos": _with((0,), np.nan)}, None, "'h1_rhos'"),
    ("ds", {"g1_coef": _with((0, 0, 0), -np.inf)}, None, "'g1_coef'"),
    ("ds", {"junk": lambda _: np.zeros((2000, 1000))}, None, "unknown array 'junk'"),
    ("ds", {"q_end": lambda a: np.zeros(4)}, None, "q_end holds a quaternion of norm 0"),
    (
        "ds",
        {"x_end": lambda a: np.zeros(4)},
        None,
        "array 'x_end' of a model-ds file has shape (4,), expected (3)",
    ),
    ("ds", {"demo_t": lambda a: a.astype(np.int64)}, None, "array 'demo_t'"),
    ("ds", {"demo_positions": lambda a: np.vstack([a, a[-1:]])}, None, "array 'demo_positions'"),
    ("ds", {"h1_rhos": lambda a: a * 100.0}, None, "diffeomorphism bound violated"),
    ("ds", {"demo_t": lambda a: a[::-1].copy()}, None, "demo_t does not rise strictly"),
    ("ds", None, {"dt": lambda _: 0.0}, "header dt is 0.0 s"),
    ("ds", None, {"dt": lambda _: 1e-300}, "header dt is 1e-300 s"),
    ("dmp", None, {"dmp": lambda d: {**d, "dt": 1e-300}}, "header dmp.dt is 1e-300 s"),
    ("dmp", None, {"dmp": lambda d: {**d, "n_weights": 10**6}}, "n_weights"),
]


@pytest.mark.parametrize(
    ("kind", "arrays", "meta", "needle"), MODEL_CASES, ids=[c[3][:40] for c in MODEL_CASES]
)
def test_tampered_model_is_refused_naming_the_array(
    models, tmp_path, kind, arrays, meta, needle
) -> None:
    bad = _tamper(models[kind], tmp_path / "bad.npz", arrays, meta)
    out = tmp_path / "p.parquet"
    res = run(["plan", bad, "-o", out])
    one_line_error(res, 1, needle, str(bad))
    assert not out.exists()


def test_nan_weights_dmp_stops_reproduce_at_load_time(models, tmp_path) -> None:
    bad = _tamper(models["dmp"], tmp_path / "bad.npz", {"weights": _with((0, 0), np.nan)})
    out = tmp_path / "run"
    res = run(
        [
            "reproduce",
            "--pipeline",
            PIPELINE,
            "--demo",
            DEMO2,
            "--planner",
            "dmp",
            "--model",
            bad,
            "--scenario",
            "nominal",
            "-o",
            out,
            "--no-progress",
            "--allow-aborted",
        ]
    )
    one_line_error(res, 1, "array 'weights' has 1 non-finite value(s)")
    assert not out.exists()


def _raw_npz(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def _huge_npy(shape: tuple[int, ...]) -> bytes:
    """A .npy header that declares ``shape`` float64, followed by only 8 bytes of data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    return buf.getvalue() + b"\0" * 8


def _header(schema: str = "model-ds/1", meta: Any = None) -> bytes:
    text = json.dumps({"schema": schema, "meta": meta or {}}).encode()
    return _npy(np.frombuffer(text, dtype=np.uint8))


@pytest.mark.parametrize(
    ("members", "needle"),
    [
        (
            {"__header__.npy": _npy(np.frombuffer(b"[1, 2]", dtype=np.uint8))},
            "header is not a JSON object",
        ),
        ({"__header__.npy": _npy(np.frombuffer(b"{nope", dtype=np.uint8))}, "header is not JSON"),
        (
            {"__header__.npy": _header(), "demo_t.npy": _huge_npy((10**9,))},
            "array 'demo_t' would take 7629 MiB",
        ),
        (
            {"__header__.npy": _header(), "demo_t.npy": _npy(np.array(["a"]))},
            "array 'demo_t' has dtype <U1, expected numbers",
        ),
        ({"__header__.npy": _header(), "notes.txt": b"hi"}, "member 'notes.txt' is not a numpy"),
    ],
)
def test_malformed_archives_are_refused_before_loading(tmp_path, members, needle) -> None:
    path = _raw_npz(tmp_path / "m.npz", members)
    res = run(["plan", path, "-o", tmp_path / "p.parquet"])
    one_line_error(res, 1, needle)


def test_bound_check_is_not_an_assert() -> None:
    code = (
        "import numpy as np\n"
        "from posedyn_cli.learning.diffeo import check_bound, DiffeomorphismBoundError\n"
        "try:\n    check_bound(np.ones((1, 3)), np.array([10.0]))\n"
        "except DiffeomorphismBoundError as e:\n    print('refused:', e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-O", "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("refused: diffeomorphism bound violated"), out


# ------------------------------------------------------------------ commands to the robot


class RecordingRobot(FakeRobot):
    """The fake robot, keeping every pose it was commanded."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.commands: list[np.ndarray] = []

    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        self.commands.append(np.concatenate([position, quaternion]))
        super().command(position, quaternion)


class NanAfter:
    """Wraps a planner; from step ``k`` on (after each reset) one output is non-finite."""

    def __init__(self, inner: Any, k: int, part: str) -> None:
        self.inner, self.k, self.part = inner, k, part
        self.name = "nan-after"
        self.has_force = True
        self.n = 0

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        self.n = 0
        self.inner.reset(position, quaternion)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        self.n += 1
        s = self.inner.step(position, quaternion, dt)
        if self.n <= self.k or self.part == "desired_force":
            return s
        bad = {
            "linear_velocity": np.array([np.nan, 0.0, 0.0]),
            "quaternion": np.array([np.inf, 0.0, 0.0, 0.0]),
            "demo_index": np.nan,
        }
        return dataclasses.replace(s, **{self.part: bad[self.part]})

    def desired_force(self, demo_index: float) -> float:
        if self.part == "desired_force" and self.n > self.k:
            return math.nan
        return self.inner.desired_force(demo_index)


def _episode(planner: Any) -> tuple[Any, RecordingRobot]:
    robot = RecordingRobot(np.array([0.0, 0.0, -0.002]))
    line = planner.inner
    sup = Supervisor(SupervisorParams(), line.end, 30.0, float(line.n - 1), EXECUTE)
    ctl = EpisodeControllers(
        ContactMotion.from_params(AdmittanceCParams(), SpeedLimits()), InteractionMotion(), sup
    )
    return run_episode(robot, planner, ctl), robot


@pytest.mark.parametrize(
    ("part", "source"),
    [
        ("linear_velocity", "planner"),
        ("quaternion", "planner"),
        ("demo_index", "planner"),
        ("desired_force", "the motion controller"),
    ],
)
def test_non_finite_planner_output_is_a_named_safety_stop(part, source) -> None:
    log, robot = _episode(NanAfter(LinePlanner(), 20, part))
    assert log.aborted and log.final_subtask == Subtask.ABORTED
    assert log.abort_reason.startswith(f"non-finite command from {source} at t=0.400 s"), (
        log.abort_reason
    )
    assert (part if source == "planner" else "correction") in log.abort_reason
    assert len(robot.commands) == 20 and np.all(np.isfinite(robot.commands))
    rows = log.arrays()
    for name in ("command_position", "command_quaternion", "desired_force", "demo_index"):
        assert np.all(np.isfinite(rows[name])), name


def test_reproduce_ends_with_the_safety_stop_and_exit_1(monkeypatch, tmp_path) -> None:
    original = reproduce_run.load_run_planner

    def nan_planner(request: Any, demo: Any, settings: Any) -> tuple[Any, str]:
        planner, name = original(request, demo, settings)
        return NanAfter(planner, 30, "linear_velocity"), name

    monkeypatch.setattr(reproduce_run, "load_run_planner", nan_planner)
    args = [
        "reproduce",
        "--pipeline",
        PIPELINE,
        "--demo",
        DEMO2,
        "--planner",
        "offline",
        "--scenario",
        "nominal",
        "--no-progress",
    ]
    res = run([*args, "-o", tmp_path / "a"])
    assert res.exit_code == 1, res.output
    assert "run aborted (saved, marked aborted)" in res.output
    assert "non-finite command from planner at t=0.600 s (linear_velocity)" in res.output
    res = run([*args, "-o", tmp_path / "b", "--allow-aborted"])
    assert res.exit_code == 0, res.output
    metrics = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert metrics["end_state"] == "aborted"
    run_df = pd.read_parquet(tmp_path / "b" / "run.parquet")
    assert np.all(np.isfinite(run_df[list(COMMANDED_COLUMNS)].to_numpy()))


# ------------------------------------------------------------------ files


def test_rollout_refuses_a_non_finite_planner_output() -> None:
    with pytest.raises(RolloutError, match=r"non-finite quaternion at t = 0\.100 s"):
        rollout(
            NanAfter(LinePlanner(), 5, "quaternion"),
            np.array([0.0, 0.0, -0.002]),
            DOWN,
            0.02,
            max_time=2.0,
        )


def test_import_rtde_extreme_rotation_vector(tmp_path) -> None:
    csv = tmp_path / "rec.csv"
    write_rtde_csv(csv)
    df = pd.read_csv(csv)
    df.loc[7, "actual_TCP_pose_3"] = 1e200
    df.to_csv(csv, index=False)
    out = tmp_path / "d.parquet"
    res = run(["import-rtde", csv, "-o", out])
    one_line_error(res, 1, "actual_TCP_pose_3..5", "at row 7", "at most 2 pi")
    assert not out.exists()
    df.loc[7, "actual_TCP_pose_3"] = 2 * np.pi  # the identity, written the long way round
    df.loc[7, ["actual_TCP_pose_4", "actual_TCP_pose_5"]] = 0.0
    df.to_csv(csv, index=False)
    res = run(["import-rtde", csv, "-o", out])
    assert res.exit_code == 0, res.output
    assert np.all(np.isfinite(read_trajectory(out).data.select_dtypes("number").to_numpy()))


def test_quat_from_rotvec_is_finite_on_overflowing_vectors() -> None:
    r = np.array([[1e200, 1e200, 0.0], [1e308, -1e308, 1e308], [0.1, 0.2, 0.3]])
    q = quat_from_rotvec(r)
    assert np.all(np.isfinite(q))
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    a = np.linalg.norm(r[2] / 2)  # below the overflow the formula is untouched, bit for bit
    assert np.array_equal(q[2], np.r_[np.cos(a), r[2] / 2 * (np.sin(a) / a)])


def _demo_copy(path: Path, positions: np.ndarray | None = None) -> Path:
    d = read_trajectory(DEMO2)
    p = d.positions if positions is None else positions
    cols = {c: d.data[c].to_numpy() for c in ("fx", "fy", "fz", "tx", "ty", "tz")}
    write_trajectory(
        path, pose_frame(d.t, p, d.quaternions, **cols), kind="demo", meta=d.meta, wrench_frame="E"
    )
    return path


def test_demo_in_millimetres_is_refused(tmp_path) -> None:
    demo = _demo_copy(tmp_path / "mm.parquet", read_trajectory(DEMO2).positions * 1000.0)
    for method in ("ds", "dmp"):
        res = run(["fit", demo, "-o", tmp_path / "m.npz", "--method", method])
        one_line_error(res, 1, "looks like millimetres", "at most 5 m/s and 5 m", "columns x,y,z")
    assert not (tmp_path / "m.npz").exists()


def test_still_demo_is_refused_by_fit_and_reproduce(tmp_path) -> None:
    d = read_trajectory(DEMO2)
    demo = _demo_copy(tmp_path / "still.parquet", np.repeat(d.positions[:1], len(d), axis=0))
    res = run(["fit", demo, "-o", tmp_path / "m.npz", "--method", "dmp"])
    one_line_error(res, 1, "demo does not move")
    out = tmp_path / "run"
    res = run(
        [
            "reproduce",
            "--pipeline",
            PIPELINE,
            "--demo",
            demo,
            "--planner",
            "offline",
            "--scenario",
            "nominal",
            "-o",
            out,
            "--no-progress",
        ]
    )
    one_line_error(res, 1, "demo does not move", str(demo))
    assert not out.exists()


def test_force_spline_fits_dense_samples_and_bad_times_are_a_one_line_error() -> None:
    d = read_trajectory(DEMO2)
    t = np.linspace(d.t[0], d.t[-1], 50_000)  # 217 us apart: SciPy's GCV failed here
    f = np.interp(t, d.t, d.wrench[:, 2])
    profile = ForceProfile.fit(t, f)
    assert np.all(np.isfinite(profile.values)) and profile.lam > 0
    assert np.max(np.abs(profile.values - f)) < 0.5  # noiseless: GCV barely smooths
    with pytest.raises(DataError) as e:
        ForceProfile.fit(t[::-1], f)
    assert "cannot be fitted to 50000 samples" in str(e.value) and "--force-lam" in str(e.value)
    assert "strictly increasing" in str(e.value) and "\n" not in str(e.value)
