"""The ablation registry: the rows of every table, read from ``conf/experiment/*.yaml``.

An experiment file is the one place a row is defined: its ``table``, ``row``
key, display ``label`` and the config choices it overrides
(``override /encoder: mixed`` ...). Reports, sweeps and benchmarks read rows
from here; :mod:`trajpred.report.paper` keeps only the paper's printed numbers.
Torch-free (plain YAML), so reports stay cheap to import.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from omegaconf import OmegaConf

from trajpred import REPO_ROOT

#: The config groups that are parts of the paper's model (its Table-2 switches); a model config that
#: builds one names it as a key (``model.encoder: ${encoder}``).
PART_GROUPS: tuple[str, ...] = ("encoder", "decoder", "dynamics")

#: Where the registry rows live.
EXPERIMENT_DIR: Path = REPO_ROOT / "conf" / "experiment"


@dataclass(frozen=True)
class RegistryRow:
    """One row: ``python run.py experiment=<experiment>`` reproduces it."""

    table: str
    row: str
    label: str
    experiment: str
    choices: dict[str, str] = field(default_factory=dict)  # config group -> option it selects


def _choices(defaults) -> dict[str, str]:
    out = {}
    for entry in defaults or ():
        if not isinstance(entry, dict):
            continue
        for key, option in entry.items():
            if str(key).startswith("override /"):
                out[str(key).removeprefix("override /")] = str(option)
    return out


def _natural(path: Path) -> list:
    """Sort key of a file name with its digit runs compared as numbers."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.stem)]


@lru_cache(maxsize=None)
def rows(table: str) -> dict[str, RegistryRow]:
    """Row key -> :class:`RegistryRow` of ``table`` (``table1``, ``table2``, ``study``), in the file names'
    natural order (``study_s9`` before ``study_s10``)."""
    found: dict[str, RegistryRow] = {}
    for path in sorted(EXPERIMENT_DIR.glob("*.yaml"), key=_natural):
        cfg = OmegaConf.to_container(OmegaConf.load(path))
        if cfg.get("table") != table:
            continue
        found[str(cfg["row"])] = RegistryRow(table=table, row=str(cfg["row"]), label=str(cfg["label"]),
                                             experiment=path.stem, choices=_choices(cfg.get("defaults")))
    return found
