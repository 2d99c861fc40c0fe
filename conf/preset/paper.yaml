# @package _global_
# The paper's schedule (MTP-GO's settings): 200 epochs, Adam lr 1e-4, batch 128,
# gradient clip 5, seed 1234. Meant for a GPU: add trainer=gpu.
seed: 1234
trainer:
  max_epochs: 200
  gradient_clip_val: 5.0
data:
  batch_size: 128
system:
  lr: 1e-4
  warmup_epochs: 10
  lr_decay: 1.0
