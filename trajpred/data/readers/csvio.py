"""Validated CSV reading for raw dataset files.

One function, :func:`read_table`, reads the columns a reader needs from a
CSV file with pandas' C parser and checks them in vectorised form; only when a
check fails does it look for the first offending row, so a clean 1M-row file
costs one ``read_csv`` plus a few array passes.

Every failure is a :class:`~trajpred.errors.DataError` with one line naming the
file, the column, the 1-based file line (the header is line 1) and what was
expected.

Real-file quirks handled here: CRLF line endings, a missing final newline, a
UTF-8 byte-order mark, whitespace around header names, trailing blank lines.

Known limit: with ``usecols`` (kept because it is what makes 1M-row files
fast) pandas silently ignores surplus fields at the end of a row; a row with
too few fields still fails, as its missing values are empty.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.errors import DataError

#: File line of data row 0: the header is line 1.
FIRST_DATA_LINE = 2


def file_line(row: int | np.integer) -> int:
    """File line number (1-based, header = line 1) of 0-based data row ``row``.

    Exact because :func:`read_table` keeps blank lines as rows.
    """
    return int(row) + FIRST_DATA_LINE


def read_header(path: Path) -> list[str]:
    """Column names of ``path``'s first line, stripped of whitespace and quotes.

    Args:
        path: CSV file.

    Returns:
        The names in file order; ``[]`` for an empty file.
    """
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            first = fh.readline()
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text (byte {err.start} of the header line); expected a CSV file") from None
    except OSError as err:
        raise DataError(f"{path}: cannot read: {err.strerror}") from None
    if not first.strip():
        return []
    return [_clean(name) for name in first.rstrip("\r\n").split(",")]


def read_table(
    path: str | Path,
    *,
    expected_header: Sequence[str],
    integer: Sequence[str] = (),
    numeric: Sequence[str] = (),
    text: Sequence[str] = (),
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> pd.DataFrame:
    """Read and validate selected columns of a CSV file.

    Args:
        path: CSV file with a header line.
        expected_header: the format's documented header, quoted in errors.
        integer: columns that must hold finite whole numbers -> ``int64``.
        numeric: columns that must hold finite numbers -> ``float64``.
        text: columns that must be non-empty -> ``object`` arrays of stripped
            ``str``.
        bounds: numeric column -> inclusive ``(low, high)`` its values must lie in
            (:mod:`~trajpred.data.readers.bounds`).

    Returns:
        DataFrame with exactly the requested columns (integer, numeric, text
        order), a RangeIndex whose row ``i`` is file line ``i + 2``.

    Raises:
        DataError: file missing or empty, a column missing or duplicated, a
            value empty/NaN/non-numeric/non-finite/not whole.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: file not found")
    wanted = [*integer, *numeric, *text]
    _check_header(path, read_header(path), wanted=wanted, expected_header=expected_header)

    try:
        frame = _parse(path, wanted=wanted, text=text)
    except (pd.errors.ParserError, UnicodeDecodeError) as err:
        # e.g. "Expected 25 fields in line 7, saw 26": pandas names the line.
        detail = " ".join(str(err).split())
        raise DataError(f"{path}: not a well-formed CSV file: {detail}") from None
    except OSError as err:
        raise DataError(f"{path}: cannot read: {err.strerror}") from None
    frame = _drop_trailing_blank_rows(frame)

    out: dict[str, np.ndarray] = {}
    for name in integer:
        out[name] = _whole_numbers(path, name, frame[name])
    for name in numeric:
        out[name] = _finite_numbers(path, name, frame[name])
    for name in text:
        out[name] = _non_empty_text(path, name, frame[name])
    for name, (low, high) in (bounds or {}).items():
        check_range(out[name], path=path, column=name, low=low, high=high, lines=np.arange(len(frame)) + FIRST_DATA_LINE)
    return pd.DataFrame(out, index=pd.RangeIndex(len(frame)))


def check_range(values: np.ndarray, *, path: Path, column: str, low: float, high: float, lines: np.ndarray) -> None:
    """Raise at the first value outside ``[low, high]``, naming file, column and line."""
    bad = (values < low) | (values > high)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(f"{path}: column {column!r}, line {int(lines[row])}: value {values[row]:g} is outside the "
                        f"physical bounds [{low:g}, {high:g}]")


