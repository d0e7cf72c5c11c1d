"""import-table (issue 19, item 5): any arm's table of time, pose and wrench → the demo that
import-rtde writes from the same motion, whatever the units, orientation and wrench frame."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner, Result
from scipy.spatial.transform import Rotation
from ur_recordings import Recording, table_recording, write_ur_rtde

from posedyn_cli.cli import cli
from posedyn_cli.io.column_map import read_column_map
from posedyn_cli.io.trajectory import POSE_COLUMNS, WRENCH_COLUMNS, read_trajectory

REPO = Path(__file__).resolve().parents[1]
#: A sensor frame in the TCP frame: 4 cm up the tool, turned 30 deg about its axis.
SENSOR = np.array([0.0, 0.0, -0.04, 0.0, 0.0, np.radians(30.0)])


def _run(*args: object) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def rec() -> Recording:
    return table_recording(seed=4)


def _parts(rec: Recording) -> tuple[np.ndarray, np.ndarray, Rotation, np.ndarray, np.ndarray]:
    """Times (s), TCP positions (m, {B}), orientations, and the external wrench on the tool
    in {B}'s axes about the TCP (N, N·m), as UR records it."""
    r = Rotation.from_rotvec(rec.tcp_pose[:, 3:])
    return rec.t, rec.tcp_pose[:, :3], r, rec.tcp_force[:, :3], rec.tcp_force[:, 3:]


def _write(path: Path, cols: dict[str, np.ndarray], text: str) -> tuple[Path, Path]:
    df = pd.DataFrame(cols)
    if path.suffix == ".parquet":
        df.to_parquet(path)
    else:
        df.to_csv(path, index=False, sep=";" if path.suffix == ".txt" else ",")
    cmap = path.with_suffix(".toml")
    cmap.write_text(text)
    return path, cmap


