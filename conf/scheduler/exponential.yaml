# @package system.scheduler
# Learning rate x gamma after every epoch (the quick and sweep presets' schedule).
_target_: torch.optim.lr_scheduler.ExponentialLR
_partial_: true
gamma: 0.9
