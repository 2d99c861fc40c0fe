# @package _global_
# The paper's schedule (MTP-GO's settings): 200 epochs, Adam lr 1e-4, batch 128,
# gradient clip 5, seed 1234. Meant for a GPU: add trainer=gpu.
defaults:
  - override /scheduler: constant  # a scheduler= on the command line still wins
seed: 1234
trainer:
  max_epochs: 200
  gradient_clip_val: 5.0
data:
  batch_size: 128
system:
  optimizer:
    lr: 1e-4
  warmup_epochs: 10
