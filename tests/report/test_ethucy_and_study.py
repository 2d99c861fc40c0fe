"""The ETH/UCY benchmark table and the model-study table, from hand-made run records."""
from __future__ import annotations

import math

import pytest

from trajpred.data.readers.eth_ucy import SCENES
from trajpred.report import ethucy, study
from trajpred.report.collect import collect_runs


def test_ethucy_rows_average_scenes_per_seed_then_over_seeds(make_run, metrics, tmp_path):
    # seq2seq: seeds 0 and 1 on all five scenes, ADE = 0.1 * (scene index + 1) + 0.1 * seed
    for seed in (0, 1):
        for i, scene in enumerate(SCENES):
            ade = 0.1 * (i + 1) + 0.1 * seed
            make_run(f"s2s/{scene}/{seed}", table="table1", row="seq2seq", seed=seed,
                     data=ethucy.dataset_key(scene), values=metrics(ade, fde=2 * ade, anll=None, fnll=None))
    # cv: one seed on eth only -> no complete average
    make_run("cv/eth/0", table="table1", row="cv", data="eth_ucy_eth", values=metrics(1.0, fde=2.2))
    make_run("other", table="table1", row="cv", data="sim_highway", values=metrics(9.0))
    rows = ethucy.build_rows(collect_runs([tmp_path / "outputs"]), paper=True)
    by_label = {r.label: r for r in rows}
    assert [r.label for r in rows][:2] == ["CV", "Seq2Seq"]
    s2s = by_label["Seq2Seq"]
    assert s2s.seeds == 2
    assert s2s.scenes["eth"] == pytest.approx((0.15, 0.30))
    assert s2s.scenes["zara2"] == pytest.approx((0.55, 1.10))
    # per-seed averages 0.3 and 0.4 -> mean 0.35, std sqrt(0.005)
    assert s2s.average["ADE"][0] == pytest.approx(0.35)
    assert s2s.average["ADE"][1] == pytest.approx(math.sqrt(0.005))
    assert s2s.average["ANLL"] == (None, None)
    cv = by_label["CV"]
    assert cv.seeds == 0 and cv.scenes["eth"] == pytest.approx((1.0, 2.2)) and cv.scenes["hotel"] == (None, None)
    assert "seeds per scene" in cv.partial
    published = by_label["S-LSTM (published)"]
    assert published.average["ADE"] == (0.72, None) and published.scenes["hotel"] == (0.79, 1.76)
    md = ethucy.render_markdown(rows)
    assert "| Seq2Seq | 0.15/0.30 | 0.25/0.50 |" in md and "0.35 ± 0.07 / 0.70 ± 0.14" in md
    assert "published: Social GAN" in md
    written = ethucy.write(rows, tmp_path / "tables")
    assert sorted(p.name for p in written) == ["ethucy.csv", "ethucy.md", "ethucy.tex"]
    assert r"\pm" in (tmp_path / "tables" / "ethucy.tex").read_text()
    assert not ethucy.build_rows(collect_runs([tmp_path / "outputs" / "other"]))


def test_study_summary_means_worst_seed_and_eth_ucy_average(make_run, metrics, tmp_path):
    for seed, ade in enumerate((0.4, 0.5, 0.9)):
        make_run(f"hw/{seed}", table="study", row="s0_paper", seed=seed, data="sim_highway",
                 values=metrics(ade, fde=2.0, anll=-1.0 + seed))
    for seed in (0, 1):
        for i, scene in enumerate(("eth", "hotel")):
            make_run(f"eth/{scene}/{seed}", table="study", row="s0_paper", seed=seed,
                     data=ethucy.dataset_key(scene), values=metrics(1.0 + i + seed))
    make_run("eth/eth/2", table="study", row="s0_paper", seed=2, data="eth_ucy_eth", values=metrics(7.0))
    make_run("t1", table="table1", row="cv", data="sim_highway", values=metrics(0.1))
    # a second row that ran only one of the two scenes gets no average: averages share one scene set
    make_run("eth/eth/s2", table="study", row="s2_stable", seed=0, data="eth_ucy_eth", values=metrics(0.1))
    frame = study.summary(collect_runs([tmp_path / "outputs"]))
    hw = frame[frame["dataset"] == "sim_highway"].iloc[0]
    assert (hw["row"], hw["seeds"]) == ("s0_paper", 3)
    assert hw["ADE"] == pytest.approx(0.6) and hw["ADE_std"] == pytest.approx(math.sqrt(0.07))
    assert hw["worst_ADE"] == pytest.approx(0.9) and hw["ANLL"] == pytest.approx(0.0)
    (avg,) = [r for _, r in frame[frame["dataset"] == study.eth_ucy_average_name(2)].iterrows()]
    # seed 2 ran one scene only and is left out; seeds 0, 1 average (1+2)/2, (2+3)/2
    assert avg["seeds"] == 2 and avg["ADE"] == pytest.approx(2.0)
    assert avg["row"] == "s0_paper"
    assert len(frame) == 5  # sim_highway, eth (2 rows), hotel, the average; the table1 run is not a study row
    assert "| label of s0_paper | 0.600 ± 0.265 |" in study.render_markdown(frame)


def test_report_cli_prints_and_writes_the_study(make_run, metrics, tmp_path, capsys):
    from trajpred.report.__main__ import main

    make_run("hw/0", table="study", row="s0_paper", seed=0, data="sim_highway", values=metrics(0.4))
    assert main(["study", str(tmp_path / "outputs")]) == 0
    assert "| label of s0_paper | 0.400 |" in capsys.readouterr().out
    assert (tmp_path / "outputs" / "study.md").is_file()
    assert main(["study", str(tmp_path / "outputs"), "--figure"]) == 2
