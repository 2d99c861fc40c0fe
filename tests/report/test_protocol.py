"""How checkpoints were chosen (``data.val_location``) travels from each run's config.yaml into the reports."""
from __future__ import annotations

import pytest

from trajpred.data.readers.eth_ucy import SCENES
from trajpred.report import ethucy, study
from trajpred.report.collect import collect_runs
from trajpred.report.layout import build_table
from trajpred.run_settings import describe_protocols, protocol_of

MIXED = "mixes validation protocols (the default validation; data.val_location=auto)"


def with_config(run_dir, text: str):
    (run_dir / "config.yaml").write_text(text)
    return run_dir


EMA = "averaging:\n  _target_: trajpred.lit.averaging.EMAWeights\n  decay: 0.95\n"


def test_protocol_of_names_only_settings_away_from_their_defaults(tmp_path):
    assert protocol_of(with_config(tmp_path, EMA + "data:\n  val_location: hotel\n  batch_size: 64\n")
                       / "config.yaml") == "data.val_location=hotel"
    assert protocol_of(with_config(tmp_path, EMA + "data:\n  val_location: null\n") / "config.yaml") == ""
    assert protocol_of(with_config(tmp_path, EMA + "seed: 0\n") / "config.yaml") == ""  # a run before val_location
    assert protocol_of(tmp_path / "missing.yaml") == ""
    assert protocol_of(with_config(tmp_path, "data: [unclosed\n") / "config.yaml") == ""
    assert protocol_of(with_config(tmp_path, "- a list\n") / "config.yaml") == ""


def test_protocol_of_names_raw_weight_runs_and_another_decay(tmp_path):
    # a config without the averaging group trained and tested the raw weights: every run before 22 Dec 2026
    assert protocol_of(with_config(tmp_path, "seed: 0\n") / "config.yaml") == "averaging=none"
    assert protocol_of(with_config(tmp_path, "averaging: null\n") / "config.yaml") == "averaging=none"
    assert protocol_of(with_config(tmp_path, "data:\n  val_location: auto\n") / "config.yaml") \
        == "data.val_location=auto; averaging=none"
    assert protocol_of(with_config(tmp_path, EMA.replace("0.95", "0.99")) / "config.yaml") \
        == "averaging=ema, decay 0.99"


def test_describe_protocols_of_a_group():
    assert describe_protocols(["", ""]) is None and describe_protocols([]) is None
    assert describe_protocols(["data.val_location=auto"] * 2) == "checkpoints chosen under data.val_location=auto"
    assert describe_protocols(["", "data.val_location=auto"]).startswith(MIXED)


def test_a_table_from_one_folder_says_its_protocol_and_warns_when_runs_mix_them(make_run, metrics, tmp_path):
    for seed in (0, 1):
        with_config(make_run(f"new/{seed}", table="table1", row="seq2seq", seed=seed, data="sim_round",
                             values=metrics(1.0)), EMA + "data:\n  val_location: auto\n")
    only_new = build_table(collect_runs([tmp_path / "outputs" / "new"]), "table1")
    assert only_new.warnings == ["table1: checkpoints chosen under data.val_location=auto"]
    with_config(make_run("old/0", table="table1", row="cv", data="sim_round", values=metrics(2.0)), EMA + "seed: 0\n")
    both = build_table(collect_runs([tmp_path / "outputs"]), "table1")
    assert [w for w in both.warnings if "protocol" in w] == [f"table1: {MIXED}: a row with runs under more than one "
                                                             "is shown once for each, its label naming the protocol"]
    plain = build_table(collect_runs([tmp_path / "outputs" / "old"]), "table1")
    assert not [w for w in plain.warnings if "protocol" in w]


def test_ethucy_and_study_tables_note_each_row_chosen_under_another_protocol(make_run, metrics, tmp_path):
    for scene in SCENES:
        key = ethucy.dataset_key(scene)
        with_config(make_run(f"t1/{scene}", table="table1", row="seq2seq", data=key, values=metrics(0.5)),
                    EMA + "data:\n  val_location: auto\n")
        make_run(f"t1cv/{scene}", table="table1", row="cv", data=key, values=metrics(0.6))
        with_config(make_run(f"st/{scene}", table="study", row="s27_gru_encoder", data=key, values=metrics(0.5)),
                    EMA + "data:\n  val_location: auto\n")
    runs = collect_runs([tmp_path / "outputs"])
    md = ethucy.render_markdown(ethucy.build_rows(runs))
    assert "- Seq2Seq: checkpoints chosen under data.val_location=auto" in md and "- CV:" not in md
    assert md.count("val_location") == 1
    # The same study row on the highway under the default validation: its highway line carries no note.
    make_run("st/highway", table="study", row="s27_gru_encoder", data="sim_highway", values=metrics(0.3))
    frame = study.summary(collect_runs([tmp_path / "outputs"]))
    notes = dict(zip(frame["dataset"], frame["protocol"]))
    auto = "checkpoints chosen under data.val_location=auto"
    assert notes == {"sim_highway": "", "eth_ucy (5-scene average)": auto,
                     **{ethucy.dataset_key(s): auto for s in SCENES}}
    blocks = study.render_markdown(frame).split("### ")[1:]
    assert len(blocks) == 7
    for block in blocks:
        noted = f"- label of s27_gru_encoder: {auto}" in block
        assert noted == (not block.startswith("sim_highway")), block


