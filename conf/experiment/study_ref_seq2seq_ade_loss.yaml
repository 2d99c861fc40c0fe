# @package _global_
# Model study reference row: Seq2Seq trained on ADE itself (mean Euclidean error) instead of MSE, so the
# proposed model's loss step (s5) is compared with a baseline given the same loss.
defaults:
  - override /model: seq2seq
system:
  warmup_loss: l2
table: study
row: ref_seq2seq_ade_loss
label: Seq2Seq trained on ADE (reference)
