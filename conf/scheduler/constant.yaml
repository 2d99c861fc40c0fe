# @package system.scheduler
# A constant learning rate (the paper preset's): factor 1 from the first epoch.
_target_: torch.optim.lr_scheduler.ConstantLR
_partial_: true
factor: 1.0
total_iters: 0
