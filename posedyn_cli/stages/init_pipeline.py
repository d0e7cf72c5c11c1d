"""``init-pipeline``: a pipeline TOML for your own cell from a mold STL and a recording.

The template (the shipped ``pipelines/layup.toml``, every key commented) is copied with:

- ``[mold]``: the STL, the position and the rotation registered from the recording's
  contact samples (:func:`posedyn_cli.stages.register.run_register`, or a ``mold-pose/1``
  file); the cell samples a turned mold's height field over {B}'s xy plane;
- ``[supervisor]``: ``max_contact_force`` the UR e-series' built-in sensor range (50 N),
  ``max_desired_force`` the recording's 99th-percentile contact force, at most 80 % of it;
- ``[reproduce]``: the UR's 500 Hz control period, the planner stepped from the
  force-compensated pose (``planner_input``), the DS speed caps above the recording's;
- ``[cell]``: a near-rigid tool tip (``pad_stiffness`` 50 kN/m: 0.8 mm at 40 N) instead of
  the simulated layup tool's soft pad: the recording was made with the user's own tool;
- ``[control.admittance_c]``: ``damping`` raised with the stiffness so that the force loop
  stays as stable as the template's (loop gain ``k·dt/b_f`` = 0.5 per period; the paper's
  80 N·s/m on a 50 kN/m contact at 500 Hz is 1.25, which oscillates and stops at the
  sensor range).

Everything else keeps the template's values and comments.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from posedyn_cli.config import PipelineFile, load_pipeline
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.learning.recording_kind import check_kind, classify_demo
from posedyn_cli.stages.pipeline_tables import check_pipeline
from posedyn_cli.stages.register import read_mold_pose, run_register
from posedyn_cli.workspace import UR_SENSOR_FORCE

#: Normal force that counts as contact, N (the template's [supervisor] contact_force).
CONTACT_FORCE = 3.0
#: Control period of a UR e-series (500 Hz), s.
UR_CONTROL_PERIOD = 0.002
#: Tip pad stiffness of the generated cell, N/m (a near-rigid tool: the tip sinks F/k into
#: it, which the position error against a rigid tool's recording shows in full: 2.0 mm at
#: 40 N on 20 kN/m, 1.1 mm on 50 kN/m).
RIGID_PAD_STIFFNESS = 50000.0
#: Admittance C's force loop gain per control period on the pad, k·dt/b_f (the damping
#: b_f of the generated pipeline is chosen for it).
FORCE_LOOP_GAIN = 0.5


#: The tables init-pipeline sets keys in: the template must hold them (with every other
#: key their stages need), so that the written pipeline is the template's but for these.
TEMPLATE_TABLES = ("mold", "cell", "supervisor", "reproduce", "control.admittance_c")


def default_template() -> Path:
    """The shipped ``pipelines/layup.toml`` (a checkout's; pass --template otherwise)."""
    return Path(__file__).resolve().parents[2] / "pipelines" / "layup.toml"


def set_key(text: str, table: str, key: str, value: str) -> str:
    """Set ``key = value`` in ``[table]`` of TOML text, keeping every comment."""
    lines = text.splitlines(keepends=True)
    head = re.compile(r"^\s*\[+\s*([^\]]+?)\s*\]+\s*(#.*)?$")
    start = next(
        (i for i, ln in enumerate(lines) if (m := head.match(ln)) and m.group(1) == table), None
    )
    if start is None:
        return text + f"\n[{table}]\n{key} = {value}\n"
    end = next((i for i in range(start + 1, len(lines)) if head.match(lines[i])), len(lines))
    pat = re.compile(rf"^\s*{re.escape(key)}\s*=")
    for i in range(start + 1, end):
        if pat.match(lines[i]):
            lines[i] = f"{key} = {value}\n"
            return "".join(lines)
    last = end
    while last > start + 1 and not lines[last - 1].strip():
        last -= 1
    lines.insert(last, f"{key} = {value}\n")
    return "".join(lines)


def _has_key(text: str, table: str, key: str) -> bool:
    """Whether ``[table]`` of TOML text sets ``key``."""
    try:
        return key in tomllib.loads(text).get(table, {})
    except tomllib.TOMLDecodeError:
        return False


def read_template(path: Path) -> str:
    """The text of a pipeline template, checked as a whole before anything is done with it.

    Raises
    ------
    ConfigError
        If it is missing, not UTF-8 text, empty, not valid TOML, lacks a table of
        :data:`TEMPLATE_TABLES`, or a table has an unknown key or a bad value (it would
        not load in the stages as written).
    """
    if not path.is_file():
        raise ConfigError("no such pipeline template (give --template)", path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError("not a pipeline template: not UTF-8 text", path) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", path) from None
    if not text.strip():
        raise ConfigError("the pipeline template is empty, expected a pipeline TOML", path)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", path) from None
    pipeline = load_pipeline(path)
    for name in TEMPLATE_TABLES:
        if not _has_table(pipeline, name):
            raise ConfigError(
                f"the pipeline template has no [{name}] table (init-pipeline sets keys of "
                f"[{'], ['.join(TEMPLATE_TABLES)}]; start from pipelines/layup.toml)",
                path,
            )
    check_pipeline(pipeline)
    return text


def _has_table(pipeline: PipelineFile, dotted: str) -> bool:
    node: object = pipeline.data
    for part in dotted.split("."):
        if not isinstance(node, dict) or not isinstance(node.get(part), dict):
            return False
        node = node[part]
    return True


def check_written(tmp: Path, output: Path, template: Path) -> None:
    """Re-read the pipeline written to ``tmp`` (to be renamed onto ``output``) as the stages will.

    Raises
    ------
    ConfigError
        Naming the template, if the written file does not load.
    """
    try:
        written = load_pipeline(tmp)
        check_pipeline(dataclasses.replace(written, path=output))
    except ConfigError as exc:
        reason = str(exc).removeprefix(f"{tmp}: ").removeprefix(f"{output}: ")
        raise ConfigError(
            f"the pipeline written from this template would not load ({reason})", template
        ) from None


def _toml_list(v: np.ndarray, digits: int = 6) -> str:
    return "[" + ", ".join(f"{float(x):.{digits}f}" for x in v) + "]"


@dataclass(frozen=True)
class InitResult:
    """The written pipeline and what was set in it (lines for the terminal)."""

    output: Path
    lines: tuple[str, ...]
    warnings: tuple[str, ...]


@writes_outputs("output")
def init_pipeline(
    stl: str | Path,
    demo: str | Path,
    output: str | Path,
    mold_pose: str | None = None,
    template: str | Path | None = None,
    accept: str | None = None,
) -> InitResult:
    """Write a pipeline for the cell of ``demo`` (an imported recording) and ``stl``.

    The recording must be a stroke along a surface
    (:mod:`posedyn_cli.learning.recording_kind`) unless ``accept`` names its kind; the
    pipeline's header comment then says it was accepted.

    Raises
    ------
    ConfigError
        If the template is missing or not a loadable pipeline (:func:`read_template`), the
        mold pose is bad, or the written pipeline would not load (nothing is written then).
    DataError
        If the demo has no force, is not a stroke (and not accepted), or the registration
        fails.
    """
    stl, demo, output = Path(stl), Path(demo), Path(output)
    tpl = Path(template) if template is not None else default_template()
    text = read_template(tpl)
    check_output_file(output, (stl, demo, tpl))
    tr = read_trajectory(demo)
    if not tr.has_wrench:
        raise DataError(
            "the demo has no wrench columns: fit and reproduce need its force "
            "(import the recording with actual_TCP_force)",
            demo,
        )
    kind = classify_demo(tr, contact_force=CONTACT_FORCE)
    try:
        accepted = check_kind(kind, accept)
    except ValueError as exc:
        raise DataError(str(exc), demo) from None
    recording = "" if kind is None else kind.line()
    if accepted and kind is not None:
        recording += f"; accepted with --accept {kind.kind}"
    warnings: list[str] = []
    if mold_pose is None:
        reg = run_register(demo, stl)
        pos, rot = reg.registration.position, reg.registration.rotation
        warnings += list(reg.warnings)
    else:
        try:
            pos, rot = read_mold_pose(mold_pose)
        except ConfigError as exc:
            raise ConfigError(f"--mold-pose: {exc}") from None
    angle = float(np.linalg.norm(rot))
    fz = tr.wrench[:, 2]
    contact = fz[fz >= CONTACT_FORCE]
    f99 = float(np.percentile(contact, 99)) if len(contact) else 0.0
    max_desired = min(0.8 * UR_SENSOR_FORCE, math.ceil(f99)) if f99 > 0 else 0.8 * UR_SENSOR_FORCE
    p, t = tr.positions, tr.t
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    v99 = float(np.percentile(speed, 99))
    lin_cap = max(0.1, math.ceil(20 * 1.25 * v99) / 20)
    try:
        rel = stl.resolve().relative_to(output.resolve().parent)
        stl_text = str(rel)
    except ValueError:
        stl_text = str(stl.resolve())
    header = (
        f"# posedyn pipeline for your own cell: written by posedyn init-pipeline from {demo.name}"
        f" and {stl.name}.\n"
    )
    if recording:
        header += f"# {recording}\n"
    first = text.splitlines(keepends=True)[0]
    # the template's title comment is replaced; a template that starts with a key keeps it
    text = header + text[len(first) :] if first.lstrip().startswith("#") else header + text
    text = set_key(text, "mold", "stl", f'"{stl_text}"')
    text = set_key(text, "mold", "position", _toml_list(pos))
    if angle > 0.0:
        text = set_key(text, "mold", "rotation", _toml_list(rot, 8))
    text = set_key(text, "supervisor", "max_contact_force", f"{UR_SENSOR_FORCE:g}")
    text = set_key(text, "supervisor", "max_desired_force", f"{float(max_desired):g}")
    text = set_key(text, "cell", "control_period", f"{UR_CONTROL_PERIOD:g}")
    if _has_key(text, "reproduce", "control_period"):  # a template with the older key
        text = set_key(text, "reproduce", "control_period", f"{UR_CONTROL_PERIOD:g}")
    text = set_key(text, "reproduce", "planner_input", '"force-compensated"')
    text = set_key(text, "reproduce", "planner_max_linear_speed", f"{lin_cap:g}")
    text = set_key(text, "cell", "pad_stiffness", f"{RIGID_PAD_STIFFNESS:g}")
    damping = RIGID_PAD_STIFFNESS * UR_CONTROL_PERIOD / FORCE_LOOP_GAIN
    text = set_key(text, "control.admittance_c", "damping", f"{damping:g}")
    with atomic_path(output) as tmp:
        tmp.write_text(text, encoding="utf-8")
        check_written(tmp, output, tpl)
    if f99 > UR_SENSOR_FORCE:
        warnings.append(
            f"the demo presses up to {f99:.0f} N (99th percentile), beyond the "
            f"{UR_SENSOR_FORCE:g} N sensor range: the desired force is clipped to "
            f"{max_desired:g} N"
        )
    lines = ((recording,) if recording else ()) + (
        f"[mold] stl = {stl_text}, position = {_toml_list(pos, 5)} m, rotation = "
        f"{_toml_list(rot, 5)} rad ({math.degrees(angle):.3f} deg)",
        f"[supervisor] max_contact_force = {UR_SENSOR_FORCE:g} N, max_desired_force = "
        f"{max_desired:g} N (the demo's contact force: 99th percentile {f99:.1f} N)",
        f"[cell] control_period = {UR_CONTROL_PERIOD:g} s; [reproduce] planner_input = "
        f"force-compensated, planner_max_linear_speed = {lin_cap:g} m/s",
        f"[cell] pad_stiffness = {RIGID_PAD_STIFFNESS:g} N/m (a near-rigid tool tip), "
        f"[control.admittance_c] damping = {damping:g} N*s/m (force loop gain "
        f"{FORCE_LOOP_GAIN:g} per period)",
    )
    return InitResult(output, lines, tuple(warnings))
