"""The model-study table: each fix of the proposed model, mean ± std over seeds, per dataset.

Rows are the experiments ``conf/experiment/study_*.yaml`` (``table: study``),
ordered by their row key (``s0_paper``, ``s1_...``, then the ``ref_*``
reference rows); each step adds one fix to the one before. Columns: test ADE,
FDE and ANLL as mean ± sample std over ok seeds, the worst seed's ADE, and
the seed count. ``make study`` runs and prints it.
"""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from trajpred.atomic import write_text_atomic
from trajpred.report.collect import protocol_label, split_by_protocol
from trajpred.report.layout import fmt_mean_std, fmt_number
from trajpred.run_settings import describe_protocols

NAME = "study"
SHOWN = ("ADE", "FDE", "ANLL")


def eth_ucy_average_name(n_scenes: int) -> str:
    """Dataset name of the ETH/UCY average block."""
    return f"eth_ucy ({n_scenes}-scene average)"


def _with_eth_ucy_average(ok: pd.DataFrame) -> pd.DataFrame:
    """Add per-(row, seed) means over the ETH/UCY scenes, for the seeds that have every scene any run has.

    One scene set for every row, so the averages compare like with like; a
    row whose seeds miss a scene gets no average until it has them all.
    """
    eth = ok[ok["dataset"].str.startswith("eth_ucy_")]
    if eth.empty:
        return ok
    n_scenes = eth["dataset"].nunique()
    parts = []
    for row, g in eth.groupby("row"):
        full = g.groupby("seed").filter(lambda s: s["dataset"].nunique() == n_scenes)
        if full.empty:
            continue
        means = full.groupby("seed")[list(SHOWN)].mean().reset_index()
        means["row"], means["label"] = row, g["label"].iloc[-1]
        means["dataset"] = eth_ucy_average_name(n_scenes)
        parts.append(means)
    return pd.concat([ok, *parts], ignore_index=True)


def _one_protocol_per_row(ok: pd.DataFrame) -> pd.DataFrame:
    """Give each protocol its own row key and label (``row [protocol]``) where one dataset's runs of a row span
    several; ETH/UCY's scenes count as one dataset, so an average never mixes protocols across scenes."""
    ok = ok.copy()
    eth = ok["dataset"].str.startswith("eth_ucy_")
    for _, idx in ok.groupby([ok["dataset"].where(~eth, "eth_ucy"), "row"]).groups.items():
        for protocol, part in split_by_protocol(ok.loc[idx]):
            if protocol:  # "": the row's runs share one protocol, and its line keeps its name
                ok.loc[part.index, "label"] = [protocol_label(lbl, protocol) for lbl in part["label"].fillna(part["row"])]
                ok.loc[part.index, "row"] = [protocol_label(row, protocol) for row in part["row"]]
    return ok


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """One line per (dataset, row, protocol): mean/std of :data:`SHOWN`, worst ADE, seeds (latest ok run per seed)."""
    ok = _one_protocol_per_row(runs[(runs["table"] == NAME) & (runs["status"] == "ok")])
    ok = ok.sort_values("mtime").drop_duplicates(["dataset", "row", "seed"], keep="last")
    # An ETH/UCY average's runs are its row's runs on every scene; any other line's are its own.
    eth = ok[ok["dataset"].str.startswith("eth_ucy_")]
    eth_protocols = eth.groupby("row")["protocol"].agg(list).to_dict()
    average = eth_ucy_average_name(eth["dataset"].nunique())
    ok = _with_eth_ucy_average(ok)
    records = []
    for (dataset, row), g in ok.groupby(["dataset", "row"], sort=True):
        protocols = eth_protocols.get(row, []) if dataset == average else list(g["protocol"])
        rec = {"dataset": dataset, "row": row, "label": g["label"].dropna().iloc[-1] if g["label"].notna().any() else row,
               "seeds": int(len(g)), "worst_ADE": float(g["ADE"].max()),
               "protocol": describe_protocols(protocols) or ""}
        for metric in SHOWN:
            rec[metric] = float(g[metric].mean())
            rec[f"{metric}_std"] = float(g[metric].std(ddof=1)) if len(g) > 1 else math.nan
        records.append(rec)
    return pd.DataFrame.from_records(records)


def render_markdown(frame: pd.DataFrame, decimals: int = 3) -> str:
    out = ["## Model study (test split)", ""]
    for dataset, block in frame.groupby("dataset", sort=True):
        out += [f"### {dataset}", "", "| Variant | ADE | FDE | ANLL | worst-seed ADE | Seeds |", "|---|--:|--:|--:|--:|--:|"]
        for r in block.itertuples(index=False):
            cells = [fmt_mean_std(getattr(r, m), getattr(r, f"{m}_std"), decimals) for m in SHOWN]
            out.append(f"| {r.label} | " + " | ".join(cells) + f" | {fmt_number(r.worst_ADE, decimals)} | {r.seeds} |")
        # Under its own block: one row can be validated one way on one dataset and another way on the next.
        notes = [f"- {r.label}: {r.protocol}" for r in block.itertuples(index=False) if r.protocol]
        out += ["", *notes] if notes else []
        out.append("")
    out.append("Mean ± sample std (ddof=1) over seeds; each step adds one fix to the step before it.")
    return "\n".join(out) + "\n"


def write(frame: pd.DataFrame, out_dir: Path, decimals: int = 3) -> list[Path]:
    """Write ``study.md`` and ``study.csv`` atomically into ``out_dir``."""
    outputs = {out_dir / f"{NAME}.md": render_markdown(frame, decimals), out_dir / f"{NAME}.csv": frame.to_csv(index=False)}
    for path, text in outputs.items():
        write_text_atomic(path, text)
    return list(outputs)