def table_m_quaternion_tool(rec: Recording, d: Path) -> tuple[Path, Path]:
    """m, s, a quaternion (columns in x, y, z, w order), the wrench in the TCP's axes."""
    t, p, r, f, tau = _parts(rec)
    q = r.as_quat()  # x, y, z, w
    fe, te = r.inv().apply(f), r.inv().apply(tau)
    cols = {"qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3], "time": t}
    cols |= {"px": p[:, 0], "py": p[:, 1], "pz": p[:, 2]}
    cols |= {f"F{i}": fe[:, i] for i in range(3)} | {f"M{i}": te[:, i] for i in range(3)}
    return _write(
        d / "m_quat.csv",
        cols,
        """
[columns]
t = "time"
position = ["px", "py", "pz"]
quaternion = ["qw", "qx", "qy", "qz"]
force = ["F0", "F1", "F2"]
torque = ["M0", "M1", "M2"]

[wrench]
frame = "E"
""",
    )


def table_mm_deg_base(rec: Recording, d: Path) -> tuple[Path, Path]:
    """mm, ms, a rotation vector in degrees, the wrench in {B} (torque in N·mm)."""
    t, p, r, f, tau = _parts(rec)
    rv = np.degrees(r.as_rotvec())
    cols = {"t_ms": t * 1e3}
    cols |= {k: p[:, i] * 1e3 for i, k in enumerate("XYZ")}
    cols |= {k: rv[:, i] for i, k in enumerate(("RX", "RY", "RZ"))}
    cols |= {f"f{k}": f[:, i] for i, k in enumerate("xyz")}
    cols |= {f"t{k}": tau[:, i] * 1e3 for i, k in enumerate("xyz")}
    return _write(
        d / "mm_deg.txt",
        cols,
        """
[columns]
t = "t_ms"
position = ["X", "Y", "Z"]
rotvec = ["RX", "RY", "RZ"]
force = ["fx", "fy", "fz"]
torque = ["tx", "ty", "tz"]

[units]
time = "ms"
length = "mm"
angle = "deg"
torque = "N*mm"
""",
    )


def table_franka(rec: Recording, d: Path) -> tuple[Path, Path]:
    """franka_ros: O_T_EE as 16 column-major numbers, O_F_ext_hat_K in {B}; Parquet."""
    t, p, r, f, tau = _parts(rec)
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = r.as_matrix()
    m[:, :3, 3] = p
    m[:, 3, 3] = 1.0
    flat = m.transpose(0, 2, 1).reshape(len(t), 16)  # column-major
    cols = {"time": t} | {f"O_T_EE_{k}": flat[:, k] for k in range(16)}
    w = np.hstack([f, tau])
    cols |= {f"O_F_ext_hat_K_{k}": w[:, k] for k in range(6)}
    names = ", ".join(f'"O_T_EE_{k}"' for k in range(16))
    return _write(
        d / "franka.parquet",
        cols,
        f"""
robot = "Franka Emika Panda"
[columns]
t = "time"
matrix = [{names}]
force = ["O_F_ext_hat_K_0", "O_F_ext_hat_K_1", "O_F_ext_hat_K_2"]
torque = ["O_F_ext_hat_K_3", "O_F_ext_hat_K_4", "O_F_ext_hat_K_5"]
""",
    )


def table_kuka(rec: Recording, d: Path) -> tuple[Path, Path]:
    """KUKA: X, Y, Z (mm), A, B, C (deg, ZYX), a sensor's reading of the tool's action on
    the surface in the sensor's axes about its origin, offset from the TCP."""
    t, p, r, f, tau = _parts(rec)
    abc = np.degrees(r.as_euler("ZYX"))
    rs = r * Rotation.from_rotvec(SENSOR[3:])
    origin = p + r.apply(SENSOR[:3])
    tau_o = tau - np.cross(origin - p, f)  # the torque about the sensor's origin
    fs, ts = -rs.inv().apply(f), -rs.inv().apply(tau_o)
    cols = {"sec": t} | {k: p[:, i] * 1e3 for i, k in enumerate("XYZ")}
    cols |= {k: abc[:, i] for i, k in enumerate("ABC")}
    cols |= {f"F{k}": fs[:, i] for i, k in enumerate("xyz")}
    cols |= {f"T{k}": ts[:, i] for i, k in enumerate("xyz")}
    s = [*(SENSOR[:3] * 1e3), *np.degrees(SENSOR[3:])]
    return _write(
        d / "kuka.csv",
        cols,
        f"""
robot = "KUKA LBR iiwa"
[columns]
t = "sec"
position = ["X", "Y", "Z"]
euler_zyx = ["A", "B", "C"]
force = ["Fx", "Fy", "Fz"]
torque = ["Tx", "Ty", "Tz"]
[units]
length = "mm"
angle = "deg"
[wrench]
frame = "sensor"
acts_on = "surface"
sensor = [{", ".join(repr(float(v)) for v in s)}]
""",
    )


TABLES = {
    "m-quaternion-tool": table_m_quaternion_tool,
    "mm-deg-base": table_mm_deg_base,
    "franka-matrix": table_franka,
    "kuka-euler-sensor": table_kuka,
}


@pytest.fixture(scope="module")
def reference(rec, tmp_path_factory) -> Path:
    """The same recording imported by import-rtde."""
    d = tmp_path_factory.mktemp("ur")
    out = d / "ur.parquet"
    res = _run("import-rtde", write_ur_rtde(d / "rec.csv", rec), "-o", out, "--contact-only")
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.parametrize("name", list(TABLES))
def test_each_layout_imports_to_the_same_demo_as_import_rtde(rec, reference, tmp_path, name):
    table, cmap = TABLES[name](rec, tmp_path)
    out = tmp_path / "demo.parquet"
    res = _run("import-table", table, "--map", cmap, "-o", out, "--contact-only")
    assert res.exit_code == 0, res.output
    assert "recording: a stroke along a surface" in res.stdout
    mine, ur = read_trajectory(out, kinds=("demo",)), read_trajectory(reference)
    assert len(mine) == len(ur) and mine.wrench_frame == "E"
    np.testing.assert_allclose(mine.t, ur.t, atol=1e-9)
    np.testing.assert_allclose(mine.positions, ur.positions, atol=1e-9)
    np.testing.assert_allclose(mine.quaternions, ur.quaternions, atol=1e-9)
    # N: the spike at touch-down (up to 260 N in 30 ms) turns a time stamp's rounding
    # (ms, ns) into micronewtons where it is resampled
    np.testing.assert_allclose(mine.wrench, ur.wrench, atol=1e-5)
    assert mine.meta["stage"] == "import-table" and mine.meta["source"] == "robot"
    a, b = mine.meta["recording_kind"], ur.meta["recording_kind"]
    assert a["kind"] == b["kind"] == "stroke"
    assert a["span_along_surface"] == pytest.approx(b["span_along_surface"], abs=1e-9)


def test_mm_deg_base_equals_m_quaternion_tool(rec, tmp_path):
    """The brief's pair: a table in mm/deg with a {B} wrench and one in m/quaternion with
    an {E} wrench, the same motion, without --contact-only (the whole recording)."""
    outs = []
    for name in ("mm-deg-base", "m-quaternion-tool"):
        table, cmap = TABLES[name](rec, tmp_path)
        out = tmp_path / f"{name}.parquet"
        assert _run("import-table", table, "--map", cmap, "-o", out).exit_code == 0
        outs.append(read_trajectory(out).data)
    a, b = outs
    cols = list(POSE_COLUMNS) + list(WRENCH_COLUMNS)
    np.testing.assert_allclose(a[cols].to_numpy(), b[cols].to_numpy(), atol=1e-5)
    assert np.abs(a["fz"]).max() > 100  # the wrench is there, not zeros on both sides


def test_a_table_import_reaches_fit(rec, tmp_path):
    table, cmap = table_franka(rec, tmp_path)
    demo = tmp_path / "demo.parquet"
    assert _run("import-table", table, "--map", cmap, "-o", demo, "--contact-only").exit_code == 0
    res = _run("fit", demo, "-o", tmp_path / "m.npz")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "m.npz").is_file()


