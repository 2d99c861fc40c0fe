"""``trajpred.text_table``: the one aligned-text layout."""
from __future__ import annotations

from trajpred.text_table import Column, aligned, render
from trajpred.train import format_metrics


def test_aligned_pads_left_or_right_and_rules_each_column():
    lines = aligned(["name", "ADE"], [["cv", "0.520"], ["seq2seq", "12.5"]], [False, True])
    assert lines == ["name       ADE", "-------  -----", "cv       0.520", "seq2seq   12.5"]


def test_render_formats_and_marks_missing_values():
    text = render([{"m": "a", "x": 1234.5}, {"m": "bb", "x": None}], [Column("m", "model"), Column("x", "x", ",.1f")],
                  title="T", notes=["n"])
    assert text.splitlines() == ["T", "model        x", "-----  -------", "a      1,234.5", "bb           -", "n"]


def test_run_summary_is_one_aligned_row():
    text = format_metrics("round", "cv", {"ADE": 1.0, "FDE": 2.0, "MR": 0.5, "APDE": 0.25, "ANLL": None, "FNLL": -1.5})
    head, rule, row = text.splitlines()
    assert head.split() == ["dataset", "model", "ADE", "FDE", "MR", "APDE", "ANLL", "FNLL"]
    assert row.split() == ["round", "cv", "1.000", "2.000", "0.500", "0.250", "—", "-1.500"]
    assert len(head) == len(rule) == len(row.rstrip())
