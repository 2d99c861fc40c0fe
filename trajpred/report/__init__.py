"""Rebuild the paper's Table 1 and Table 2 from run outputs.

Run-output contract (written by the training code; this package only reads it):
each run directory, anywhere below the given roots, holds a ``metrics.json``,
the :class:`~trajpred.runs.record.RunRecord` (its schema, writer and reader).

Rows are keyed by ``table`` + ``row`` from the JSON, never by directory names.

Typical use::

    runs = collect_runs([Path("outputs")])
    table = build_table(runs, "table2", paper=True)
    print(render_markdown(table))

or ``python -m trajpred.report table2 outputs/ --paper``.
"""
from trajpred.report.collect import collect_runs, find_metrics_files, status_of_runs
from trajpred.metric_names import METRICS
from trajpred.report.paper import (
    PAPER_TABLE1,
    PAPER_TABLE2,
    TABLE1_ROWS,
    TABLE2_ROWS,
    paper_reference,
    paper_values,
)
from trajpred.report.layout import Block, Cell, Table, TableRow, build_table
from trajpred.report.render import (
    render_csv,
    render_latex,
    render_markdown,
    render_terminal,
    table_frame,
    write_table,
)

__all__ = [
    "METRICS", "PAPER_TABLE1", "PAPER_TABLE2", "TABLE1_ROWS", "TABLE2_ROWS",
    "Block", "Cell", "Table", "TableRow",
    "build_table", "collect_runs", "find_metrics_files", "paper_reference", "paper_values",
    "render_csv", "render_latex", "render_markdown", "render_terminal", "status_of_runs",
    "table_frame", "write_table",
]
