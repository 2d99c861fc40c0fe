# @package system.optimizer
# AdamW: decoupled weight decay (Loshchilov & Hutter, 2019); the system calls it on the model's parameters.
_target_: torch.optim.AdamW
_partial_: true
lr: 1e-3
weight_decay: 1e-2
