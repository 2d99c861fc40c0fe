"""The paper's Table 1 and Table 2: their rows, switches and printed numbers.

Everything here is read off the LaTeX source in
``shared/paper/000_951fc99f9ad21952.txt`` (``\\label{table1}``,
``\\label{table2}``) and DESIGN.md §1. Numbers are transcribed exactly as
printed; ``None`` stands for the paper's dashes (``\\textemdash``: the model
gives no covariance, so no NLL). The paper's "roundD" heading in Table 1 is a
typo for rounD.

Two inconsistencies are in the paper itself and are kept as printed: the full
model is H8 in Table 2 but its highD ADE is 0.25 there and 0.26 in Table 1, and
its highD APDE is 0.26 there and 0.25 in Table 1.
"""
from __future__ import annotations

from typing import Mapping, Optional

from trajpred.metric_names import METRICS
from trajpred.registry import PART_GROUPS
from trajpred.registry import rows as registry_rows

Row = tuple[Optional[float], ...]  # one value per METRICS entry

#: Table 2 switch columns: (column heading, choice field, value that means ✓).
TABLE2_SWITCHES: tuple[tuple[str, str, str], ...] = (
    ("Mixed Mamba", "encoder", "mixed"),
    ("Graph considered", "decoder", "graph"),
    ("Linear Koopman", "dynamics", "ssm"),
)

_ = None  # the paper's dash, so the rows below line up like the paper's

#: Table 1, paper dataset name -> row key -> (ADE, FDE, MR, APDE, ANLL, FNLL).
PAPER_TABLE1: dict[str, dict[str, Row]] = {
    "highD": {
        "ca": (0.78, 2.63, 0.55, 0.73, _, _),
        "cv": (1.49, 4.01, 0.79, 1.89, _, _),
        "seq2seq": (0.57, 1.68, 0.29, 0.54, _, _),
        "slstm": (0.41, 1.49, 0.22, 0.39, -0.61, 3.20),
        "cslstm": (0.39, 1.38, 0.19, 0.37, -0.66, 3.33),
        "gnnrnn": (0.40, 1.40, 0.17, 0.38, _, _),
        "mmtransformer": (0.39, 1.13, 0.15, 0.39, _, _),
        "trajectron": (0.44, 1.62, 0.23, 0.32, -1.57, 1.63),
        "mtpgo": (0.30, 1.07, 0.13, 0.30, -1.59, 2.02),
        "proposed": (0.26, 0.94, 0.06, 0.25, -2.12, 1.46),
    },
    "rounD": {
        "ca": (4.83, 16.2, 0.95, 3.90, _, _),
        "cv": (6.49, 17.1, 0.94, 4.34, _, _),
        "seq2seq": (1.46, 3.66, 0.59, 0.82, _, _),
        "slstm": (1.20, 3.47, 0.56, 0.74, 1.75, 5.12),
        "cslstm": (1.19, 3.57, 0.60, 0.69, 2.09, 5.54),
        "gnnrnn": (1.29, 3.50, 0.59, 0.77, _, _),
        "mmtransformer": (1.29, 3.50, 0.59, 0.77, _, _),
        "trajectron": (1.09, 3.53, 0.54, 0.59, -4.25, 1.50),
        "mtpgo": (0.96, 2.95, 0.46, 0.59, 0.22, 3.38),
        "proposed": (0.93, 3.03, 0.27, 0.57, -0.47, 3.05),
    },
}

