"""The weight-averaging callback of the ``averaging`` config group (``ema``, the default, or ``none``), checked before it is built."""
from __future__ import annotations

from typing import Any

import lightning as L
from hydra.utils import instantiate
from lightning.pytorch.callbacks import EMAWeightAveraging
from lightning.pytorch.trainer.states import TrainerFn
from omegaconf import DictConfig

from trajpred.models.arguments import require_open_fraction, require_optional_non_negative_int, require_positive_int


class EMAWeights(EMAWeightAveraging):
    """Lightning's exponential moving average of the weights, ``w̄ ← decay·w̄ + (1 − decay)·w`` after each
    optimiser step, that also tests the average.

    Lightning's callback validates and checkpoints the average (the checkpoint's
    ``state_dict``; the raw weights go to ``current_model_state``), but when the
    trainer that fitted then tests a checkpoint, its ``on_load_checkpoint``
    loads the raw weights back into the model: the test would score weights
    that validation never chose. Outside ``fit`` this one leaves the loaded
    ``state_dict``, the average, in place; resuming a fit restores both as
    Lightning does.
    """

    def on_load_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]) -> None:
        if trainer.state.fn == TrainerFn.FITTING:
            super().on_load_checkpoint(trainer, pl_module, checkpoint)


def check_averaging(cfg: DictConfig) -> None:
    """Raise :class:`ConfigError` naming the ``averaging.*`` setting that is out of range (no group: nothing)."""
    node = cfg.get("averaging")
    if not node:
        return
    if "decay" in node:
        require_open_fraction(group="averaging", decay=node.decay)
    if "update_every_n_steps" in node:
        require_positive_int(group="averaging", update_every_n_steps=node.update_every_n_steps)
    require_optional_non_negative_int(group="averaging", update_starting_at_step=node.get("update_starting_at_step"),
                                      update_starting_at_epoch=node.get("update_starting_at_epoch"))


def weight_averaging(cfg: DictConfig, *, trainable: bool) -> list[L.Callback]:
    """The averaging callback the config selects, as a list for the trainer's callbacks (``[]``: none).

    Its settings were checked with the run's (:func:`check_averaging`, from
    ``train.check_run_settings``). A model with nothing to train (CV, CA) gets
    none: its fitted buffers are the result, and an average taken before the
    fit would overwrite them.
    """
    if not cfg.get("averaging") or not trainable:
        return []
    return [instantiate(cfg.averaging)]