def test_a_tool_offset_moves_the_tip_as_import_rtde_does(rec, tmp_path):
    off = "0,0,0.05,0,0,0.3"
    table, cmap = table_mm_deg_base(rec, tmp_path)
    src = write_ur_rtde(tmp_path / "rec.csv", rec)
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    assert _run("import-table", table, "--map", cmap, "-o", a, "--tool-offset", off).exit_code == 0
    assert _run("import-rtde", src, "-o", b, "--tool-offset", off).exit_code == 0
    ta, tb = read_trajectory(a), read_trajectory(b)
    np.testing.assert_allclose(ta.positions, tb.positions, atol=1e-9)
    np.testing.assert_allclose(ta.wrench, tb.wrench, atol=1e-5)


# ---------------------------------------------------------------- refusals
GOOD_MAP = """
[columns]
t = "time"
position = ["px", "py", "pz"]
quaternion = ["qw", "qx", "qy", "qz"]
force = ["F0", "F1", "F2"]
torque = ["M0", "M1", "M2"]
[wrench]
frame = "E"
"""
BAD_MAPS = {
    "unknown key": (GOOD_MAP.replace("quaternion =", "quat ="), "unknown key columns.quat"),
    "unknown table": (GOOD_MAP + "[sensor]\nx = 1\n", "unknown key 'sensor'"),
    "no time": (GOOD_MAP.replace('t = "time"\n', ""), "key columns.t missing"),
    "two orientations": (
        GOOD_MAP.replace("[wrench]", 'rotvec = ["a", "b", "c"]\n[wrench]'),
        "keys columns.quaternion/rotvec/euler_zyx/matrix: 2 given",
    ),
    "no orientation": (
        GOOD_MAP.replace('quaternion = ["qw", "qx", "qy", "qz"]\n', ""),
        "0 given (none), expected exactly one orientation",
    ),
    "short position": (
        GOOD_MAP.replace('["px", "py", "pz"]', '["px", "py"]'),
        "key columns.position: ['px', 'py'], expected a list of 3 column names",
    ),
    "unit": (GOOD_MAP + '[units]\nlength = "cm"\n', "key units.length: 'cm', expected one of"),
    "frame": (GOOD_MAP.replace('frame = "E"', 'frame = "tool"'), "key wrench.frame: 'tool'"),
    "sensor without frame": (
        GOOD_MAP.replace('frame = "E"', 'frame = "E"\nsensor = [0, 0, 0, 0, 0, 0]'),
        'key wrench.sensor: given with frame = "E"',
    ),
    "sensor far": (
        GOOD_MAP.replace('frame = "E"', 'frame = "sensor"\nsensor = [0, 0, 2, 0, 0, 0]'),
        "key wrench.sensor z: is 2.0",
    ),
    "acts_on": (GOOD_MAP + 'acts_on = "hand"\n', "key wrench.acts_on: 'hand'"),
    "torque alone": (
        GOOD_MAP.replace('force = ["F0", "F1", "F2"]\n', ""),
        "key columns.torque: given without columns.force",
    ),
    "not toml": ("[columns\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", list(BAD_MAPS))
def test_a_bad_column_map_is_a_usage_error_naming_the_key(rec, tmp_path, case):
    text, words = BAD_MAPS[case]
    table, cmap = table_m_quaternion_tool(rec, tmp_path)
    cmap.write_text(text)
    out = tmp_path / "demo.parquet"
    res = _run("import-table", table, "--map", cmap, "-o", out)
    assert res.exit_code == 2, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {cmap}: "), err
    assert words in err[0]
    assert not out.exists()


def test_a_missing_map_is_a_usage_error(rec, tmp_path):
    table, _ = table_m_quaternion_tool(rec, tmp_path)
    res = _run("import-table", table, "--map", tmp_path / "none.toml", "-o", tmp_path / "d.parquet")
    assert res.exit_code == 2 and "no such column map" in res.stderr


def _edit(column: str, fn):
    def edit(df: pd.DataFrame) -> pd.DataFrame:
        df = df.copy()
        df[column] = fn(df[column].to_numpy().astype(object))
        return df

    return edit


def _drop(column: str):
    return lambda df: df.drop(columns=[column])


BAD_DATA = {
    "a column the map names": (_drop("py"), "no column(s) 'py' (key columns.position of"),
    "text": (_edit("pz", lambda v: np.where(np.arange(len(v)) == 5, "abc", v)), "column 'pz'"),
    "time backwards": (
        _edit("time", lambda v: np.where(np.arange(len(v)) == 7, v[0], v)),
        "column 'time' is not strictly increasing at row 7",
    ),
    "not a unit quaternion": (
        _edit("qx", lambda v: v + 0.5),
        "columns qw,qx,qy,qz: quaternion norm",
    ),
    "millimetres read as metres": (
        _edit("px", lambda v: v * 1e3),
        "columns px,py,pz: TCP",
    ),
    "two rows": (lambda df: df.iloc[:2], "2 samples over"),
    "one row": (lambda df: df.iloc[:1], "has 1 sample rows, expected at least 2"),
}


@pytest.mark.parametrize("case", list(BAD_DATA))
def test_bad_data_is_a_data_error_in_one_line(rec, tmp_path, case):
    edit, words = BAD_DATA[case]
    table, cmap = table_m_quaternion_tool(rec, tmp_path)
    edit(pd.read_csv(table)).to_csv(table, index=False)
    out = tmp_path / "demo.parquet"
    res = _run("import-table", table, "--map", cmap, "-o", out)
    assert res.exit_code == 1, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"posedyn: error: {table}: "), err
    assert words in err[0]
    assert not out.exists()


