"""``run_settings.changed_settings``: what makes a finished run a different run."""
from __future__ import annotations

from omegaconf import OmegaConf

from trajpred.run_settings import AFTER_IT_WAS_REMOVED, BEFORE_IT_EXISTED, changed_settings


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
    assert BEFORE_IT_EXISTED["model.comoving"] is False and BEFORE_IT_EXISTED["system.nll_trains_mean"] is True
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "comoving": False}}), run) == []
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "comoving": True}}), run) == [
        "model.comoving: False -> True"
    ]
    # a proposed-model run from before the agent frame is a sample-frame run (model study s20)
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "agent_frame": False}}), run) == []
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "agent_frame": True}}), run) == [
        "model.agent_frame: False -> True"
    ]
    # a new key without a recorded old behaviour is a different run
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16, "width": 3}}), run) == [
        "model.width: <absent> -> 3"
    ]
    # a key the new request lacks is a change too
    assert changed_settings(OmegaConf.create({}), run) == ["model.hidden: 16 -> <absent>"]


def test_eth_ucy_runs_from_before_the_rotation_fix_are_not_reused_as_runs_after_it(tmp_path):
    # before 20 Dec 2026 ETH/UCY's rotation wrote its angle into ctx1: those runs are angle-input runs
    run = _finished(tmp_path, data={"name": "eth_ucy_hotel", "augment_rotation": True})
    fixed = OmegaConf.create({"data": {"name": "eth_ucy_hotel", "augment_rotation": True, "rotation_angle_input": False}})
    assert changed_settings(fixed, run) == ["data.rotation_angle_input: True -> False"]
    leaky = OmegaConf.create({"data": {"name": "eth_ucy_hotel", "augment_rotation": True, "rotation_angle_input": True}})
    assert changed_settings(leaky, run) == []


def test_runs_from_before_weight_averaging_are_raw_weight_runs(tmp_path):
    run = _finished(tmp_path, model={"hidden": 16})
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16}, "averaging": None}), run) == []
    ema = OmegaConf.create({"model": {"hidden": 16}, "averaging": {"_target_": "trajpred.lit.averaging.EMAWeights",
                                                                    "decay": 0.95}})
    assert changed_settings(ema, run) == ["averaging._target_: <absent> -> trajpred.lit.averaging.EMAWeights",
                                          "averaging.decay: <absent> -> 0.95"]


def test_a_removed_setting_matches_old_runs_only_at_what_the_code_does_now(tmp_path):
    assert AFTER_IT_WAS_REMOVED["compile"] is False
    (tmp_path / "eager").mkdir()
    (tmp_path / "compiled").mkdir()
    eager = _finished(tmp_path / "eager", model={"hidden": 16}, compile=False)
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16}}), eager) == []
    compiled = _finished(tmp_path / "compiled", model={"hidden": 16}, compile=True)
    assert changed_settings(OmegaConf.create({"model": {"hidden": 16}}), compiled) == ["compile: True -> <absent>"]


def test_no_config_is_reused_and_an_unreadable_one_is_not(tmp_path):
    assert changed_settings(OmegaConf.create({"seed": 0}), tmp_path) == []
    (tmp_path / "config.yaml").write_text("seed: [unclosed\n")
    assert changed_settings(OmegaConf.create({"seed": 0}), tmp_path) == ["config.yaml: unreadable"]


def test_a_run_from_before_the_optimiser_groups_is_the_same_run_under_their_names(tmp_path):
    from trajpred.run_settings import comparable  # noqa: F401  (the flattening both sides go through)

    old = {"system": {"lr": 0.002, "weight_decay": 0.0, "lr_decay": 0.9, "warmup_epochs": 1}}
    run = _finished(tmp_path, **old)
    same = {"system": {"warmup_epochs": 1,
                       "optimizer": {"_target_": "torch.optim.Adam", "_partial_": True, "lr": 0.002, "weight_decay": 0.0},
                       "scheduler": {"_target_": "torch.optim.lr_scheduler.ExponentialLR", "_partial_": True,
                                     "gamma": 0.9}}}
    assert changed_settings(OmegaConf.create(same), run) == []
    other_lr = OmegaConf.create(same)
    other_lr.system.optimizer.lr = 0.001
    assert changed_settings(other_lr, run) == ["system.optimizer.lr: 0.002 -> 0.001"]
    # no decay was the constant schedule
    run = _finished(tmp_path, system={"lr": 1e-4, "weight_decay": 0.0, "lr_decay": 1.0})
    constant = {"system": {"optimizer": {"_target_": "torch.optim.Adam", "_partial_": True, "lr": 1e-4,
                                         "weight_decay": 0.0},
                           "scheduler": {"_target_": "torch.optim.lr_scheduler.ConstantLR", "_partial_": True,
                                         "factor": 1.0, "total_iters": 0}}}
    assert changed_settings(OmegaConf.create(constant), run) == []
    cosine = OmegaConf.create(constant)
    cosine.system.scheduler = {"_target_": "torch.optim.lr_scheduler.CosineAnnealingLR", "_partial_": True,
                               "T_max": 4, "eta_min": 0.0}
    assert "system.scheduler._target_: torch.optim.lr_scheduler.ConstantLR -> " \
           "torch.optim.lr_scheduler.CosineAnnealingLR" in changed_settings(cosine, run)


def test_derived_and_unbuilt_part_nodes_never_make_a_different_run(tmp_path):
    run = _finished(tmp_path, model={"_target_": "cv", "pred_len": 25}, encoder={"hidden": 32})
    later = {"model": {"_target_": "cv", "pred_len": 25}, "encoder": {"hidden": 64}, "horizon": {"pred_len": 25}}
    assert changed_settings(OmegaConf.create(later), run) == []  # CV never built an encoder
    proposed = _finished(tmp_path, model={"encoder": {"hidden": 32}}, encoder={"hidden": 32})
    wider = {"model": {"encoder": {"hidden": 64}}, "encoder": {"hidden": 64}}
    assert changed_settings(OmegaConf.create(wider), proposed) == ["model.encoder.hidden: 32 -> 64"]
