"""The paper's figures are data (report/paper_figures.py), read by report/paper.py."""

from __future__ import annotations

import ast
import inspect
import math

import pytest

from posedyn_cli.report import paper_figures
from posedyn_cli.report.paper import PAPER_FIGURES, UNIT_SCALES, load_paper_figures


def test_the_figures_module_holds_only_literals() -> None:
    tree = ast.parse(inspect.getsource(paper_figures))
    for node in tree.body:
        if isinstance(node, ast.Expr):  # the docstring
            continue
        assert isinstance(node, ast.Assign | ast.AnnAssign), ast.dump(node)
        assert node.value is not None
        names = {n.id for n in ast.walk(node.value) if isinstance(n, ast.Name)}
        # the windows shared by several figures are named strings of the same module
        assert names <= {"EXECUTE", "WHOLE_PROCESS", "ALL_SAMPLES", "MOTION_START"}
        assert not any(isinstance(n, ast.Call) for n in ast.walk(node.value))


def test_every_figure_is_read_with_the_scale_of_its_unit() -> None:
    assert len(PAPER_FIGURES) == len(paper_figures.FIGURES) == 20
    for f, e in zip(PAPER_FIGURES, paper_figures.FIGURES, strict=True):
        assert f.scale == UNIT_SCALES[str(e["unit"])]
        assert f.source.endswith(("_m", "_rad", "_n", "_s", "coverage")) or not f.source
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
    ],
)
def test_a_bad_entry_is_refused_by_index(change: dict[str, object], message: str) -> None:
    good = dict(paper_figures.FIGURES[0])
    with pytest.raises(ValueError, match=rf"paper figure 1: .*{message}"):
        load_paper_figures([good, {**good, **change}])
    missing = {k: v for k, v in good.items() if k != "source"}
    with pytest.raises(ValueError, match=r"paper figure 0: missing or unknown keys \['source'\]"):
        load_paper_figures([missing])
