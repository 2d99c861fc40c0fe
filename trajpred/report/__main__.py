"""CLI: ``python -m trajpred.report table1|table2|ethucy|study [ROOTS...] [--out DIR] [--paper] [--datasets a,b] [--figure]``.

Prints the table to the terminal and writes ``<table>.md``, ``<table>.tex`` and
``<table>.csv`` into ``--out`` (default: the first root); ``--figure`` adds
``<table>.png`` and ``<table>.pdf`` (:mod:`trajpred.figures.bars`). Exit status 0 on
success, 1 when no runs for the table were found (nothing is written).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from trajpred.report import ethucy, study
from trajpred.report.collect import collect_runs, find_metrics_files
from trajpred.report.layout import TABLES, TITLES, build_table
from trajpred.report.render import render_terminal, write_table


def _decimals(text: str) -> int:
    if not text.strip().isdigit() or int(text) > 10:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer from 0 to 10")
    return int(text)


def _nothing_found(runs, table: str) -> str:
    """Why a table has no block although metrics.json files exist: what the files do hold."""
    # A record without a table: a plain run.py run (no experiment), or a file that could not be read.
    untabled = runs[runs["table"].isna()]
    of_table = runs[runs["table"] == table]
    if of_table.empty:
        why = f"metrics.json files exist, but none name table {table!r}"
        if untabled.empty:
            return why
        first = untabled.iloc[0]
        error = f": {first['error']}" if isinstance(first["error"], str) else ""
        return why + f"; {len(untabled)} name no table, e.g. {first['run_dir']}{error}"
    found = sorted(str(d) for d in of_table["dataset"].dropna().unique())
    return f"its {table} runs are for datasets {', '.join(found) or '(none named)'}"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m trajpred.report",
        description="Rebuild the paper's Table 1 / Table 2 from run outputs (metrics.json).",
    )
    parser.add_argument("table", choices=(*TABLES, ethucy.NAME, study.NAME),
                        help="which table to build (ethucy: Table-1 rows on the 5 ETH/UCY splits; "
                             "study: the model study, conf/experiment/study_*.yaml)")
    parser.add_argument("roots", nargs="*", type=Path, default=[Path("outputs")],
                        help="directories searched recursively for metrics.json "
                             "(default: outputs/)")
    parser.add_argument("--out", type=Path, default=None,
                        help="where to write the .md/.tex/.csv files (default: the first root)")
    parser.add_argument("--paper", action="store_true",
                        help="add the paper's numbers beside ours (sim data: labelled reference "
                             "from the real dataset)")
    parser.add_argument("--datasets", default=None,
                        help="comma-separated dataset keys to include, e.g. highd,round")
    parser.add_argument("--decimals", type=_decimals, default=2,
                        help="digits after the point (default 2, as in the paper)")
    parser.add_argument("--figure", action="store_true",
                        help="table1/table2: also draw grouped bars per metric (<table>.png, <table>.pdf)")
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the CLI; returns the exit status."""
    args = _parser().parse_args(argv)
    roots: list[Path] = args.roots
    missing = [str(r) for r in roots if not r.exists()]
    for root in missing:
        print(f"warning: {root} does not exist", file=sys.stderr)
    datasets = [d.strip() for d in args.datasets.split(",") if d.strip()] if args.datasets else None

    where = ", ".join(map(str, roots))
    if not find_metrics_files(roots):
        print(f"no runs found: no metrics.json below {where}", file=sys.stderr)
        return 1
    out_dir = args.out if args.out is not None else roots[0]
    if args.table in (ethucy.NAME, study.NAME) and args.figure:
        print("--figure: only table1 and table2 have a figure", file=sys.stderr)
        return 2
    if args.table == study.NAME:
        frame = study.summary(collect_runs(roots))
        if frame.empty:
            print(f"no model-study runs below {where}", file=sys.stderr)
            return 1
        sys.stdout.write(study.render_markdown(frame, max(args.decimals, 3)))
        print("wrote " + ", ".join(map(str, study.write(frame, out_dir, max(args.decimals, 3)))))
        return 0
    if args.table == ethucy.NAME:
        rows = ethucy.build_rows(collect_runs(roots), paper=args.paper)
        if not any(r.source == "ours" for r in rows):
            print(f"no ETH/UCY Table-1 runs below {where}", file=sys.stderr)
            return 1
        sys.stdout.write(ethucy.render_markdown(rows, args.decimals))
        print("wrote " + ", ".join(map(str, ethucy.write(rows, out_dir, args.decimals))))
        return 0
    runs = collect_runs(roots)
    table = build_table(runs, args.table, datasets=datasets, paper=args.paper, decimals=args.decimals)
    if not table.blocks:
        only = f" for datasets {','.join(datasets)}" if datasets else ""
        print(f"no {args.table} runs found{only} below {where} ({_nothing_found(runs, args.table)})",
              file=sys.stderr)
        return 1

    sys.stdout.write(render_terminal(table))
    written = write_table(table, out_dir)
    if args.figure:
        from trajpred.figures.bars import draw_table
        from trajpred.figures.output import save_figure

        written += save_figure(draw_table(table, title=TITLES[args.table]), out_dir / args.table)
    print("wrote " + ", ".join(map(str, written)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