RAW = "seed: 0\n"  # a config without the averaging group: the raw weights


def test_a_row_run_under_two_rules_is_one_line_per_rule_each_averaging_its_own_seeds(make_run, metrics, tmp_path):
    # The same seeds under the EMA default and the raw weights: newest-per-seed would show only one rule's runs.
    for seed, (ema, raw) in enumerate(((0.30, 0.40), (0.32, 0.44))):
        with_config(make_run(f"ema/{seed}", table="table1", row="seq2seq", seed=seed, values=metrics(ema)), EMA)
        with_config(make_run(f"raw/{seed}", table="table1", row="seq2seq", seed=seed, values=metrics(raw)), RAW)
    with_config(make_run("cv/0", table="table1", row="cv", values=metrics(0.7)), EMA)
    table = build_table(collect_runs([tmp_path / "outputs"]), "table1", decimals=3)
    ours = {r.label: r for r in table.blocks[0].rows if r.n_ok}
    assert set(ours) == {"CV", "Seq2Seq [averaging=none]", "Seq2Seq [the defaults]"}
    assert ours["Seq2Seq [the defaults]"].cells["ADE"].mean == pytest.approx(0.31)
    assert ours["Seq2Seq [averaging=none]"].cells["ADE"].mean == pytest.approx(0.42)
    assert ours["Seq2Seq [averaging=none]"].cells["ADE"].std == pytest.approx(0.04 / 2 ** 0.5)
    assert all(r.n_ok == 2 for k, r in ours.items() if k != "CV")
    assert not [w for w in table.warnings if "ok runs" in w]  # no seed is counted twice, none is dropped
    assert [k for k, r in ours.items() if r.cells["ADE"].best] == ["Seq2Seq [the defaults]"]
    # The paper's reference row beside a split row keeps the row's own name, not its last protocol's.
    with_paper = build_table(collect_runs([tmp_path / "outputs"]), "table1", paper=True)
    paper_labels = [r.label for r in with_paper.blocks[0].rows if r.source != "ours"]
    assert "Seq2Seq (paper, real highD)" in paper_labels and not [lbl for lbl in paper_labels if "[" in lbl]


def test_ethucy_and_study_split_a_row_by_rule_but_not_by_a_dataset_validated_another_way(make_run, metrics, tmp_path):
    for scene in SCENES:
        key = ethucy.dataset_key(scene)
        for seed in (0, 1):
            with_config(make_run(f"ema/{scene}{seed}", table="table1", row="seq2seq", seed=seed, data=key,
                                 values=metrics(0.5 + seed / 10)), EMA)
            with_config(make_run(f"raw/{scene}{seed}", table="table1", row="seq2seq", seed=seed, data=key,
                                 values=metrics(0.8)), RAW)
            with_config(make_run(f"st/{scene}{seed}", table="study", row="s32_history_skip", seed=seed, data=key,
                                 values=metrics(0.5)), EMA + "data:\n  val_location: auto\n")
            with_config(make_run(f"stn/{scene}{seed}", table="study", row="s32_history_skip", seed=seed, data=key,
                                 values=metrics(0.9)), RAW + "data:\n  val_location: auto\n")
    make_run("st/highway", table="study", row="s32_history_skip", data="sim_highway", values=metrics(0.3))
    runs = collect_runs([tmp_path / "outputs"])
    rows = {r.label: r for r in ethucy.build_rows(runs)}
    assert set(rows) == {"Seq2Seq [averaging=none]", "Seq2Seq [the defaults]"}
    assert rows["Seq2Seq [the defaults]"].average["ADE"] == (pytest.approx(0.55), pytest.approx(0.1 / 2 ** 0.5))
    assert rows["Seq2Seq [averaging=none]"].average["ADE"][0] == pytest.approx(0.8)
    assert rows["Seq2Seq [the defaults]"].seeds == rows["Seq2Seq [averaging=none]"].seeds == 2
    frame = study.summary(runs)
    average = frame[frame["dataset"] == "eth_ucy (5-scene average)"].set_index("label")
    auto = "data.val_location=auto"
    assert dict(average["ADE"]) == {f"label of s32_history_skip [{auto}]": pytest.approx(0.5),
                                    f"label of s32_history_skip [{auto}; averaging=none]": pytest.approx(0.9)}
    assert set(average["seeds"]) == {2}
    # On the highway the row has runs under one rule only: one line, no suffix.
    assert list(frame.loc[frame["dataset"] == "sim_highway", "label"]) == ["label of s32_history_skip"]