def _clean(name: str) -> str:
    """A header name without surrounding whitespace / quotes."""
    return name.strip().strip('"').strip()


def _parse(path: Path, *, wanted: Sequence[str], text: Sequence[str]) -> pd.DataFrame:
    """pandas read of the wanted columns, renamed to their clean names."""
    # pandas keys usecols / dtype by the names as it parses them (" x" stays
    # " x"), so look those up once from the header alone.
    parsed = pd.read_csv(path, nrows=0, engine="c", encoding="utf-8-sig").columns
    raw = {_clean(str(name)): name for name in parsed}
    unparsed = [name for name in wanted if name not in raw]
    if unparsed:  # only when quoting confuses the plain header split
        raise DataError(f"{path}: pandas could not parse header column(s) {', '.join(map(repr, unparsed))}")
    frame = pd.read_csv(
        path,
        engine="c",
        encoding="utf-8-sig",
        usecols=[raw[name] for name in wanted],
        # Text columns stay strings (INTERACTION ids "P4", classes); numeric
        # ones are inferred so a clean file never goes through to_numeric.
        dtype={raw[name]: str for name in text},
        # Keep blank lines as all-NaN rows so row i is always file line i + 2.
        skip_blank_lines=False,
        # One pass over the whole file: no chunk-wise mixed dtypes / warnings.
        low_memory=False,
    )
    return frame.rename(columns={v: k for k, v in raw.items()})


def _check_header(
    path: Path, header: list[str], *, wanted: Sequence[str], expected_header: Sequence[str]
) -> None:
    """Raise unless every wanted column appears exactly once in ``header``."""
    expected = ",".join(expected_header)
    if not header:
        raise DataError(f"{path}: empty file, no header line; expected header: {expected}")
    missing = [name for name in wanted if name not in header]
    if missing:
        raise DataError(
            f"{path}: missing column(s) {', '.join(repr(m) for m in missing)} in header line 1; "
            f"expected header: {expected}"
        )
    duplicated = [name for name in wanted if header.count(name) > 1]
    if duplicated:
        raise DataError(
            f"{path}: column(s) {', '.join(repr(d) for d in duplicated)} appear more than once "
            f"in header line 1; expected header: {expected}"
        )


def _drop_trailing_blank_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Drop all-empty rows at the end (blank lines before EOF are harmless)."""
    if frame.empty:
        return frame
    filled = np.flatnonzero(~frame.isna().to_numpy().all(axis=1))
    return frame.iloc[: (filled[-1] + 1) if len(filled) else 0]


def _finite_numbers(path: Path, name: str, column: pd.Series) -> np.ndarray:
    """float64 array of ``column``; raise at the first empty/non-numeric/inf value."""
    if pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column):
        values = column.to_numpy(dtype=np.float64, na_value=np.nan)
    else:
        # Only reached when pandas could not parse the whole column as numbers.
        values = pd.to_numeric(column.astype(object), errors="coerce").to_numpy(
            dtype=np.float64, na_value=np.nan
        )
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raw = column.iloc[row]
        got = "an empty or NaN value" if pd.isna(raw) else repr(str(raw))
        raise DataError(
            f"{path}: column {name!r}, line {file_line(row)}: expected a finite number, got {got}"
        )
    return values


def _whole_numbers(path: Path, name: str, column: pd.Series) -> np.ndarray:
    """int64 array of a column that must hold whole numbers ("3" or "3.0")."""
    if pd.api.types.is_integer_dtype(column):
        return column.to_numpy(dtype=np.int64)
    values = _finite_numbers(path, name, column)
    fractional = values != np.round(values)
    if fractional.any():
        row = int(np.flatnonzero(fractional)[0])
        raise DataError(
            f"{path}: column {name!r}, line {file_line(row)}: expected a whole number, "
            f"got {str(column.iloc[row])!r}"
        )
    return values.astype(np.int64)


def _non_empty_text(path: Path, name: str, column: pd.Series) -> np.ndarray:
    """object array of stripped strings; raise at the first empty value."""
    stripped = column.str.strip()
    empty = (stripped.isna() | (stripped == "")).to_numpy(dtype=bool)
    if empty.any():
        row = int(np.flatnonzero(empty)[0])
        raise DataError(
            f"{path}: column {name!r}, line {file_line(row)}: expected a non-empty value, got an empty one"
        )
    return stripped.to_numpy(dtype=object)
