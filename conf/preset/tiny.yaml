# @package _global_
# Smoke-test schedule: one short epoch (tests, CI).
trainer:
  max_epochs: 1
  limit_train_batches: 3
  limit_val_batches: 2
  limit_test_batches: 2
  enable_progress_bar: false
data:
  batch_size: 16
system:
  warmup_epochs: 0
