# @package system.scheduler
# Cosine decay to eta_min over the run's epochs, stepped once per epoch.
_target_: torch.optim.lr_scheduler.CosineAnnealingLR
_partial_: true
T_max: ${trainer.max_epochs}
eta_min: 0.0
