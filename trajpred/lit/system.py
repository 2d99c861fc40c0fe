"""The LightningModule shared by every model: loss, one step, metrics, optimiser."""
from __future__ import annotations

import functools
import math
from collections.abc import Callable

import lightning as L
import torch
from torch import Tensor, nn

from trajpred.contract import Prediction
from trajpred.errors import ConfigError, TrajpredError
from trajpred.metrics import NLL_METRICS, paper_metrics
from trajpred.models.losses import masked_displacement, masked_huber, masked_mse, model_loss

WARMUP_LOSSES = {"mse": masked_mse, "huber": masked_huber, "l2": masked_displacement}


class PredictionSystem(L.LightningModule):
    """Trains and scores one trajectory model on batches of the sample contract.

    Loss: :func:`~trajpred.models.losses.prediction_loss`: a point loss (ADE,
    MSE or Huber; ``conf/train.yaml`` picks ADE; winner-takes-all with the
    same error for a multi-modal model) during ``warmup_epochs`` (MTP-GO's
    warm-up), then the masked Gaussian (mixture) NLL of the ground-truth
    positions, plus ``point_weight`` times the point loss (a mixture:
    ``mode_point_weight`` times the winner's ADE); a model without covariance keeps
    the point loss, a model with its own objective (``TrajectoryModel.loss``) uses that. Loss covers
    every agent with a valid future; metrics score ``scored`` agents. ANLL/FNLL
    use ``Prediction.samples`` (a kernel density estimate) when a model gives
    them, else the Gaussian mixture of a multi-modal model (``mode_cov``; the
    point metrics still score its most probable mode), else ``cov``.

    Args:
        model: a ``nn.Module`` mapping a batch to a :class:`Prediction`.
        optimizer: called on the model's parameters (``conf/optimizer``, a
            ``_partial_`` of a ``torch.optim`` class; default Adam, lr 1e-3).
        scheduler: ``None``, or called on the optimizer and stepped once per
            epoch (``conf/scheduler``: constant, exponential decay or cosine).
        warmup_epochs: epochs of point loss before the NLL.
        warmup_loss: that point loss: ``"mse"``, ``"huber"`` or ``"l2"`` (the
            mean Euclidean error, ADE itself); also the loss of point predictors
            and the ``point_weight`` term.
        point_weight: after the warm-up, Gaussian NLL + ``point_weight`` x
            that point loss (0: the NLL alone).
        nll_trains_mean: ``False``: the NLL trains the covariance only, the
            mean is fitted by the point loss (see :func:`~trajpred.models.losses.prediction_loss`).
        mode_point_weight: after the warm-up, a multi-modal Gaussian
            prediction's loss is mixture NLL + ``mode_point_weight`` x the
            winner-takes-all ADE (0: MTP-GO's mixture NLL alone).
        nll_beta: β in [0, 1] of β-NLL (Seitzer et al., 2022): each point of
            a uni-modal Gaussian NLL weighted by its detached variance to the
            power β (normalised to mean 1; 0: the plain NLL); see
            :func:`~trajpred.models.losses.beta_weights`.
        warmup_trains_cov: the warm-up also fits the covariance, by the NLL
            of the detached mean, so the NLL reaches the mean with a covariance
            already fitted to the errors (see
            :func:`~trajpred.models.losses.prediction_loss`; model study s25).
        scored: ``"all"`` agents with a future, or ``"target"`` agents only.
        miss_threshold: MR threshold in metres.
    """

    def __init__(
        self,
        *,
        model: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer] = functools.partial(torch.optim.Adam, lr=1e-3),
        scheduler: Callable[..., torch.optim.lr_scheduler.LRScheduler] | None = None,
        warmup_epochs: int = 1,
        warmup_loss: str = "mse",
        scored: str = "all",
        miss_threshold: float = 2.0,
        point_weight: float = 0.0,
        nll_trains_mean: bool = True,
        mode_point_weight: float = 0.0,
        nll_beta: float = 0.0,
        warmup_trains_cov: bool = False,
    ) -> None:
        super().__init__()
        for name, weight in (("point_weight", point_weight), ("mode_point_weight", mode_point_weight)):
            if not weight >= 0:
                raise ConfigError(f"system.{name}={weight}: expected a weight >= 0")
        self.point_weight, self.mode_point_weight = float(point_weight), float(mode_point_weight)
        self.nll_trains_mean = bool(nll_trains_mean)
        if not 0 <= nll_beta <= 1:
            raise ConfigError(f"system.nll_beta={nll_beta}: expected a β in [0, 1] (0: the plain NLL, 1: the mean "
                              "fitted with MSE's weighting)")
        self.nll_beta = float(nll_beta)
        self.warmup_trains_cov = bool(warmup_trains_cov)
        if not self.nll_trains_mean and self.point_weight == 0 and self.mode_point_weight == 0:
            raise ConfigError("system.nll_trains_mean=false needs system.point_weight > 0 (or, for a multi-modal "
                              "model, system.mode_point_weight > 0): otherwise nothing trains the mean after the warm-up")
        if scored not in ("all", "target"):
            raise ConfigError(f"system.scored={scored!r}: expected 'all' or 'target'")
        if warmup_loss not in WARMUP_LOSSES:
            raise ConfigError(f"system.warmup_loss={warmup_loss!r}: expected one of {', '.join(WARMUP_LOSSES)}")
        lr = getattr(optimizer, "keywords", {}).get("lr")
        if lr is not None and not lr > 0:
            raise ConfigError(f"system.optimizer.lr={lr}: expected a positive learning rate")
        # The model's weights are in the checkpoint's state dict, the callables are config (config.yaml).
        self.save_hyperparameters(ignore=["model", "optimizer", "scheduler"])
        self.model = model
        self.optimizer, self.scheduler = optimizer, scheduler
        self.warmup_epochs, self.scored = warmup_epochs, scored
        self.warmup_loss = WARMUP_LOSSES[warmup_loss]
        self.metrics = nn.ModuleDict({s: paper_metrics(miss_threshold) for s in ("val", "test")})
        self.test_results: dict[str, float | None] = {}

    @property
    def trainable(self) -> bool:
        return any(p.requires_grad for p in self.model.parameters())

    def forward(self, batch) -> Prediction:
        return self.model(batch)

    def _loss(self, pred: Prediction, batch) -> Tensor:
        warmup = self.current_epoch < self.warmup_epochs
        return model_loss(self.model, pred, batch, warmup=warmup, point_loss=self.warmup_loss,
                          point_weight=self.point_weight, nll_trains_mean=self.nll_trains_mean,
                          mode_point_weight=self.mode_point_weight, nll_beta=self.nll_beta,
                          warmup_trains_cov=self.warmup_trains_cov)

    def _step(self, batch, stage: str) -> Tensor:
        pred = self(batch)
        loss = self._loss(pred, batch)
        n = int(batch.num_graphs)
        if not torch.isfinite(loss):
            raise TrajpredError(
                f"non-finite {stage} loss ({loss.item()}) at global step {self.global_step}, epoch {self.current_epoch}, "
                f"batch of {n} samples (recording/frame/track of the first: {batch.meta[0].tolist()}); "
                "lower system.optimizer.lr or check the data"
            )
        self.log(f"{stage}/loss", loss, batch_size=n, prog_bar=True, on_step=stage == "train", on_epoch=True,
                 sync_dist=True)  # one process: a no-op; DDP: the epoch loss over all ranks
        if stage != "train":
            self.metrics[stage].update(pred.detach(), batch.y[..., :2], self.scored_mask(batch))  # each metric reads what it needs
        return loss

    def scored_mask(self, batch) -> Tensor:
        """The future steps the metrics score [A, T]: every agent's valid steps, or the targets' only."""
        mask = batch.fut_mask
        return mask & batch.target_mask[:, None] if self.scored == "target" else mask

    def training_step(self, batch, batch_idx: int) -> Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch, batch_idx: int) -> None:
        self._step(batch, "val")

    def test_step(self, batch, batch_idx: int) -> None:
        self._step(batch, "test")

    def _epoch_end(self, stage: str) -> dict[str, float | None]:
        results: dict[str, float | None] = {}
        for name, metric in self.metrics[stage].items():
            value = float(metric.compute())
            metric.reset()
            results[name] = None if math.isnan(value) else value
            if results[name] is None and name in NLL_METRICS:
                continue  # a point predictor: no density was ever scored (NaN on every rank)
            self.log(f"{stage}/{name}", value, prog_bar=name in ("ADE", "FDE"), sync_dist=True)  # equal on all ranks
        return results

    def on_validation_epoch_end(self) -> None:
        self._epoch_end("val")

    def on_test_epoch_end(self) -> None:
        self.test_results = self._epoch_end("test")

    def configure_optimizers(self):
        if not self.trainable:
            return None  # CV, CA: fitted offline (FitOffline), nothing to optimise
        optimizer = self.optimizer(self.model.parameters())
        if self.scheduler is None:
            return optimizer
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": self.scheduler(optimizer), "interval": "epoch"}}
