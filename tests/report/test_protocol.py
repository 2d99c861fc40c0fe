"""How checkpoints were chosen (``data.val_location``) travels from each run's config.yaml into the reports."""
from __future__ import annotations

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
    assert [w for w in both.warnings if "protocol" in w] == [f"table1: {MIXED}: keep each protocol's runs in their "
                                                             "own --out"]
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
