"""``run_settings.changed_settings``: what makes a finished run a different run."""
from __future__ import annotations

from omegaconf import OmegaConf

from trajpred.run_settings import BEFORE_IT_EXISTED, changed_settings


def _finished(tmp_path, **settings):
    OmegaConf.save(OmegaConf.create(settings), tmp_path / "config.yaml")
    return tmp_path


def test_value_changes_count_and_place_settings_do_not(tmp_path):
    run = _finished(tmp_path, model={"hidden": 16}, data={"raw_dir": "/a", "pred_len": 25}, seed=0)
    same_place = OmegaConf.create({"model": {"hidden": 16}, "data": {"raw_dir": "/b", "pred_len": 25}, "seed": 0})
    assert changed_settings(same_place, run) == []
    other = OmegaConf.create({"model": {"hidden": 32}, "data": {"raw_dir": "/a", "pred_len": 25}, "seed": 0})
    assert changed_settings(other, run) == ["model.hidden: 16 -> 32"]


def test_a_setting_added_later_matches_old_runs_only_at_its_old_behaviour(tmp_path):
    run = _finished(tmp_path, model={"hidden": 16})
    assert BEFORE_IT_EXISTED["model.comoving"] is False
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "comoving": False}}), run) == []
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "comoving": True}}), run) == [
        "model.comoving: False -> True"
    ]
    # a new key without a recorded old behaviour is a different run
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "width": 3}}), run) == [
        "model.width: <absent> -> 3"
    ]
    # a key the new request lacks is a change too
    assert changed_settings(OmegaConf.create({}), run) == ["model.hidden: 16 -> <absent>"]


def test_no_config_is_reused_and_an_unreadable_one_is_not(tmp_path):
    assert changed_settings(OmegaConf.create({"seed": 0}), tmp_path) == []
    (tmp_path / "config.yaml").write_text("seed: [unclosed\n")
    assert changed_settings(OmegaConf.create({"seed": 0}), tmp_path) == ["config.yaml: unreadable"]
