"""Output paths that would destroy data are refused; aborted runs do not replace good ones.

Every subcommand's file outputs: an existing directory, a parent that is not a writable
directory, or one of the command's own inputs is refused with one line, exit 1 or 2, and
nothing on disk changes. ``reproduce -o`` replaces only a run or repeats directory of
posedyn (or an empty one). The inputs are copies, so a failing check cannot harm the
shipped data.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from run_dir_fakes import make_run_dir
from test_bad_input_table import COMMANDS, DIR_OUTPUT, good  # noqa: F401 (the fixture)

from posedyn_cli.cli import cli

REPO = Path(__file__).resolve().parents[1]
#: For each command, the input slot that ``-o`` may wrongly name.
OUTPUT_IS_INPUT = {
    "demo-record-2": "reference",
    "normals": "demo1",
    "normals-mold": "demo1",
    "fit": "demo2",
    "plan": "model",
    "compare-golden": "golden",
    "import-rtde": "csv",
    "demo-record-1": "pipeline",
}
FILE_COMMANDS = sorted(c for c in COMMANDS if c not in DIR_OUTPUT)


@pytest.fixture
def inputs(good: dict[str, Path], tmp_path: Path) -> dict[str, Path]:  # noqa: F811
    """Copies of the good inputs in ``tmp_path/in`` (the pipeline with an absolute mold)."""
    d = tmp_path / "in"
    d.mkdir()
    out = {}
    for k, p in good.items():
        out[k] = d / p.name
        if p.is_dir():
            shutil.copytree(p, out[k])
        elif k == "pipeline":
            out[k].write_text(
                p.read_text().replace('"../datasets/mold.stl"', f'"{REPO}/datasets/mold.stl"')
            )
        else:
            shutil.copy(p, out[k])
    return out


def _tree(d: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(d.rglob("*"))
    }


def _refused(args: list, code: int | tuple[int, ...], words: str, root: Path) -> None:
    before = _tree(root)
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code in (code if isinstance(code, tuple) else (code,)), res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert "Traceback" not in res.output
    assert _tree(root) == before


@pytest.mark.parametrize("cmd", FILE_COMMANDS)
def test_a_directory_as_output_file_is_refused(inputs, tmp_path, cmd) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    # 2 where click's path type finds it, 1 where the stage does
    _refused(COMMANDS[cmd](inputs, out), (1, 2), "is a directory", tmp_path)


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_an_output_under_a_file_is_refused(inputs, tmp_path, cmd) -> None:
    (tmp_path / "afile").write_text("mine")
    _refused(COMMANDS[cmd](inputs, tmp_path / "afile" / "out"), 1, "is not a directory", tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in read-only directories")
@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_an_output_in_a_read_only_directory_is_refused(inputs, tmp_path, cmd) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _refused(COMMANDS[cmd](inputs, ro / "out"), 1, "not writable", tmp_path)
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize(("cmd", "slot"), sorted(OUTPUT_IS_INPUT.items()))
def test_an_output_that_is_an_input_is_refused(inputs, tmp_path, cmd, slot) -> None:
    _refused(COMMANDS[cmd](inputs, inputs[slot]), 2, "is the input", tmp_path)


def test_compare_outputs_must_differ_from_each_other_and_from_the_runs(inputs, tmp_path) -> None:
    run = inputs["run"]
    _refused(
        ["compare", run, "-o", tmp_path / "c.md", "--csv", tmp_path / "c.md"],
        2,
        "the same file as -o",
        tmp_path,
    )
    _refused(["compare", run, "-o", run / "metrics.json"], 2, "is the input", tmp_path)
    _refused(
        ["compare", run, "-o", tmp_path / "c.md", "--write-golden", run / "run.parquet"],
        2,
        "is the input",
        tmp_path,
    )


@pytest.mark.parametrize("cmd", sorted(DIR_OUTPUT))
def test_reproduce_replaces_only_its_own_directories(inputs, tmp_path, cmd, monkeypatch) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    _refused(COMMANDS[cmd](inputs, out), 1, "not a posedyn run directory", tmp_path)
    run = make_run_dir(tmp_path / "run")
    (run / "notes.txt").write_text("mine")  # a run directory with a file added
    _refused(COMMANDS[cmd](inputs, run), 1, "notes.txt", tmp_path)
    (tmp_path / "file").write_text("mine")
    _refused(COMMANDS[cmd](inputs, tmp_path / "file"), 2, "is a file", tmp_path)
    _refused(COMMANDS[cmd](inputs, inputs["demo2"].parent), 2, "holds the input", tmp_path)
    monkeypatch.chdir(out)
    _refused(COMMANDS[cmd](inputs, Path(".")), 2, "current directory", tmp_path)
    _refused(COMMANDS[cmd](inputs, Path("..")), 2, "current directory", tmp_path)


def test_an_aborted_run_goes_beside_a_good_one_unless_allowed(inputs, tmp_path) -> None:
    strict = tmp_path / "strict.toml"
    strict.write_text(
        inputs["pipeline"]
        .read_text()
        .replace("max_contact_force = 50.0", "max_contact_force = 5.0")
    )
    out = tmp_path / "run"
    res = CliRunner().invoke(cli, COMMANDS["reproduce-offline"](inputs, out))
    assert res.exit_code == 0, res.output
    good_run = _tree(out)
    args = COMMANDS["reproduce-offline"]({**inputs, "pipeline": strict}, out)
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 1 and "previous run in" in res.stderr, res.output
    assert _tree(out) == good_run
    beside = tmp_path / "run.aborted"
    assert json.loads((beside / "metrics.json").read_text())["aborted"]
    # with --allow-aborted the aborted run replaces the good one
    res = CliRunner().invoke(cli, [*map(str, args), "--allow-aborted"])
    assert res.exit_code == 0, res.output
    assert json.loads((out / "metrics.json").read_text())["aborted"]
    # an aborted run replaces an aborted one (nothing good is lost)
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 1 and "previous run" not in res.stderr, res.output
    assert json.loads((out / "metrics.json").read_text())["aborted"]
