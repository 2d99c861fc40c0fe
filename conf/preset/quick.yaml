# @package _global_
# CPU-friendly default: a few epochs on the simulated data (minutes on 2 cores).
defaults:
  - override /scheduler: exponential  # a scheduler= on the command line still wins
trainer:
  max_epochs: 8
  limit_train_batches: 1.0
data:
  batch_size: 64
system:
  optimizer:
    lr: 2e-3
  warmup_epochs: 2
