"""Fitting a model that has nothing to train (CV, CA) inside Lightning's ``fit``."""
from __future__ import annotations

import lightning as L


class FitOffline(L.Callback):
    """At the start of ``trainer.fit``, a model without trainable parameters fits
    what it needs from the training split (:meth:`~trajpred.contract.TrajectoryModel.fit_offline`,
    e.g. CV's per-step noise covariance) and the fit stops before its first
    epoch: nothing to optimise, so no epoch would change anything. Its fitted
    buffers then go into the same Lightning checkpoint as any trained model's.
    A model with trainable parameters is left alone.
    """

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if pl_module.trainable:
            return
        pl_module.model.fit_offline(trainer.datamodule.train_dataloader())
        trainer.should_stop = True
