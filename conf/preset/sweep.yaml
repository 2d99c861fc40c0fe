# @package _global_
# Short CPU schedule for whole-table sweeps (make table1 / make table2): 4 epochs
# of at most 40 batches. Rows are comparable with each other, not converged.
defaults:
  - override /scheduler: exponential  # a scheduler= on the command line still wins
trainer:
  max_epochs: 4
  limit_train_batches: 40
data:
  batch_size: 64
system:
  optimizer:
    lr: 2e-3
  warmup_epochs: 1
