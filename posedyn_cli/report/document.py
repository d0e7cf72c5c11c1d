"""The whole ``comparison.md``: one pipeline's runs, or chains of pipelines side by side."""

from __future__ import annotations

from collections.abc import Sequence

from posedyn_cli.io.run_dir import RunDir
from posedyn_cli.report.statistics import Chain, Row, sweep_info
from posedyn_cli.report.tables import (
    aborted_table,
    incomplete_table,
    left_out_table,
    paper_apart_table,
    paper_table,
    results_table,
    side_by_side_table,
)

__all__ = ["markdown_document", "side_by_side_document"]


def markdown_document(rows: Sequence[Row], runs: Sequence[RunDir]) -> str:
    """The whole ``comparison.md`` of one pipeline's runs (or one sweep's).

    Parameters
    ----------
    rows : sequence of Row
        From :func:`~posedyn_cli.report.statistics.aggregate`.
    runs : sequence of RunDir
        The runs behind ``rows``, at least one (the first names the pipeline or sweep).

    Returns
    -------
    str
        Results, aborted, left-out and incomplete runs, the paper's figures, definitions.
    """
    first = runs[0]
    pipeline = first.metrics.get("pipeline")
    sweep = sweep_info(first)
    origin = (
        f"{len(runs)} run(s) of a sweep: {len(rows)} row(s) of design points over the "
        f"base pipeline `{sweep.get('sweep_base_pipeline', '?')}` (sha256 "
        f"`{str(sweep.get('sweep_base_sha256'))[:16]}`)."
        if sweep
        else f"{len(runs)} run(s) of pipeline `{pipeline}` (sha256 `{first.pipeline_sha256[:16]}`)."
    )
    return "\n".join(
        [
            "# posedyn comparison",
            "",
            origin,
            "",
            "## Results",
            "",
            "Mean ± sample standard deviation over the usable runs: aborted runs, and "
            "runs whose figures mean nothing for their row (shorter than the completion "
            "floor, a scenario's perturbation that never happened), are counted, listed "
            "below and not averaged in.",
            "",
            results_table(rows),
            "",
            "## Aborted runs",
            "",
            aborted_table(rows),
            "",
            "## Runs left out",
            "",
            left_out_table(rows),
            "",
            "## Incomplete runs",
            "",
            incomplete_table(rows),
            "",
            "## The paper's figures",
            "",
            "Real UR5e, paper §3.2 (Actuators 2023, 12(4):179), each beside ours (simulated cell, "
            "mean ± sd over the row's usable runs) taken over the paper's own window: the "
            "window in the paper's words, then the samples of ours that make it.",
            "",
            paper_table(rows),
            "",
            "Figures that cannot be compared with ours, and why:",
            "",
            paper_apart_table(rows),
            "",
            "## Definitions",
            "",
            "- Position error: distance from the tool tip to the demo polyline; orientation error: "
            "angle to the demo orientation slerped at the nearest point; force error: measured "
            "minus desired normal force. RMSEs over the execute subtask (in contact) unless "
            "the column names the paper's window: 'whole process' is every sample outside the "
            "operator's holds (the paper has no desired force while held), 'all samples' every "
            "sample.",
            "- Max abs force error 'after 0.5 s' leaves out the first 0.5 s after each contact "
            "onset (ours); 'after motion start' leaves out only the first 0.5 s of the run (the "
            "paper's 'except for the beginning of motion'); both over the execute subtask.",
            "- Executing independently (the paper's interaction run): the execute samples "
            "outside each of the hand's interactions, from its grab to the recontact after "
            "its release; its max force error also leaves out the first 0.5 s of the run and "
            "after each recontact (the contact's onset).",
            "- Completion: the run's outcome is `completed`: it ended within the completion "
            "tolerance (3 mm) of the demo's end point, traversed at least the completion "
            "coverage (90 %) of the demo path in contact and lasted at least the completion "
            "floor (1 s), by default (`[metrics]`; posedyn_cli/outcome.py). Coverage: share of "
            "the demo path length traversed in contact (projected arc parameter).",
            "- Resume distance: per run, the largest |arc length along the demo| between the point "
            "where the operator released the arm and the point where it touched the mold again.",
            "- Real-time factor: simulated time / wall time of the control loop "
            "(machine-dependent).",
            "",
        ]
    )


def side_by_side_document(chains: Sequence[Chain]) -> str:
    """The ``comparison.md`` of ``compare --side-by-side``.

    Parameters
    ----------
    chains : sequence of Chain
        From :func:`~posedyn_cli.report.statistics.split_chains`, in the order given.

    Returns
    -------
    str
        The side-by-side table, then per chain all its figures, its aborted runs and the
        paper's figures beside its own.
    """
    parts = [
        "# posedyn comparison, side by side",
        "",
        ", ".join(
            f"**{c.label}**: {len(c.runs)} run(s) of `{c.pipeline}` (sha256 `{c.sha256[:16]}`)"
            for c in chains
        )
        + ".",
        "",
        "Mean ± sample standard deviation over the runs that were not aborted; the "
        "columns of each figure are the chains in the order given.",
        "",
        side_by_side_table(chains),
        "",
    ]
    for c in chains:
        parts += [
            f"## {c.label}: all figures",
            "",
            results_table(c.rows),
            "",
            f"### {c.label}: aborted runs",
            "",
            aborted_table(c.rows),
            "",
            f"### {c.label}: the paper's figures beside ours",
            "",
            paper_table(c.rows),
            "",
            f"### {c.label}: the paper's figures that cannot be compared, and why",
            "",
            paper_apart_table(c.rows),
            "",
        ]
    return "\n".join(parts)