#: Table 2, paper dataset name -> row key -> (ADE, FDE, MR, APDE, ANLL, FNLL).
PAPER_TABLE2: dict[str, dict[str, Row]] = {
    "highD": {
        "H1": (0.27, 0.97, 0.06, 0.26, -2.06, 1.51),
        "H2": (0.27, 0.98, 0.05, 0.26, -2.02, 1.49),
        "H3": (0.57, 1.27, 0.15, 0.55, 0.51, 1.85),
        "H4": (0.24, 0.87, 0.05, 0.23, -2.47, 1.22),
        "H5": (0.28, 1.00, 0.06, 0.26, -2.03, 1.53),
        "H6": (0.26, 0.91, 0.05, 0.25, -2.27, 1.20),
        "H7": (0.27, 1.00, 0.07, 0.26, -2.41, 1.38),
        "H8": (0.25, 0.94, 0.06, 0.26, -2.12, 1.46),
    },
    "rounD": {
        "H1": (1.01, 3.30, 0.30, 0.60, -0.46, 3.11),
        "H2": (1.05, 3.38, 0.32, 0.61, -0.46, 3.13),
        "H3": (1.01, 3.29, 0.32, 0.59, -0.64, 3.14),
        "H4": (1.00, 3.24, 0.33, 0.60, -0.74, 2.94),
        "H5": (1.05, 3.40, 0.32, 0.61, -0.40, 3.20),
        "H6": (0.97, 3.19, 0.29, 0.56, -0.65, 3.03),
        "H7": (1.05, 3.39, 0.34, 0.62, -0.64, 2.99),
        "H8": (0.93, 3.03, 0.27, 0.57, -0.47, 3.05),
    },
}
del _

#: The check marks the paper prints in Table 2's switch columns (Mixed Mamba, Graph considered, Linear Koopman).
PAPER_TABLE2_SWITCHES: dict[str, tuple[bool, bool, bool]] = {
    "H1": (True, False, True),
    "H2": (False, True, True),
    "H3": (True, False, False),
    "H4": (False, True, False),
    "H5": (False, False, True),
    "H6": (True, True, False),
    "H7": (False, False, False),
    "H8": (True, True, True),
}

#: Table 1 rows: row key -> display label, from the registry (conf/experiment/t1_*.yaml), in the paper's order.
TABLE1_ROWS: dict[str, str] = {
    key: registry_rows("table1")[key].label for key in PAPER_TABLE1["highD"] if key in registry_rows("table1")
}
#: Table 2 rows: row key -> the encoder/decoder/dynamics choices of its experiment file (conf/experiment/H*.yaml).
TABLE2_ROWS: dict[str, dict[str, str]] = {
    key: {group: row.choices[group] for group in PART_GROUPS}
    for key, row in registry_rows("table2").items()
}

#: Our dataset key -> the paper's dataset with the same recordings.
PAPER_DATASETS: dict[str, str] = {"highd": "highD", "round": "rounD"}

#: Simulated datasets -> the real paper dataset they imitate. Their numbers are
#: shown only as a labelled reference: it is a different dataset.
SIM_REFERENCES: dict[str, str] = {"sim_highway": "highD", "sim_round": "rounD"}

_TABLES: dict[str, Mapping[str, Mapping[str, Row]]] = {
    "table1": PAPER_TABLE1,
    "table2": PAPER_TABLE2,
}


def table_rows(table: str) -> dict[str, str]:
    """Row key -> display label for ``table`` ("table1" or "table2"), in paper order."""
    if table == "table1":
        return dict(TABLE1_ROWS)
    if table == "table2":
        return {key: key for key in TABLE2_ROWS}
    raise ValueError(f"unknown table {table!r}; expected 'table1' or 'table2'")


def paper_reference(dataset: str) -> Optional[tuple[str, bool]]:
    """The paper dataset to set beside ``dataset``, and whether it is the same one.

    Returns ``("highD", True)`` for ``highd``, ``("highD", False)`` for
    ``sim_highway`` (a reference only), and ``None`` where the paper has no
    numbers (e.g. ``ind``).
    """
    if dataset in PAPER_DATASETS:
        return PAPER_DATASETS[dataset], True
    if dataset in SIM_REFERENCES:
        return SIM_REFERENCES[dataset], False
    return None


def paper_values(table: str, paper_dataset: str) -> dict[str, dict[str, Optional[float]]]:
    """The paper's numbers: row key -> metric -> value (``None`` for a dash)."""
    try:
        rows = _TABLES[table][paper_dataset]
    except KeyError:
        raise ValueError(f"the paper has no {table} block for {paper_dataset!r}") from None
    return {key: dict(zip(METRICS, values)) for key, values in rows.items()}
