# The CPU trainer on one GPU, with the paper's epoch budget.
defaults:
  - cpu
  - _self_
accelerator: gpu
max_epochs: 200
log_every_n_steps: 50
