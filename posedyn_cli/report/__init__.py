"""The comparison report: run directories into planner × scenario rows, tables and checks.

One job per module, none of them importing :mod:`posedyn_cli.stages` (the ``compare``
stage, :mod:`posedyn_cli.stages.compare`, calls them and writes their outputs):

- :mod:`~posedyn_cli.report.columns`: the reported metrics, their units and golden keys.
- :mod:`~posedyn_cli.report.statistics`: run directories grouped into rows, mean ± sd.
- :mod:`~posedyn_cli.report.tables`: the Markdown tables and the CSV/Parquet frame.
- :mod:`~posedyn_cli.report.document`: the whole ``comparison.md``.
- :mod:`~posedyn_cli.report.paper`: the paper's published figures, each with the paper's
  window and ours over it, or why it cannot be compared (data in
  :mod:`~posedyn_cli.report.paper_figures`).
- :mod:`~posedyn_cli.report.golden`: golden expectations from rows, and their check.
"""
