"""A tiny plain-text table printer shared by the benchmarks."""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass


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
    """The rows as an aligned text table; text left-aligned, numbers right-aligned.

    Missing keys and None/NaN show as ``-``.
    """
    rows = list(rows)
    cells = [[_cell(r.get(c.key), c.fmt) for c in columns] for r in rows]
    numeric = [all(isinstance(r.get(c.key), (int, float)) or r.get(c.key) is None for r in rows) for c in columns]
    widths = [max([len(c.header), *(len(row[i]) for row in cells)]) for i, c in enumerate(columns)]

    def line(values: Sequence[str]) -> str:
        return "  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)).rstrip()

    out = []
    if title:
        out.append(title)
    out.append(line([c.header for c in columns]))
    out.append("  ".join("-" * w for w in widths))
    out.extend(line(row) for row in cells)
    out.extend(notes)
    return "\n".join(out)


def print_table(rows: Iterable[Mapping[str, object]], columns: Sequence[Column], **kwargs) -> None:
    print(render(rows, columns, **kwargs), flush=True)