def test_a_matrix_without_a_rotation_is_refused(rec, tmp_path):
    table, cmap = table_franka(rec, tmp_path)
    df = pd.read_parquet(table)
    df.loc[3, "O_T_EE_0"] = 3.0
    df.to_parquet(table)
    res = _run("import-table", table, "--map", cmap, "-o", tmp_path / "d.parquet")
    assert res.exit_code == 1
    assert "the 4x4 matrix at row 3 has no rotation" in res.stderr


def test_a_table_without_force_needs_no_force(rec, tmp_path):
    table, cmap = table_m_quaternion_tool(rec, tmp_path)
    text = cmap.read_text()
    cmap.write_text(re.sub(r"(force|torque) = .*\n", "", text))
    out = tmp_path / "d.parquet"
    res = _run("import-table", table, "--map", cmap, "-o", out)
    assert (
        res.exit_code == 1
        and "no force columns" in res.stderr
        and "key columns.force" in res.stderr
    )
    res = _run("import-table", table, "--map", cmap, "-o", out, "--no-force")
    assert res.exit_code == 0, res.output
    assert not read_trajectory(out).has_wrench


# ---------------------------------------------------------------- the documentation
def test_the_documented_column_maps_parse(tmp_path):
    text = (REPO / "docs" / "import-table.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 3
    for k, block in enumerate(blocks):
        path = tmp_path / f"map{k}.toml"
        path.write_text(block)
        cmap = read_column_map(path)
        assert cmap.t and cmap.rotation
