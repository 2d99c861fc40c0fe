# @package _global_
# Model study reference row: Seq2Seq, the strongest learned baseline on the default data.
defaults:
  - override /model: seq2seq
system:
  warmup_loss: mse  # trained on MSE, as before the model study's s5
table: study
row: ref_seq2seq
label: Seq2Seq trained on MSE (reference)
