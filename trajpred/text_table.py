"""The one plain-text table layout: aligned columns under a dashed rule.

Used by the run summary (``train``), the terminal tables of the reports and
the benchmarks. Torch-free.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass


def aligned(header: Sequence[str], rows: Iterable[Sequence[str]], right: Sequence[bool]) -> list[str]:
    """``header``, a dashed rule and ``rows`` as lines, columns two spaces apart;
    column ``i`` is right-aligned where ``right[i]`` (numbers), else left-aligned.
    """
    rows = [list(r) for r in rows]
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.rjust(w) if r else c.ljust(w) for c, w, r in zip(cells, widths, right)).rstrip()

    return [line(header), "  ".join("-" * w for w in widths), *(line(r) for r in rows)]


@dataclass(frozen=True)
class Column:
    """One column: row key, header text, and a format spec (``",.0f"``) or callable."""

    key: str
    header: str
    fmt: str | Callable[[object], str] = ""


def _cell(value: object, fmt: str | Callable[[object], str]) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if callable(fmt):
        return fmt(value)
    if isinstance(value, str):
        return value
    return format(value, fmt)


def render(rows: Iterable[Mapping[str, object]], columns: Sequence[Column], *, title: str | None = None,
           notes: Sequence[str] = ()) -> str:
    """Records as an aligned table: text left-aligned, numbers right-aligned; missing, None and NaN show as ``-``."""
    rows = list(rows)
    numeric = [all(isinstance(r.get(c.key), (int, float)) or r.get(c.key) is None for r in rows) for c in columns]
    body = aligned([c.header for c in columns], ([_cell(r.get(c.key), c.fmt) for c in columns] for r in rows), numeric)
    return "\n".join([*([title] if title else []), *body, *notes])


def print_table(rows: Iterable[Mapping[str, object]], columns: Sequence[Column], **kwargs) -> None:
    print(render(rows, columns, **kwargs), flush=True)
