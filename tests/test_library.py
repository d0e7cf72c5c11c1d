"""The library face of posedyn: the README example, the lazy public names, a light import.

Start-up *times* are measured by benchmarks/cli_startup.py (no timing assertions here);
these tests check the cause of a slow start instead: which modules an import or a
``--help`` loads.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import posedyn_cli
from posedyn_cli.cli import COMMANDS, cli

REPO = Path(__file__).resolve().parents[1]
#: Modules too heavy for an import of the package or a ``--help``.
HEAVY = (
    "numpy",
    "pandas",
    "pyarrow",
    "numba",
    "mujoco",
    "rerun",
    "trimesh",
    "scipy",
    "matplotlib",
    "movement_primitives",
)


def readme_example(index: int = 0) -> str:
    text = (REPO / "README.md").read_text()
    section = text.split("## Use it as a library", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) > index, "no python block in 'Use it as a library'"
    return blocks[index]


@pytest.mark.slow
def test_readme_example_runs(monkeypatch, capsys) -> None:
    code = readme_example()
    assert len(code.strip().splitlines()) == 5
    monkeypatch.chdir(REPO)
    scope: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), scope)
    ro, model = scope["ro"], scope["model"]
    assert ro.done  # type: ignore[attr-defined]
    # done means within 3 mm of the end point (DONE_TOLERANCE)
    assert np.linalg.norm(ro.positions[-1] - model.x_end) < 3e-3  # type: ignore[attr-defined]
    assert capsys.readouterr().out.startswith("True")


@pytest.mark.slow
def test_readme_task_example_runs(monkeypatch, capsys) -> None:
    """The second block (the contact task from objects) runs after the first."""
    monkeypatch.chdir(REPO)
    scope: dict[str, object] = {}
    exec(compile(readme_example(0), "README.md", "exec"), scope)
    exec(compile(readme_example(1), "README.md", "exec"), scope)
    result = scope["result"]
    assert result.metrics["outcome"] == "completed"  # type: ignore[attr-defined]
    assert len(result.metrics["operator_resume_distances_m"]) == 2  # type: ignore[attr-defined]
    assert capsys.readouterr().out.splitlines()[-1].startswith("completed")


def test_package_docstring_example_is_the_readme_one() -> None:
    doc = posedyn_cli.__doc__ or ""
    lines = [ln.strip() for ln in readme_example().strip().splitlines()]
    for line in lines:
        assert line in doc


def test_every_public_name_resolves_to_its_module() -> None:
    assert set(posedyn_cli.__all__) == {"__version__", *posedyn_cli._EXPORTS}
    for name in posedyn_cli.__all__:
        value = getattr(posedyn_cli, name)
        if name in posedyn_cli._SUBMODULES:  # a subpackage (the planner registry)
            assert value.__name__ == posedyn_cli._EXPORTS[name], name
        elif name != "__version__":
            assert value.__module__ == posedyn_cli._EXPORTS[name] or value.__module__.startswith(
                "posedyn_cli."
            ), name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        posedyn_cli.nope  # noqa: B018


def test_py_typed_marker_ships() -> None:
    assert (Path(posedyn_cli.__file__).parent / "py.typed").is_file()
    assert "py.typed" in (REPO / "pyproject.toml").read_text()


def _loaded_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
        check=True,
    ).stdout.split("\n")[-2]
    return {m.split(".")[0] for m in out.split()}


def test_import_loads_no_heavy_module() -> None:
    loaded = _loaded_after("import posedyn_cli")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


@pytest.mark.parametrize("command", [None, *sorted(c.replace("_", "-") for c in COMMANDS)])
def test_help_loads_no_heavy_module(command: str | None) -> None:
    args = ["--help"] if command is None else [command, "--help"]
    code = (
        "from posedyn_cli.cli import cli\n"
        f"try:\n    cli({args!r}, prog_name='posedyn')\nexcept SystemExit:\n    pass"
    )
    loaded = _loaded_after(code)
    assert not loaded & set(HEAVY), (command, loaded & set(HEAVY))


def test_group_help_lists_every_command_with_its_summary() -> None:
    from click.testing import CliRunner

    res = CliRunner().invoke(cli, ["--help"])
    assert res.exit_code == 0
    flat = " ".join(res.output.split())
    for module, summary in COMMANDS.items():
        assert module.replace("_", "-") in res.output
        assert " ".join(summary.split()) in flat
        cmd = cli.get_command(None, module.replace("_", "-"))  # type: ignore[arg-type]
        assert cmd is not None and cmd.name == module.replace("_", "-")
