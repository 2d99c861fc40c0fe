# @package system.optimizer
# Adam (the paper's, after MTP-GO); the system calls it on the model's parameters.
_target_: torch.optim.Adam
_partial_: true
lr: 1e-3
weight_decay: 0.0
