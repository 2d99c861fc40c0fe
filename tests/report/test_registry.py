"""The registry: table rows come from conf/experiment/*.yaml and agree with the paper's printed switches."""
from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from trajpred.registry import EXPERIMENT_DIR, PART_GROUPS, rows
from trajpred.report.paper import PAPER_TABLE1, PAPER_TABLE2_SWITCHES, TABLE1_ROWS, TABLE2_ROWS, TABLE2_SWITCHES


def composed_choices(experiment: str, tmp_path: Path) -> dict[str, str]:
    with initialize_config_dir(config_dir=str(EXPERIMENT_DIR.parent), version_base="1.3"):
        cfg = compose("train", overrides=[f"experiment={experiment}", f"hydra.runtime.output_dir={tmp_path}"],
                      return_hydra_config=True)
    return dict(cfg.hydra.runtime.choices)


@pytest.mark.parametrize("key", sorted(PAPER_TABLE2_SWITCHES))
def test_table2_switches_composed_from_each_experiment_equal_the_papers_marks(key: str, tmp_path: Path) -> None:
    choices = composed_choices(rows("table2")[key].experiment, tmp_path)
    assert tuple(choices[group] == on for _, group, on in TABLE2_SWITCHES) == PAPER_TABLE2_SWITCHES[key]
    assert {g: choices[g] for g in ("encoder", "decoder", "dynamics")} == TABLE2_ROWS[key]


def test_table1_rows_are_the_experiment_files_in_the_papers_order() -> None:
    assert list(TABLE1_ROWS) == list(PAPER_TABLE1["highD"])
    assert TABLE1_ROWS["proposed"] == "Proposed algorithm" and TABLE1_ROWS["cslstm"] == "CS-LSTM"
    assert {r.experiment for r in rows("table1").values()} == {f"t1_{k}" for k in TABLE1_ROWS}


def test_a_new_experiment_file_is_a_new_row(tmp_path: Path, monkeypatch) -> None:
    import trajpred.registry as registry

    (tmp_path / "mine.yaml").write_text("# @package _global_\ndefaults:\n  - override /model: cv\n"
                                        "table: table1\nrow: mine\nlabel: My row\n")
    (tmp_path / "other.yaml").write_text("table: study\nrow: s9\nlabel: x\n")
    monkeypatch.setattr(registry, "EXPERIMENT_DIR", tmp_path)
    registry.rows.cache_clear()
    try:
        found = registry.rows("table1")
        assert list(found) == ["mine"]
        assert found["mine"].label == "My row" and found["mine"].choices == {"model": "cv"}
    finally:
        registry.rows.cache_clear()


def _set_keys(node, prefix: str = "") -> set[str]:
    if not isinstance(node, dict):
        return {prefix[:-1]}
    return set().union(*(_set_keys(v, f"{prefix}{k}.") for k, v in node.items())) if node else set()


def test_every_proposed_study_step_sets_the_same_knobs() -> None:
    """A step must not change when a default does: every proposed-model study file sets every study knob."""
    import yaml

    files = sorted(EXPERIMENT_DIR.glob("study_s*.yaml"))
    knobs, options = {}, {}
    for path in files:
        doc = yaml.safe_load(path.read_text())
        knobs[path.stem] = _set_keys({k: v for k, v in doc.items() if k not in ("defaults", "table", "row", "label")})
        chosen = {k.removeprefix("override /"): v for d in doc["defaults"] for k, v in d.items()}
        options[path.stem] = {g: set(yaml.safe_load((EXPERIMENT_DIR.parent / g / f"{chosen[g]}.yaml").read_text()))
                              for g in PART_GROUPS if g in chosen}
    every = set().union(*knobs.values())
    for name, parts in options.items():
        # a knob of a part group that the file's chosen option does not have (a GRU has no Mamba `expand`)
        knobs[name] |= {k for k in every if k.split(".")[0] in parts and k.split(".")[1] not in parts[k.split(".")[0]]}
    assert {"model.context_dim", "model.comoving", "decoder.stable", "system.nll_trains_mean", "system.nll_beta",
            "system.warmup_trains_cov"} <= every
    assert {name: sorted(every - keys) for name, keys in knobs.items() if keys != every} == {}


def test_rows_come_in_the_file_names_natural_order() -> None:
    keys = list(rows("study"))
    assert keys.index("s9_velocity_command") < keys.index("s10_control_64") < keys.index("s11_decoder_context")
    assert keys.index("s2_stable") < keys.index("s2b_sample_frame") < keys.index("s3_point_loss")
    assert list(rows("table2")) == [f"H{i}" for i in range(1, 9)]
